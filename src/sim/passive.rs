//! The passive stage of a substep (MuJoCo's `mj_passive`, engine_passive.c): every passive
//! generalised force, summed into `ForwardDynamics::qfrc_passive`.
//!
//! Terms, in MuJoCo's order:
//! - joint springs toward a target, viscous damping and limit penalties
//!   ([`add_joint_forces`], `sim::joint`);
//! - tendon spring-dampers and limit penalties, fixed and spatial ([`add_tendon_forces`],
//!   `sim::tendon`; none unless the model file has `<tendon>`);
//! - fluid forces of the inertia-box model ([`add_fluid_forces`], `sim::fluid`; none unless the
//!   model's medium is active).
//!
//! **Adding a term**: write
//! its forward as `add_…(model, …, &mut data.qfrc_passive)` reading any of the position and
//! velocity stages' fields (`data.kinematics`, `data.cvel`), call it in [`passive_forces`], and
//! its adjoint in [`passive_forces_vjp`], which reads τ̄ = `bar.qfrc` and **adds** into `bar.q`,
//! `bar.qd`, and for terms that read poses or twists into `bar.kinematics.pose` and `bar.cvel`
//! (the position and velocity stages' adjoints run afterwards and push those into q̄, q̇̄). A
//! term that is a body wrench rather than a generalised force may instead add into
//! `data.cfrc_ext` (forward) and read `bar.cfrc_ext` (adjoint), as contact does. Each term
//! needs its dot-product test (`sim::check`, `proptests/`).

use super::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use super::fluid::{add_fluid_forces, add_fluid_forces_vjp};
use super::joint::{add_joint_forces, add_joint_forces_vjp};
use super::tendon::{add_tendon_forces, add_tendon_forces_vjp, TendonForcesBar};
use super::model::Model;
use crate::scalar::{Lane, Real};

/// The passive stage at (q, q̇): zeroes `data.qfrc_passive` and sums every term (module docs)
/// into it. Needs the position and velocity stages (for terms that read them).
pub fn passive_forces<T: Real>(model: &Model, q: &[T], qd: &[T], data: &mut ForwardDynamics<T>) {
    data.qfrc_passive.iter_mut().for_each(|x| *x = T::zero());
    add_joint_forces(model, q, qd, &mut data.qfrc_passive);
    add_tendon_forces(model, q, qd, &data.kinematics, &data.cvel, &mut data.qfrc_passive);
    add_fluid_forces(model, &data.kinematics, &data.cvel, &mut data.qfrc_passive);
}

/// Adjoint of [`passive_forces`]: with τ̄ = `bar.qfrc` (the cotangent of `qfrc_passive`, set by
/// the acceleration stage's adjoint), adds every term's cotangents into `bar` (module docs).
/// `data` is the forward's.
pub fn passive_forces_vjp(model: &Model, q: &[f64], data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar) {
    let ForwardDynamicsBar { qfrc, q: q_bar, qd: qd_bar, kinematics, cvel, .. } = bar;
    add_joint_forces_vjp(model, q, qfrc, q_bar, qd_bar);
    let tendons_bar = TendonForcesBar { q: &mut q_bar[..], qd: &mut qd_bar[..], pose: &mut kinematics.pose, subspace: &mut kinematics.subspace, cvel: &mut cvel[..] };
    add_tendon_forces_vjp(model, q, &data.kinematics, &data.cvel, qfrc, tendons_bar);
    add_fluid_forces_vjp(model, &data.kinematics, &data.cvel, qfrc, &mut kinematics.pose, &mut kinematics.subspace, cvel);
}

/// Whether the passive stage of `model` is its joint forces alone (no tendons, no active
/// medium): then [`joint_passive_forces`] is its passive stage on any lane type.
pub fn joint_forces_only(model: &Model) -> bool {
    model.tendons.is_empty() && !model.medium.is_active()
}

/// [`passive_forces`] of a model whose passive stage is its joint forces alone
/// ([`joint_forces_only`]), on any lane type: the same operations, lane by lane.
pub fn joint_passive_forces<T: Lane>(model: &Model, q: &[T], qd: &[T], data: &mut ForwardDynamics<T>) {
    debug_assert!(joint_forces_only(model));
    data.qfrc_passive.iter_mut().for_each(|x| *x = T::zero());
    add_joint_forces(model, q, qd, &mut data.qfrc_passive);
}

/// Adjoint of [`joint_passive_forces`] ([`passive_forces_vjp`] of such a model).
pub fn joint_passive_forces_vjp<T: Lane<Element = f64>>(model: &Model, q: &[T], bar: &mut ForwardDynamicsBar<T>) {
    let ForwardDynamicsBar { qfrc, q: q_bar, qd: qd_bar, .. } = bar;
    add_joint_forces_vjp(model, q, qfrc, q_bar, qd_bar);
}
