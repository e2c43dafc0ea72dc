//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links,
//! on any lane type (one environment, or four at once in SIMD lanes).

use super::{muscle_point_forces_into, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::Lane;
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::Model;
use crate::sim::path::{add_point_wrenches, add_point_wrenches_vjp_into, path_points_into, path_points_vjp, PathWork, PathWorkBar};
use crate::spatial::{Force, Motion, Transform};

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = `point_velocity` ([`path_points_into`]); [`muscle_point_forces_into`] gives F_k;
/// f_ext,link_k += (P_k × F_k, F_k) ([`add_point_wrenches`]; dflex `compute_muscle_force`).
/// `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input. Needs
/// the position and velocity stages. Allocates nothing: one path at a time goes through
/// `data.path_work`.
pub fn muscle_wrenches<T: Lane, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
    let ForwardDynamics { kinematics, cvel, cfrc_ext, path_work, .. } = data;
    add_muscle_wrenches(model, models, activations, (&kinematics.pose, cvel), cfrc_ext, path_work);
}

/// The stage of [`muscle_wrenches`] on link poses and twists `(pose, twist)`, into `cfrc_ext`,
/// for any lane type.
fn add_muscle_wrenches<T: Lane, M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[T],
    (pose, twist): (&[Transform<T>], &[Motion<T>]),
    cfrc_ext: &mut [Force<T>],
    work: &mut PathWork<T>,
) {
    for ((muscle, tension), &a) in model.muscles.iter().zip(models).zip(activations) {
        path_points_into(&muscle.path, pose, twist, work);
        muscle_point_forces_into(tension, &muscle.path, work, a);
        add_point_wrenches(&muscle.path, &work.points, &work.forces, cfrc_ext);
    }
}

/// Adjoint of [`muscle_wrenches`]: given f̄_ext in `bar.cfrc_ext`, adds X̄ into
/// `bar.kinematics.pose`, v̄ into `bar.cvel` and ā into `activations_bar`. Each path's
/// forward is recomputed from the taped poses and twists, in `bar.path_work` (no allocation).
pub fn muscle_wrenches_vjp<T: Lane<Element = f64>, M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[T],
    data: &ForwardDynamics<T>,
    bar: &mut ForwardDynamicsBar<T>,
    activations_bar: &mut [T],
) {
    let ForwardDynamicsBar { path_work, kinematics, cvel, cfrc_ext, .. } = bar;
    let cotangents = StageBar { cfrc_ext, pose: &mut kinematics.pose, cvel, activations: activations_bar };
    add_muscle_wrenches_vjp(model, models, activations, (&data.kinematics.pose, &data.cvel), cotangents, path_work);
}

/// The cotangents the muscle stage's adjoint reads (f̄_ext) and accumulates into (X̄, v̄, ā).
struct StageBar<'a, T: Lane> {
    cfrc_ext: &'a [Force<T>],
    pose: &'a mut [Transform<T>],
    cvel: &'a mut [Motion<T>],
    activations: &'a mut [T],
}

/// [`muscle_wrenches_vjp`] on link poses and twists, for any lane type.
fn add_muscle_wrenches_vjp<T: Lane<Element = f64>, M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[T],
    (pose, twist): (&[Transform<T>], &[Motion<T>]),
    bar: StageBar<T>,
    w: &mut PathWorkBar<T>,
) {
    for (m, ((muscle, tension), &a)) in model.muscles.iter().zip(models).zip(activations).enumerate() {
        let path = &muscle.path;
        let fwd = &mut w.forward;
        path_points_into(path, pose, twist, fwd);
        let at = muscle_point_forces_into(tension, path, fwd, a);
        add_point_wrenches_vjp_into(path, &fwd.points, &fwd.forces, bar.cfrc_ext, &mut w.points_bar, &mut w.forces_bar);
        bar.activations[m] += muscle_point_forces_vjp(tension, path, fwd, at, &w.forces_bar, &mut w.geometry);
        // P̄ = the wrenches' share + the geometry's.
        for (total, from_wrench) in w.geometry.points.iter_mut().zip(&w.points_bar) {
            *total += from_wrench;
        }
        path_points_vjp(path, pose, twist, &fwd.points, &w.geometry, bar.pose, bar.cvel);
    }
}
