//! Muscle forces along via-point paths (dflex `compute_muscle_force` in `dflex/adjoint.py`'s
//! kernels),
//! behind the [`MuscleModel`] trait: the reference's linear model ([`LinearMuscle`]) and a
//! Hill-type model ([`HillMuscle`]).
//!
//! A muscle's path is a polyline of via points P₀ … P_{n−1}, each fixed on a link; the caller
//! gives their world positions (m) and velocities (m/s). A model turns the path length
//! L = Σ|P_{k+1} − P_k|, its rate L̇ = Σ û_k·(Ṗ_{k+1} − Ṗ_k) and the activation into one tension
//! T (N), which acts along each segment whose two via points lie on **different** links as an
//! equal and opposite pair, F_k += T·û_k at P_k and F_{k+1} −= T·û_k at P_{k+1}. The geometry
//! (length, rate, point forces, their adjoints, and the zero-length rule û = 0) is
//! `sim::path`'s, shared with spatial tendons. The point forces are world-frame;
//! [`muscle_wrenches`], the muscle stage of a substep, turns each into the spatial force
//! (P×F, F) on its link.

mod hill;
mod linear;
mod wrench;

pub use hill::{ActivationDynamics, ForceCurves, HillMuscle, MuscleParamError};
pub use linear::LinearMuscle;
pub use wrench::{muscle_wrenches, muscle_wrenches_vjp};
pub use crate::sim::path::{PathWork, PathWorkBar};

use nalgebra::Vector3;

use crate::scalar::{per_lane, Lane, Real};
use crate::sim::model::ViaPoint;
pub use crate::sim::path::path_length_and_speed;
use crate::sim::path::{path_point_forces_into, path_point_forces_vjp, path_segments_into, path_tension_bar, segments_length, segments_length_and_speed, PathBar, PathCotangents, Segment};

/// A muscle model: the tension of the muscle–tendon unit and its activation dynamics.
pub trait MuscleModel {
    /// Whether the activation is a state of its own that lags the excitation
    /// ([`MuscleModel::next_activation`] depends on the activation); false when the activation
    /// simply is the excitation.
    const ACTIVATION_STATE: bool;

    /// Whether the tension depends on the lengthening speed L̇. When it does not, the muscle
    /// stage skips the via points' velocities, L̇ and their adjoints, whose contributions are
    /// then zero (the reference's linear model, T = a·F_max).
    const SPEED_DEPENDENT: bool;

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

/// The world-frame force (N) at each via point of one muscle (module docs), given the via points'
/// world positions and velocities, in path order, and the activation.
pub fn muscle_point_forces<T: Real, M: MuscleModel>(model: &M, path: &[ViaPoint], points: &[Vector3<T>], velocities: &[Vector3<T>], activation: T) -> Vec<Vector3<T>> {
    let mut work = PathWork { points: points.to_vec(), velocities: velocities.to_vec(), ..PathWork::default() };
    muscle_point_forces_into(model, path, &mut work, activation);
    work.forces
}

/// [`MuscleModel::tension`] lane by lane ([`per_lane`]; for a one-lane scalar, the call itself):
/// muscle code is shared by f64, dual numbers and [`F64x4`](crate::scalar::F64x4).
#[inline(always)]
fn tension_lanes<T: Lane, M: MuscleModel>(model: &M, length: T, speed: T, activation: T) -> T {
    per_lane(length, speed, activation, |l, s, a| model.tension(l, s, a))
}

/// [`MuscleModel::tension_vjp`] lane by lane: given T̄, returns (L̄, L̇̄, ā).
#[inline(always)]
fn tension_vjp_lanes<T: Lane<Element = f64>, M: MuscleModel>(model: &M, at: &TensionAt<T>, tension_bar: T) -> (T, T, T) {
    let (mut length_bar, mut speed_bar, mut activation_bar) = (tension_bar, tension_bar, tension_bar);
    for i in 0..T::LANES {
        let (l, s, a) = model.tension_vjp(at.length.extract(i), at.speed.extract(i), at.activation.extract(i), tension_bar.extract(i));
        length_bar.replace(i, l);
        speed_bar.replace(i, s);
        activation_bar.replace(i, a);
    }
    (length_bar, speed_bar, activation_bar)
}

/// A muscle's tension T(L, L̇, a) (N) with the path length L (m), its rate L̇ (m/s) and the
/// activation a it was computed from: what the forces' adjoint needs of the forward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TensionAt<T> {
    /// L (m).
    pub length: T,
    /// L̇ (m/s); zero (not formed) for a model whose tension ignores it ([`MuscleModel::SPEED_DEPENDENT`]).
    pub speed: T,
    /// a.
    pub activation: T,
    /// T (N).
    pub tension: T,
}

/// The tension of `model` along a path with these segments and via-point velocities
/// ([`segments_length_and_speed`], then [`MuscleModel::tension`]). For a model whose tension
/// ignores the speed ([`MuscleModel::SPEED_DEPENDENT`] false) L̇ is not formed (zero) and
/// `velocities` is not read.
pub fn muscle_tension_at<T: Lane, M: MuscleModel>(model: &M, segments: &[Segment<T>], velocities: &[Vector3<T>], activation: T) -> TensionAt<T> {
    let (length, speed) = if M::SPEED_DEPENDENT { segments_length_and_speed(segments.iter().copied(), velocities) } else { (segments_length(segments), T::zero()) };
    TensionAt { length, speed, activation, tension: tension_lanes(model, length, speed, activation) }
}

/// [`muscle_point_forces`] from `work.points` and `work.velocities`, into `work.segments` and
/// `work.forces` (refilled, their capacity reused: the muscle stage's allocation-free form);
/// returns the tension and its inputs, for the adjoint.
pub fn muscle_point_forces_into<T: Lane, M: MuscleModel>(model: &M, path: &[ViaPoint], work: &mut PathWork<T>, activation: T) -> TensionAt<T> {
    assert_eq!(path.len(), work.points.len(), "muscle_point_forces: one position per via point");
    path_segments_into(&work.points, &mut work.segments);
    let at = muscle_tension_at(model, &work.segments, &work.velocities, activation);
    path_point_forces_into(path, &work.segments, at.tension, &mut work.forces);
    at
}

/// Adjoint of [`muscle_point_forces`] at the forward's segments, velocities (`fwd`) and tension
/// `at` ([`muscle_point_forces_into`]): given F̄ per via point, writes (P̄, Ṗ̄) into `bar`
/// (refilled, its capacity reused) and returns ā.
///
/// T̄ = Σ_{crossing k} û_k·(F̄_k − F̄_{k+1}); (L̄, L̇̄, ā) from the model's tension adjoint; then per
/// segment ū_k = 𝟙(crossing)·T·(F̄_k − F̄_{k+1}) + L̇̄·ΔṖ_k and
/// ΔP̄_k = L̄·û_k + (I − û_kû_kᵀ)ū_k/|ΔP_k|, ΔṖ̄_k = L̇̄·û_k, scattered to P_{k+1} (+) and P_k (−).
pub fn muscle_point_forces_vjp<T: Lane<Element = f64>, M: MuscleModel>(
    model: &M,
    path: &[ViaPoint],
    fwd: &PathWork<T>,
    at: TensionAt<T>,
    forces_bar: &[Vector3<T>],
    bar: &mut PathBar<T>,
) -> T {
    let tension_bar = path_tension_bar(path, &fwd.segments, forces_bar);
    let (length_bar, speed_bar, activation_bar) = tension_vjp_lanes(model, &at, tension_bar);
    let speed = M::SPEED_DEPENDENT.then_some(speed_bar);
    path_point_forces_vjp(path, &fwd.segments, &fwd.velocities, at.tension, PathCotangents { forces: forces_bar, length: length_bar, speed }, bar);
    activation_bar
}
