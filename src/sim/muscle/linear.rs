//! The reference's muscle (dflex `compute_muscle_force`): a tension equal to the activation force,
//! T = a·F_max, independent of length and speed, with no activation dynamics. In the SNU task
//! a = 0.5·clip(action) + 0.5 ∈ [0, 1] and F_max = 0.36·f0 (DiffRL's `snu_humanoid.py` applies
//! its strength scale 0.6 twice).

use super::MuscleModel;
use crate::scalar::{c, Real};

/// T = a·F_max (N); the excitation is the activation (no dynamics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearMuscle {
    /// F_max (N).
    pub max_force: f64,
}

impl MuscleModel for LinearMuscle {
    /// The activation is the excitation (the reference).
    const ACTIVATION_STATE: bool = false;

    /// T = a·F_max has no length or speed in it.
    const SPEED_DEPENDENT: bool = false;

    fn tension<T: Real>(&self, _length: T, _speed: T, activation: T) -> T {
        activation * c::<T>(self.max_force)
    }

    fn tension_vjp(
        &self,
        _length: f64,
        _speed: f64,
        _activation: f64,
        tension_bar: f64,
    ) -> (f64, f64, f64) {
        (0.0, 0.0, self.max_force * tension_bar)
    }

    fn next_activation<T: Real>(&self, excitation: T, _activation: T, _h: f64) -> T {
        excitation
    }

    fn next_activation_vjp(
        &self,
        _excitation: f64,
        _activation: f64,
        _h: f64,
        next_bar: f64,
    ) -> (f64, f64) {
        (next_bar, 0.0)
    }
}
