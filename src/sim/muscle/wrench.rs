//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links.

use nalgebra::Vector3;

use super::{muscle_point_forces, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::{c, Real};
use crate::sim::contact::{point_force_wrench, point_force_wrench_vjp, point_velocity, point_velocity_vjp};
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::{Model, Muscle};
use crate::spatial::{Force, Motion, Transform};

/// World positions and velocities of a muscle's via points.
fn via_points<T: Real>(muscle: &Muscle, pose: &[Transform<T>], twist: &[Motion<T>]) -> (Vec<Vector3<T>>, Vec<Vector3<T>>) {
    let points: Vec<Vector3<T>> = muscle.path.iter().map(|v| pose[v.link].transform_point(&v.local.map(c))).collect();
    let velocities = muscle.path.iter().zip(&points).map(|(v, p)| point_velocity(&twist[v.link], p)).collect();
    (points, velocities)
}

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = [`point_velocity`]; [`muscle_point_forces`] gives F_k; f_ext,link_k += (P_k × F_k, F_k)
/// (dflex `compute_muscle_force`). `models[m]` is the tension model of `model.muscles[m]`,
/// `activations[m]` its input. Needs the position and velocity stages.
pub fn muscle_wrenches<T: Real, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for ((muscle, tension), &a) in model.muscles.iter().zip(models).zip(activations) {
        let (points, velocities) = via_points(muscle, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        for ((via, p), f) in muscle.path.iter().zip(&points).zip(&forces) {
            let (ang, lin) = point_force_wrench(p, f);
            data.cfrc_ext[via.link] += Force::new(ang, lin);
        }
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
        let (points, velocities) = via_points(muscle, pose, twist);
        let forces = muscle_point_forces(tension, &muscle.path, &points, &velocities, a);
        let mut p_bar = Vec::with_capacity(points.len());
        let mut f_bar = Vec::with_capacity(points.len());
        for ((via, p), f) in muscle.path.iter().zip(&points).zip(&forces) {
            let fb = &bar.cfrc_ext[via.link];
            let (pb, fbi) = point_force_wrench_vjp(p, f, &fb.ang, &fb.lin);
            p_bar.push(pb);
            f_bar.push(fbi);
        }
        let inputs_bar = muscle_point_forces_vjp(tension, &muscle.path, &points, &velocities, a, &f_bar);
        activations_bar[m] += inputs_bar.activation;
        for (k, via) in muscle.path.iter().enumerate() {
            let pb = p_bar[k] + inputs_bar.points[k] + point_velocity_vjp(&twist[via.link], &points[k], &inputs_bar.velocities[k], &mut bar.cvel[via.link]);
            bar.kinematics.pose[via.link].accumulate(&pose[via.link].transform_point_vjp(&via.local, &pb).0);
        }
    }
}
