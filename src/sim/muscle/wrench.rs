//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links.

use super::{muscle_point_forces, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::Real;
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::Model;
use crate::sim::path::{add_point_wrenches, add_point_wrenches_vjp, path_points, path_points_vjp};

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = `point_velocity` ([`path_points`]); [`muscle_point_forces`] gives F_k;
/// f_ext,link_k += (P_k × F_k, F_k) ([`add_point_wrenches`]; dflex `compute_muscle_force`).
/// `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input. Needs
/// the position and velocity stages.
pub fn muscle_wrenches<T: Real, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for ((muscle, tension), &a) in model.muscles.iter().zip(models).zip(activations) {
        let (points, velocities) = path_points(&muscle.path, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        add_point_wrenches(&muscle.path, &points, &forces, &mut data.cfrc_ext);
    }
}

/// Adjoint of [`muscle_wrenches`]: given f̄_ext in `bar.cfrc_ext`, adds X̄ into
/// `bar.kinematics.pose`, v̄ into `bar.cvel` and ā into `activations_bar`.
pub fn muscle_wrenches_vjp<M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[f64],
    data: &ForwardDynamics<f64>,
    bar: &mut ForwardDynamicsBar,
    activations_bar: &mut [f64],
) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for (m, ((muscle, tension), &a)) in model.muscles.iter().zip(models).zip(activations).enumerate() {
        let (points, velocities) = path_points(&muscle.path, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        let (p_bar, f_bar) = add_point_wrenches_vjp(&muscle.path, &points, &forces, &bar.cfrc_ext);
        let inputs_bar = muscle_point_forces_vjp(tension, &muscle.path, &points, &velocities, a, &f_bar);
        activations_bar[m] += inputs_bar.activation;
        let points_bar: Vec<_> = p_bar.iter().zip(&inputs_bar.points).map(|(a, b)| a + b).collect();
        path_points_vjp(&muscle.path, pose, twist, &points, &points_bar, &inputs_bar.velocities, &mut bar.kinematics.pose, &mut bar.cvel);
    }
}
