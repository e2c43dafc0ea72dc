//! Joint forces: the passive springs toward a target, viscous damping and limit penalties
//! (summed into `qfrc_passive` by `sim::passive`), and the actuators' gear·u (into
//! `qfrc_actuator`), in generalised coordinates (dflex `jcalc_tau` in
//! `dflex/sim.py`/`adjoint.py`, without its −Sᵀf term, which belongs to the dynamics).
//!
//! - Revolute and prismatic (one dof):
//!   τ = −ke·(q − q_target) − kd·q̇ + f_limit, with
//!   f_limit = limit_ke·(lower − q) − limit_kd·q̇ while q < lower,
//!   f_limit = limit_ke·(upper − q) − limit_kd·q̇ while q > upper, and 0 inside the range.
//!   Units: N (prismatic) or N·m (revolute).
//! - Ball (three dofs): τ = −kd·ω − ke·r, r the imaginary part of the joint quaternion, a spring
//!   toward the identity (N·m).
//! - Free and fixed: no joint force.
//!
//! **Deviation from the reference** (docs/deviations.md): dflex applies −limit_kd·q̇ at every
//! instant. Here limit damping acts only while the limit is violated, as `Joint::limit_kd`
//! documents. [`with_reference_limit_damping`] reproduces the reference exactly by moving
//! `limit_kd` into `damping`.
//!
//! The limit branch is chosen on the real part of q ([`re`]), so f64 and dual numbers take the
//! same branch; the force is continuous at the bounds and has a kink there.

use nalgebra::{Quaternion, Vector3};

use crate::scalar::{c, re, Lane, Real};
use crate::sim::kinematics::Kinematics;
use crate::sim::model::{Joint, JointType, Model};
use crate::sim::tendon::{add_spatial_pulls, add_spatial_pulls_vjp, TendonPath};
use crate::spatial::{Motion, Transform};

/// The bound a scalar joint currently violates, if any: `Some(lower)` while q < lower,
/// `Some(upper)` while q > upper, `None` inside the range or for an unlimited joint.
pub fn violated_bound(joint: &Joint, q: f64) -> Option<f64> {
    range_violation(joint.range, q)
}

/// The bound of `range` = (lower, upper) that x violates: `Some(lower)` while x < lower,
/// `Some(upper)` while x > upper, `None` inside it or without a range. Joint and tendon limits
/// both switch their penalty on with it.
pub fn range_violation(range: Option<(f64, f64)>, x: f64) -> Option<f64> {
    let (lower, upper) = range?;
    if x < lower {
        Some(lower)
    } else if x > upper {
        Some(upper)
    } else {
        None
    }
}

/// The passive generalised force of a revolute or prismatic joint (N or N·m):
///
/// τ = −ke·(q − q_target) − kd·q̇ + [limit_ke·(bound − q) − limit_kd·q̇ while violated].
///
/// Source: dflex `jcalc_tau` (its −Sᵀf term belongs to the dynamics and its actuation to
/// [`actuator_forces`]), with limit damping only while violated (module docs).
pub fn scalar_joint_force<T: Lane>(joint: &Joint, q: T, qd: T) -> T {
    let mut tau = q;
    for i in 0..T::LANES {
        tau.replace(i, scalar_joint_force_at(joint, q.extract(i), qd.extract(i)));
    }
    tau
}

/// [`scalar_joint_force`] of one lane, where the limit branch is taken.
fn scalar_joint_force_at<T: Real>(joint: &Joint, q: T, qd: T) -> T {
    let mut tau = -c::<T>(joint.stiffness) * (q - c(joint.target)) - c::<T>(joint.damping) * qd;
    if let Some(bound) = violated_bound(joint, re(q)) {
        tau += c::<T>(joint.limit_ke) * (c::<T>(bound) - q) - c::<T>(joint.limit_kd) * qd;
    }
    tau
}

/// Adjoint of [`scalar_joint_force`]: given τ̄, returns (q̄, q̇̄) =
/// (−(ke + limit_ke·𝟙(violated))·τ̄, −(kd + limit_kd·𝟙(violated))·τ̄), lane by lane.
pub fn scalar_joint_force_vjp<T: Lane<Element = f64>>(joint: &Joint, q: T, tau_bar: T) -> (T, T) {
    let (mut q_bar, mut qd_bar) = (tau_bar, tau_bar);
    for i in 0..T::LANES {
        let (mut ke, mut kd) = (joint.stiffness, joint.damping);
        if violated_bound(joint, q.extract(i)).is_some() {
            ke += joint.limit_ke;
            kd += joint.limit_kd;
        }
        q_bar.replace(i, -ke * tau_bar.extract(i));
        qd_bar.replace(i, -kd * tau_bar.extract(i));
    }
    (q_bar, qd_bar)
}

/// The generalised force of a ball joint (N·m, three components along the joint's angular
/// velocity coordinates): τ = −kd·ω − ke·r, with r = (x, y, z) the imaginary part of the joint
/// quaternion. Source: dflex `jcalc_tau` (ball).
///
/// The law holds whichever frame ω is expressed in (parent or child frame): r's
/// imaginary part is sin(θ/2)·axis, and a rotation's axis has the same coordinates in the parent
/// and the child frame. It is the reference's spring, quirk included: r is not sign-normalised,
/// so for w < 0 (a rotation by φ ∈ (π, 2π)) it unwinds φ back through π to 0, the long way round,
/// with potential 2·ke·(1 − w) maximal at w = −1.
pub fn ball_joint_force<T: Lane>(
    joint: &Joint,
    r: &Quaternion<T>,
    omega: &Vector3<T>,
) -> Vector3<T> {
    omega * (-c::<T>(joint.damping)) - r.imag() * c::<T>(joint.stiffness)
}

/// Adjoint of [`ball_joint_force`] (it is linear): r̄ = (0, −ke·τ̄), ω̄ = −kd·τ̄.
pub fn ball_joint_force_vjp<T: Lane>(
    joint: &Joint,
    tau_bar: &Vector3<T>,
) -> (Quaternion<T>, Vector3<T>) {
    let imag = tau_bar * c::<T>(-joint.stiffness);
    (Quaternion::new(T::zero(), imag.x, imag.y, imag.z), tau_bar * c::<T>(-joint.damping))
}

/// Every revolute and prismatic joint of `model` as the reference runs it
/// ([`with_reference_limit_damping`]); ball, free and fixed joints have no limit damping in the
/// reference and are left as they are.
pub fn with_reference_limit_damping_all(model: &Model) -> Model {
    let mut out = model.clone();
    for link in &mut out.links {
        if matches!(link.joint.kind, JointType::Revolute | JointType::Prismatic) {
            link.joint = with_reference_limit_damping(&link.joint);
        }
    }
    out
}

/// The joint as the reference simulator runs it: limit damping applied at every instant.
/// Returns a copy with `damping + limit_kd` as its damping and `limit_kd = 0`, so that
/// [`scalar_joint_force`] then equals dflex's `jcalc_tau` exactly. Use it when building reference-faithful task configurations.
pub fn with_reference_limit_damping(joint: &Joint) -> Joint {
    Joint { damping: joint.damping + joint.limit_kd, limit_kd: 0.0, ..joint.clone() }
}

/// The generalised actuator forces (nv) into `qfrc_actuator`: τ_dof = Σ over the actuators on
/// that dof of gear·u (N or N·m), with `ctrl` the actuator inputs u in model order; a tendon
/// actuator pulls its tendon with F = gear·u through the moment arms J = ∂L/∂q (MuJoCo's
/// `actuator_moment` = gear·J): cᵢ·gear·u on each joint i of a fixed tendon, Jᵀ(gear·u) from
/// the link poses and subspaces `kin` for a spatial one (`tendon::add_spatial_pulls`).
#[track_caller]
pub fn actuator_forces<T: Real>(model: &Model, ctrl: &[T], kin: &Kinematics<T>, qfrc_actuator: &mut [T]) {
    joint_actuator_forces(model, ctrl, qfrc_actuator);
    let pulls: Vec<_> = spatial_actuators(model).map(|(k, t)| (t, c::<T>(model.actuators[k].gear) * ctrl[k])).collect();
    if !pulls.is_empty() {
        add_spatial_pulls(model, kin, &pulls, qfrc_actuator);
    }
}

/// The actuators that pull spatial tendons, as (actuator, tendon) in model order.
pub fn spatial_actuators(model: &Model) -> impl Iterator<Item = (usize, usize)> + '_ {
    model.actuators.iter().enumerate().filter_map(|(k, a)| a.tendon.filter(|&t| matches!(model.tendons[t].path, TendonPath::Spatial(_))).map(|t| (k, t)))
}

/// The part of [`actuator_forces`] that needs no poses, on any lane type: `qfrc_actuator` set to
/// gear·u of the joint actuators and cᵢ·gear·u of the fixed-tendon ones (spatial-tendon
/// actuators add nothing here).
#[track_caller]
pub fn joint_actuator_forces<T: Lane>(model: &Model, ctrl: &[T], qfrc_actuator: &mut [T]) {
    assert_eq!((ctrl.len(), qfrc_actuator.len()), (model.actuators.len(), model.nv), "actuator_forces: one control per actuator, one force per dof");
    qfrc_actuator.iter_mut().for_each(|x| *x = T::zero());
    for (act, &u) in model.actuators.iter().zip(ctrl) {
        match act.tendon.map(|t| &model.tendons[t].path) {
            None => qfrc_actuator[act.dof] += c::<T>(act.gear) * u,
            Some(TendonPath::Fixed(joints)) => {
                for j in joints {
                    qfrc_actuator[j.dof] += c::<T>(j.coef * act.gear) * u;
                }
            }
            Some(TendonPath::Spatial(_)) => {}
        }
    }
}

/// Adjoint of [`actuator_forces`] with τ̄ = `qfrc_bar`: adds ū_a += gear_a·τ̄(dof_a) into
/// `ctrl_bar` (a fixed-tendon actuator: ū_a += gear_a·Σᵢ cᵢ τ̄(dofᵢ) over its tendon's joints; a
/// spatial one: ū_a += gear_a·F̄ with F̄ = J τ̄, adding the moment arms' cotangents X̄ into
/// `pose_bar` and S̄ into `subspace_bar`). `kin` is the forward's.
#[track_caller]
pub fn actuator_forces_vjp(
    model: &Model,
    ctrl: &[f64],
    kin: &Kinematics<f64>,
    qfrc_bar: &[f64],
    ctrl_bar: &mut [f64],
    pose_bar: &mut [Transform<f64>],
    subspace_bar: &mut [Motion<f64>],
) {
    joint_actuator_forces_vjp(model, qfrc_bar, ctrl_bar);
    let (pulled, pulls): (Vec<_>, Vec<_>) = spatial_actuators(model).map(|(k, t)| (k, (t, model.actuators[k].gear * ctrl[k]))).unzip();
    if !pulls.is_empty() {
        let force_bar = add_spatial_pulls_vjp(model, kin, &pulls, qfrc_bar, pose_bar, subspace_bar);
        for (k, f_bar) in pulled.into_iter().zip(force_bar) {
            ctrl_bar[k] += model.actuators[k].gear * f_bar;
        }
    }
}

/// Adjoint of [`joint_actuator_forces`] with τ̄ = `qfrc_bar`: adds ū_a += gear_a·τ̄(dof_a) (a
/// fixed-tendon actuator: gear_a·Σᵢ cᵢ τ̄(dofᵢ)) into `ctrl_bar`.
#[track_caller]
pub fn joint_actuator_forces_vjp<T: Lane>(model: &Model, qfrc_bar: &[T], ctrl_bar: &mut [T]) {
    assert_eq!(ctrl_bar.len(), model.actuators.len(), "actuator_forces_vjp: one cotangent per actuator");
    for (k, a) in model.actuators.iter().enumerate() {
        match a.tendon.map(|t| &model.tendons[t].path) {
            None => ctrl_bar[k] += c::<T>(a.gear) * qfrc_bar[a.dof],
            Some(TendonPath::Fixed(joints)) => ctrl_bar[k] += c::<T>(a.gear) * joints.iter().fold(c::<T>(-0.0), |acc, j| acc + c::<T>(j.coef) * qfrc_bar[j.dof]),
            Some(TendonPath::Spatial(_)) => {}
        }
    }
}

/// The four position coordinates of a ball or free joint's quaternion at `start` in q, ordered
/// (w, x, y, z) as in MuJoCo.
pub fn quaternion_at<T: Lane>(q: &[T], start: usize) -> Quaternion<T> {
    Quaternion::new(q[start], q[start + 1], q[start + 2], q[start + 3])
}

/// Every joint's passive force (module docs) added into `qfrc` (nv): revolute and prismatic by
/// [`scalar_joint_force`], ball by [`ball_joint_force`], free and fixed none.
pub fn add_joint_forces<T: Lane>(model: &Model, q: &[T], qd: &[T], qfrc: &mut [T]) {
    for link in &model.links {
        let j = &link.joint;
        let (qs, vs) = (j.q_start, j.v_start);
        match j.kind {
            JointType::Revolute | JointType::Prismatic => qfrc[vs] += scalar_joint_force(j, q[qs], qd[vs]),
            JointType::Ball => {
                let omega = Vector3::new(qd[vs], qd[vs + 1], qd[vs + 2]);
                let t = ball_joint_force(j, &quaternion_at(q, qs), &omega);
                for k in 0..3 {
                    qfrc[vs + k] += t[k];
                }
            }
            JointType::Free | JointType::Fixed => {}
        }
    }
}

/// Adjoint of [`add_joint_forces`]: given τ̄ (nv), adds q̄ (nq) into `q_bar` and q̇̄ (nv) into
/// `qd_bar`.
pub fn add_joint_forces_vjp<T: Lane<Element = f64>>(model: &Model, q: &[T], qfrc_bar: &[T], q_bar: &mut [T], qd_bar: &mut [T]) {
    for link in &model.links {
        let j = &link.joint;
        let (qs, vs) = (j.q_start, j.v_start);
        match j.kind {
            JointType::Revolute | JointType::Prismatic => {
                let (qb, qdb) = scalar_joint_force_vjp(j, q[qs], qfrc_bar[vs]);
                q_bar[qs] += qb;
                qd_bar[vs] += qdb;
            }
            JointType::Ball => {
                let tb = Vector3::new(qfrc_bar[vs], qfrc_bar[vs + 1], qfrc_bar[vs + 2]);
                let (rb, wb) = ball_joint_force_vjp(j, &tb);
                for (k, v) in [rb.w, rb.i, rb.j, rb.k].into_iter().enumerate() {
                    q_bar[qs + k] += v;
                }
                for k in 0..3 {
                    qd_bar[vs + k] += wb[k];
                }
            }
            JointType::Free | JointType::Fixed => {}
        }
    }
}
