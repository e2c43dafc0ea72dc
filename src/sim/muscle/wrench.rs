//! The muscle stage of a substep: every muscle's via-point forces as wrenches on their links,
//! for one environment ([`muscle_wrenches`]) or four at once in SIMD lanes ([`MuscleLanes`]).

use super::{muscle_point_forces_into, muscle_point_forces_vjp, MuscleModel};
use crate::scalar::{Lane, Real, F64x4};
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::Model;
use crate::sim::path::{add_point_wrenches, add_point_wrenches_vjp_into, path_points_into, path_points_vjp, PathWork, PathWorkBar};
use crate::spatial::lanes::{pack_slices, unpack_lane};
use crate::spatial::{Force, Motion, Transform};

/// Adds every muscle's forces into `data.cfrc_ext`: the via points P_k = X·local_k move with
/// Ṗ_k = `point_velocity` ([`path_points_into`]); [`muscle_point_forces_into`] gives F_k;
/// f_ext,link_k += (P_k × F_k, F_k) ([`add_point_wrenches`]; dflex `compute_muscle_force`).
/// `models[m]` is the tension model of `model.muscles[m]`, `activations[m]` its input. Needs
/// the position and velocity stages. Allocates nothing: one path at a time goes through
/// `data.path_work`.
pub fn muscle_wrenches<T: Real, M: MuscleModel>(model: &Model, models: &[M], activations: &[T], data: &mut ForwardDynamics<T>) {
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
pub fn muscle_wrenches_vjp<M: MuscleModel>(
    model: &Model,
    models: &[M],
    activations: &[f64],
    data: &ForwardDynamics<f64>,
    bar: &mut ForwardDynamicsBar,
    activations_bar: &mut [f64],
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

/// [`muscle_wrenches_vjp`] on link poses and twists, for f64 or [`F64x4`].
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

/// The muscle stage and its adjoint for up to four environments at once, one per [`F64x4`]
/// lane: their poses, twists, wrenches and cotangents are packed into lanes, the same code as
/// [`muscle_wrenches`] and [`muscle_wrenches_vjp`] runs once, and each lane is unpacked back into
/// its environment. Lane i is bitwise environment i's scalar result (`scalar` module docs). The
/// activations are packed once per control step ([`MuscleLanes::set_activations`]) and their
/// cotangents stay packed over the reverse sweep ([`MuscleLanes::activations_bar`]). The buffers
/// are reused from call to call.
#[derive(Clone, Debug, Default)]
pub struct MuscleLanes {
    activations: Vec<F64x4>,
    activations_bar: Vec<F64x4>,
    pose: Vec<Transform<F64x4>>,
    cvel: Vec<Motion<F64x4>>,
    cfrc_ext: Vec<Force<F64x4>>,
    work: PathWork<F64x4>,
    pose_bar: Vec<Transform<F64x4>>,
    cvel_bar: Vec<Motion<F64x4>>,
    work_bar: PathWorkBar<F64x4>,
}

impl MuscleLanes {
    /// Environment i's activations `activations[i]` for the control step, and ā = 0.
    pub fn set_activations(&mut self, activations: &[&[f64]]) {
        pack_slices(activations.len(), |i| activations[i], &mut self.activations);
        self.activations_bar.clear();
        self.activations_bar.resize(self.activations.len(), nalgebra::zero());
    }

    /// [`muscle_wrenches`] for the `data.len()` ≤ 4 environments of
    /// [`MuscleLanes::set_activations`].
    pub fn muscle_wrenches<M: MuscleModel>(&mut self, model: &Model, models: &[M], data: &mut [ForwardDynamics<f64>]) {
        let n = data.len();
        pack_slices(n, |i| &data[i].kinematics.pose[..], &mut self.pose);
        pack_slices(n, |i| &data[i].cvel[..], &mut self.cvel);
        pack_slices(n, |i| &data[i].cfrc_ext[..], &mut self.cfrc_ext);
        add_muscle_wrenches(model, models, &self.activations, (&self.pose, &self.cvel), &mut self.cfrc_ext, &mut self.work);
        for (i, d) in data.iter_mut().enumerate() {
            unpack_lane(&self.cfrc_ext, i, &mut d.cfrc_ext);
        }
    }

    /// [`muscle_wrenches_vjp`] for the `data.len()` ≤ 4 environments of
    /// [`MuscleLanes::set_activations`]: environment i's forward data `data[i]` and cotangents
    /// `bar[i]`; ā accumulates in the lanes.
    pub fn muscle_wrenches_vjp<M: MuscleModel>(&mut self, model: &Model, models: &[M], data: &[ForwardDynamics<f64>], bar: &mut [ForwardDynamicsBar]) {
        let n = data.len();
        pack_slices(n, |i| &data[i].kinematics.pose[..], &mut self.pose);
        pack_slices(n, |i| &data[i].cvel[..], &mut self.cvel);
        pack_slices(n, |i| &bar[i].cfrc_ext[..], &mut self.cfrc_ext);
        pack_slices(n, |i| &bar[i].kinematics.pose[..], &mut self.pose_bar);
        pack_slices(n, |i| &bar[i].cvel[..], &mut self.cvel_bar);
        let cotangents = StageBar { cfrc_ext: &self.cfrc_ext, pose: &mut self.pose_bar, cvel: &mut self.cvel_bar, activations: &mut self.activations_bar };
        add_muscle_wrenches_vjp(model, models, &self.activations, (&self.pose, &self.cvel), cotangents, &mut self.work_bar);
        for (i, b) in bar.iter_mut().enumerate() {
            unpack_lane(&self.pose_bar, i, &mut b.kinematics.pose);
            unpack_lane(&self.cvel_bar, i, &mut b.cvel);
        }
    }

    /// Environment i's ā accumulated since [`MuscleLanes::set_activations`], into `out`.
    pub fn activations_bar(&self, i: usize, out: &mut [f64]) {
        unpack_lane(&self.activations_bar, i, out);
    }
}
