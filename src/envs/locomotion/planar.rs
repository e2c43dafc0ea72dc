//! Observation and reward of the planar tasks, Hopper (DiffRL's `envs/hopper.py`) and Cheetah
//! (`envs/cheetah.py`), with their adjoints.
//!
//! Both have a planar root of two slides (x, z) and a pitch hinge about y, then n hinges, so
//! q = [x, z, pitch, θ₁…θₙ] and q̇ likewise. The z-up model files use the reference's joint
//! coordinates unchanged (the slide along our z is the reference's vertical slide; the pitch
//! hinge about our y is the reference's about its −z, the same rotation), so no conversion is
//! needed: observation [q[1..], q̇] (x is left out; velocities unscaled).

use super::terms::{action_cost, action_cost_vjp, ClippedHeight};
use super::StateBar;
use crate::scalar::{c, Real};

/// Hopper's posture terms: the clipped height term of the root slide z and
/// 1 − pitch²/angle_scale² (`envs/hopper.py`, `calculateReward`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posture {
    /// The height term of `q[1]` (m).
    pub height: ClippedHeight,
    /// The pitch scale (rad): π/6, the reference's `termination_angle`.
    pub angle_scale: f64,
}

/// The parameters that tell Hopper and Cheetah apart in observation and reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planar {
    /// nq = nv = 3 + n (Hopper 6, Cheetah 9).
    pub dofs: usize,
    /// Hopper's posture terms; `None` for Cheetah.
    pub posture: Option<Posture>,
    /// Action cost coefficient: 0.1 for both.
    pub action_cost: f64,
}

impl Planar {
    /// Observation length 2·dofs − 1.
    pub fn obs_dim(&self) -> usize {
        2 * self.dofs - 1
    }

    /// o = [q[1..], q̇].
    pub fn observation<T: Real>(&self, q: &[T], qd: &[T]) -> Vec<T> {
        q[1..self.dofs].iter().chain(&qd[..self.dofs]).copied().collect()
    }

    /// Adjoint of [`Planar::observation`].
    pub fn observation_vjp(&self, ob: &[f64], bar: &mut StateBar) {
        let n = self.dofs;
        for i in 1..n {
            bar.q[i] += ob[i - 1];
        }
        for i in 0..n {
            bar.qd[i] += ob[n - 1 + i];
        }
    }

    /// r = ẋ + [height term(z) + 1 − pitch²/s²] − k‖a‖².
    pub fn reward<T: Real>(&self, q: &[T], qd: &[T], action: &[T]) -> T {
        let mut r = qd[0] + action_cost(self.action_cost, action);
        if let Some(p) = self.posture {
            let s = c::<T>(p.angle_scale);
            r += p.height.value(q[1]) + T::one() - q[2] * q[2] / (s * s);
        }
        r
    }

    /// Adjoint of [`Planar::reward`].
    pub fn reward_vjp(&self, q: &[f64], action: &[f64], rb: f64, bar: &mut StateBar) {
        bar.qd[0] += rb;
        if let Some(p) = self.posture {
            bar.q[1] += rb * p.height.derivative(q[1]);
            bar.q[2] -= rb * 2.0 * q[2] / (p.angle_scale * p.angle_scale);
        }
        action_cost_vjp(self.action_cost, action, rb, &mut bar.action);
    }
}
