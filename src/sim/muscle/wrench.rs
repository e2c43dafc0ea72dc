//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links,
//! on any lane type (one environment, or four at once in SIMD lanes).

use super::{muscle_point_forces_into, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::Lane;
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::Model;
use crate::sim::path::{add_point_wrenches, add_point_wrenches_vjp_into, path_points_into, path_points_vjp, path_positions_into, path_positions_vjp, PathWork};

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = `point_velocity` ([`path_points_into`]; only the positions, [`path_positions_into`],
/// for a model whose tension ignores the speed, [`MuscleModel::SPEED_DEPENDENT`]);
/// [`muscle_point_forces_into`] gives F_k;
/// f_ext,link_k += (P_k × F_k, F_k) ([`add_point_wrenches`]; dflex `compute_muscle_force`).
/// `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input. Needs
/// the position and velocity stages. Each muscle's path work and tension stay in
/// `data.muscle_paths` and `data.muscle_tensions` for [`muscle_wrenches_vjp`]; their buffers
/// are reused, so after the first call the stage allocates nothing.
pub fn muscle_wrenches<T: Lane, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
    let ForwardDynamics { kinematics, cvel, cfrc_ext, muscle_paths, muscle_tensions, .. } = data;
    muscle_paths.resize_with(model.muscles.len(), PathWork::default);
    muscle_tensions.clear();
    for (((muscle, tension), &a), work) in model.muscles.iter().zip(models).zip(activations).zip(muscle_paths.iter_mut()) {
        if M::SPEED_DEPENDENT {
            path_points_into(&muscle.path, &kinematics.pose, cvel, work);
        } else {
            path_positions_into(&muscle.path, &kinematics.pose, &mut work.points);
            work.velocities.clear();
        }
        muscle_tensions.push(muscle_point_forces_into(tension, &muscle.path, work, a));
        add_point_wrenches(&muscle.path, &work.points, &work.forces, cfrc_ext);
    }
}

/// Adjoint of [`muscle_wrenches`], whose results `data` holds: given f̄_ext in `bar.cfrc_ext`,
/// adds X̄ into `bar.kinematics.pose`, v̄ into `bar.cvel` (none from a speed-independent model)
/// and ā into `activations_bar`, one path at a time through `bar.path_work` (no allocation).
pub fn muscle_wrenches_vjp<T: Lane<Element = f64>, M: MuscleModel>(model: &Model, models: &[M], data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>, activations_bar: &mut [T]) {
    let ForwardDynamicsBar { path_work: w, kinematics, cvel, cfrc_ext, .. } = bar;
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for (m, (muscle, tension)) in model.muscles.iter().zip(models).enumerate() {
        let (path, fwd, at) = (&muscle.path, &data.muscle_paths[m], data.muscle_tensions[m]);
        add_point_wrenches_vjp_into(path, &fwd.points, &fwd.forces, cfrc_ext, &mut w.points_bar, &mut w.forces_bar);
        activations_bar[m] += muscle_point_forces_vjp(tension, path, fwd, at, &w.forces_bar, &mut w.geometry);
        // P̄ = the wrenches' share + the geometry's.
        for (total, from_wrench) in w.geometry.points.iter_mut().zip(&w.points_bar) {
            *total += from_wrench;
        }
        if M::SPEED_DEPENDENT {
            path_points_vjp(path, pose, twist, &fwd.points, &w.geometry, &mut kinematics.pose, cvel);
        } else {
            path_positions_vjp(path, pose, &w.geometry.points, &mut kinematics.pose);
        }
    }
}
