//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links.

use super::{muscle_point_forces_into, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::Real;
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::Model;
use crate::sim::path::{add_point_wrenches, add_point_wrenches_vjp_into, path_points_into, path_points_vjp};

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = `point_velocity` ([`path_points_into`]); [`muscle_point_forces_into`] gives F_k;
/// f_ext,link_k += (P_k × F_k, F_k) ([`add_point_wrenches`]; dflex `compute_muscle_force`).
/// `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input. Needs
/// the position and velocity stages. Allocates nothing: one path at a time goes through
/// `data.path_work`.
pub fn muscle_wrenches<T: Real, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
    let ForwardDynamics { kinematics, cvel, cfrc_ext, path_work: work, .. } = data;
    for ((muscle, tension), &a) in model.muscles.iter().zip(models).zip(activations) {
        path_points_into(&muscle.path, &kinematics.pose, cvel, work);
        muscle_point_forces_into(tension, &muscle.path, &work.points, &work.velocities, a, &mut work.forces);
        add_point_wrenches(&muscle.path, &work.points, &work.forces, cfrc_ext);
    }
}

/// Adjoint of [`muscle_wrenches`]: given f̄_ext in `bar.cfrc_ext`, adds X̄ into
/// `bar.kinematics.pose`, v̄ into `bar.cvel` and ā into `activations_bar`. Each path's
/// forward is recomputed from the taped poses and twists, in `bar.path_work` (no allocation).
pub fn muscle_wrenches_vjp<M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[f64],
    data: &ForwardDynamics<f64>,
    bar: &mut ForwardDynamicsBar,
    activations_bar: &mut [f64],
) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    let ForwardDynamicsBar { path_work: w, kinematics: kinematics_bar, cvel: cvel_bar, cfrc_ext, .. } = bar;
    for (m, ((muscle, tension), &a)) in model.muscles.iter().zip(models).zip(activations).enumerate() {
        let path = &muscle.path;
        let fwd = &mut w.forward;
        path_points_into(path, pose, twist, fwd);
        let at = muscle_point_forces_into(tension, path, &fwd.points, &fwd.velocities, a, &mut fwd.forces);
        add_point_wrenches_vjp_into(path, &fwd.points, &fwd.forces, cfrc_ext, &mut w.points_bar, &mut w.forces_bar);
        activations_bar[m] += muscle_point_forces_vjp(tension, path, &fwd.points, &fwd.velocities, at, &w.forces_bar, &mut w.geometry);
        // P̄ = the wrenches' share + the geometry's.
        for (total, from_wrench) in w.geometry.points.iter_mut().zip(&w.points_bar) {
            *total += from_wrench;
        }
        path_points_vjp(path, pose, twist, &fwd.points, &w.geometry, &mut kinematics_bar.pose, cvel_bar);
    }
}
