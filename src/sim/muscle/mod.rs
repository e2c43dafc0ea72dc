//! Muscle forces along via-point paths (dflex `compute_muscle_force` in `dflex/adjoint.py`'s
//! kernels),
//! behind the [`MuscleModel`] trait: the reference's linear model ([`LinearMuscle`]) and a
//! Hill-type model ([`HillMuscle`]).
//!
//! A muscle's path is a polyline of via points P₀ … P_{n−1}, each fixed on a link; the caller
//! gives their world positions (m) and velocities (m/s). A model turns the path length
//! L = Σ|P_{k+1} − P_k|, its rate L̇ = Σ û_k·(Ṗ_{k+1} − Ṗ_k) and the activation into one tension
//! T (N). Along each segment whose two via points lie on **different** links the tension acts
//! as an equal and opposite pair:
//!
//! F_k += T·û_k at P_k (on link_k), F_{k+1} −= T·û_k at P_{k+1} (on link_{k+1}),
//! û_k = (P_{k+1} − P_k)/|P_{k+1} − P_k|.
//!
//! Same-link segments produce no force (their pair would cancel within the link) but count in L.
//! A zero-length segment has û = 0 (the reference's `normalize(0) = 0`); its length has no
//! derivative there, so paths must keep consecutive via points apart (they do in every model file).
//! The point forces are world-frame; [`muscle_wrenches`], the muscle stage of a substep, turns
//! each into the spatial force (P×F, F) on its link.

mod hill;
mod linear;
mod wrench;

pub use hill::{ActivationDynamics, ForceCurves, HillMuscle, MuscleParamError};
pub use linear::LinearMuscle;
pub use wrench::{muscle_wrenches, muscle_wrenches_vjp};

use nalgebra::Vector3;

use crate::scalar::{re, Real};
use crate::sim::model::ViaPoint;

/// A muscle model: the tension of the muscle–tendon unit and its activation dynamics.
pub trait MuscleModel {
    /// Whether the activation is a state of its own that lags the excitation
    /// ([`MuscleModel::next_activation`] depends on the activation); false when the activation
    /// simply is the excitation.
    const ACTIVATION_STATE: bool;

    /// Tension T (N, ≥ 0 pulls the via points together) at path length L (m), lengthening
    /// speed L̇ (m/s) and activation a.
    fn tension<T: Real>(&self, length: T, speed: T, activation: T) -> T;

    /// Adjoint of [`MuscleModel::tension`]: given T̄, returns (L̄, L̇̄, ā).
    fn tension_vjp(
        &self,
        length: f64,
        speed: f64,
        activation: f64,
        tension_bar: f64,
    ) -> (f64, f64, f64);

    /// The activation after a step of h seconds under excitation u, from activation a.
    fn next_activation<T: Real>(&self, excitation: T, activation: T, h: f64) -> T;

    /// Adjoint of [`MuscleModel::next_activation`]: given ā', returns (ū, ā).
    fn next_activation_vjp(
        &self,
        excitation: f64,
        activation: f64,
        h: f64,
        next_bar: f64,
    ) -> (f64, f64);
}

/// Segment k of a path: its unit direction û_k (zero for a zero-length segment) and length.
fn segment<T: Real>(points: &[Vector3<T>], k: usize) -> (Vector3<T>, T) {
    let delta = points[k + 1] - points[k];
    let length = delta.norm();
    if re(length) == 0.0 {
        (Vector3::zeros(), length)
    } else {
        (delta / length, length)
    }
}

/// The path length L = Σ|P_{k+1} − P_k| (m) and its rate L̇ = Σ û_k·(Ṗ_{k+1} − Ṗ_k) (m/s).
pub fn path_length_and_speed<T: Real>(points: &[Vector3<T>], velocities: &[Vector3<T>]) -> (T, T) {
    assert_eq!(points.len(), velocities.len(), "path_length_and_speed: one velocity per via point");
    let (mut length, mut speed) = (T::zero(), T::zero());
    for k in 0..points.len().saturating_sub(1) {
        let (u, l) = segment(points, k);
        length += l;
        speed += u.dot(&(velocities[k + 1] - velocities[k]));
    }
    (length, speed)
}

fn crosses_links(path: &[ViaPoint], k: usize) -> bool {
    path[k].link != path[k + 1].link
}

/// The world-frame force (N) at each via point of one muscle (module docs), given the via points'
/// world positions and velocities, in path order, and the activation.
pub fn muscle_point_forces<T: Real, M: MuscleModel>(
    model: &M,
    path: &[ViaPoint],
    points: &[Vector3<T>],
    velocities: &[Vector3<T>],
    activation: T,
) -> Vec<Vector3<T>> {
    assert_eq!(path.len(), points.len(), "muscle_point_forces: one position per via point");
    let (length, speed) = path_length_and_speed(points, velocities);
    let tension = model.tension(length, speed, activation);
    let mut forces = vec![Vector3::zeros(); points.len()];
    for k in 0..points.len().saturating_sub(1) {
        if crosses_links(path, k) {
            let pull = segment(points, k).0 * tension;
            forces[k] += pull;
            forces[k + 1] -= pull;
        }
    }
    forces
}

/// The cotangents of a muscle's inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleInputsBar {
    /// P̄, per via point.
    pub points: Vec<Vector3<f64>>,
    /// Ṗ̄, per via point.
    pub velocities: Vec<Vector3<f64>>,
    /// ā.
    pub activation: f64,
}

/// Adjoint of [`muscle_point_forces`]: given F̄ per via point, returns (P̄, Ṗ̄, ā).
///
/// T̄ = Σ_{crossing k} û_k·(F̄_k − F̄_{k+1}); (L̄, L̇̄, ā) from the model's tension adjoint; then per
/// segment ū_k = 𝟙(crossing)·T·(F̄_k − F̄_{k+1}) + L̇̄·ΔṖ_k and
/// ΔP̄_k = L̄·û_k + (I − û_kû_kᵀ)ū_k/|ΔP_k|, ΔṖ̄_k = L̇̄·û_k, scattered to P_{k+1} (+) and P_k (−).
pub fn muscle_point_forces_vjp<M: MuscleModel>(
    model: &M,
    path: &[ViaPoint],
    points: &[Vector3<f64>],
    velocities: &[Vector3<f64>],
    activation: f64,
    forces_bar: &[Vector3<f64>],
) -> MuscleInputsBar {
    let n = points.len();
    let (length, speed) = path_length_and_speed(points, velocities);
    let tension = model.tension(length, speed, activation);
    let segments = n.saturating_sub(1);
    let pair_bar = |k: usize| forces_bar[k] - forces_bar[k + 1];
    let mut tension_bar = 0.0;
    for k in (0..segments).filter(|&k| crosses_links(path, k)) {
        tension_bar += segment(points, k).0.dot(&pair_bar(k));
    }
    let (length_bar, speed_bar, activation_bar) =
        model.tension_vjp(length, speed, activation, tension_bar);
    let mut bar = MuscleInputsBar {
        points: vec![Vector3::zeros(); n],
        velocities: vec![Vector3::zeros(); n],
        activation: activation_bar,
    };
    for k in 0..segments {
        let (u, l) = segment(points, k);
        if l == 0.0 {
            continue;
        }
        let relative_velocity = velocities[k + 1] - velocities[k];
        let mut u_bar = relative_velocity * speed_bar;
        if crosses_links(path, k) {
            u_bar += pair_bar(k) * tension;
        }
        let delta_bar = u * length_bar + (u_bar - u * u.dot(&u_bar)) / l;
        bar.points[k + 1] += delta_bar;
        bar.points[k] -= delta_bar;
        bar.velocities[k + 1] += u * speed_bar;
        bar.velocities[k] -= u * speed_bar;
    }
    bar
}
