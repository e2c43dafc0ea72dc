//! Joint forces: springs toward a target, viscous damping, actuation and limit penalties, in
//! generalised coordinates (spec/shac-reference §3.5, dflex `jcalc_tau`, without its −Sᵀf term,
//! which belongs to the dynamics).
//!
//! - Revolute and prismatic (one dof):
//!   τ = −ke·(q − q_target) − kd·q̇ + act·strength + f_limit, with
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

use crate::scalar::{c, re, Real};
use crate::sim::model::{Joint, JointType, Model};

/// The bound a scalar joint currently violates, if any: `Some(lower)` while q < lower,
/// `Some(upper)` while q > upper, `None` inside the range or for an unlimited joint.
pub fn violated_bound(joint: &Joint, q: f64) -> Option<f64> {
    let (lower, upper) = joint.range?;
    if q < lower {
        Some(lower)
    } else if q > upper {
        Some(upper)
    } else {
        None
    }
}

/// The generalised force of a revolute or prismatic joint (N or N·m):
///
/// τ = −ke·(q − q_target) − kd·q̇ + applied + [limit_ke·(bound − q) − limit_kd·q̇ while violated],
///
/// where `applied` = act·strength is the actuator force on this dof ([`actuator_forces`]).
/// Source: spec/shac-reference §3.5, with limit damping only while violated (module docs).
pub fn scalar_joint_force<T: Real>(joint: &Joint, q: T, qd: T, applied: T) -> T {
    let mut tau =
        -c::<T>(joint.stiffness) * (q - c(joint.target)) - c::<T>(joint.damping) * qd + applied;
    if let Some(bound) = violated_bound(joint, re(q)) {
        tau += c::<T>(joint.limit_ke) * (c::<T>(bound) - q) - c::<T>(joint.limit_kd) * qd;
    }
    tau
}

/// Adjoint of [`scalar_joint_force`]: given τ̄, returns (q̄, q̇̄, applied̄) =
/// (−(ke + limit_ke·𝟙(violated))·τ̄, −(kd + limit_kd·𝟙(violated))·τ̄, τ̄).
pub fn scalar_joint_force_vjp(joint: &Joint, q: f64, tau_bar: f64) -> (f64, f64, f64) {
    let (mut ke, mut kd) = (joint.stiffness, joint.damping);
    if violated_bound(joint, q).is_some() {
        ke += joint.limit_ke;
        kd += joint.limit_kd;
    }
    (-ke * tau_bar, -kd * tau_bar, tau_bar)
}

/// The generalised force of a ball joint (N·m, three components along the joint's angular
/// velocity coordinates): τ = −kd·ω − ke·r, with r = (x, y, z) the imaginary part of the joint
/// quaternion. Source: spec/shac-reference §3.5 (dflex `jcalc_tau`, ball).
///
/// The law holds whichever frame ω is expressed in (sim::integrate's `AngularFrame`): r's
/// imaginary part is sin(θ/2)·axis, and a rotation's axis has the same coordinates in the parent
/// and the child frame. It is the reference's spring, quirk included: r is not sign-normalised,
/// so for w < 0 (a rotation by φ ∈ (π, 2π)) it unwinds φ back through π to 0, the long way round,
/// with potential 2·ke·(1 − w) maximal at w = −1.
pub fn ball_joint_force<T: Real>(
    joint: &Joint,
    r: &Quaternion<T>,
    omega: &Vector3<T>,
) -> Vector3<T> {
    omega * (-c::<T>(joint.damping)) - r.imag() * c::<T>(joint.stiffness)
}

/// Adjoint of [`ball_joint_force`] (it is linear): r̄ = (0, −ke·τ̄), ω̄ = −kd·τ̄.
pub fn ball_joint_force_vjp(
    joint: &Joint,
    tau_bar: &Vector3<f64>,
) -> (Quaternion<f64>, Vector3<f64>) {
    let imag = tau_bar * (-joint.stiffness);
    (Quaternion::new(0.0, imag.x, imag.y, imag.z), tau_bar * (-joint.damping))
}

/// Every revolute and prismatic joint of `model` as the reference runs it
/// ([`with_reference_limit_damping`]); ball, free and fixed joints have no limit damping in the
/// reference (spec §3.5) and are left as they are.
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
/// [`scalar_joint_force`] then equals dflex's `jcalc_tau` exactly (spec/shac-reference §3.5,
/// "Quirk"). Use it when building reference-faithful task configurations.
pub fn with_reference_limit_damping(joint: &Joint) -> Joint {
    Joint { damping: joint.damping + joint.limit_kd, limit_kd: 0.0, ..joint.clone() }
}

/// The generalised actuator forces (nv): τ_dof = Σ over the actuators on that dof of gear·u
/// (N or N·m), with `ctrl` the actuator inputs u in model order.
pub fn actuator_forces<T: Real>(model: &Model, ctrl: &[T]) -> Vec<T> {
    assert_eq!(ctrl.len(), model.actuators.len(), "actuator_forces: one control per actuator");
    let mut tau = vec![T::zero(); model.nv];
    for (act, &u) in model.actuators.iter().zip(ctrl) {
        tau[act.dof] += c::<T>(act.gear) * u;
    }
    tau
}

/// Adjoint of [`actuator_forces`]: ū_a = gear_a·τ̄(dof_a).
pub fn actuator_forces_vjp(model: &Model, tau_bar: &[f64]) -> Vec<f64> {
    model.actuators.iter().map(|a| a.gear * tau_bar[a.dof]).collect()
}

/// The four position coordinates of a ball or free joint's quaternion at `start` in q, ordered
/// (w, x, y, z) as in MuJoCo.
pub fn quaternion_at<T: Real>(q: &[T], start: usize) -> Quaternion<T> {
    Quaternion::new(q[start], q[start + 1], q[start + 2], q[start + 3])
}

/// Every joint's force plus the actuator forces, as one generalised-force vector (nv):
/// τ = joint forces (per type, module docs) + [`actuator_forces`]. `q` has nq entries, `qd` nv,
/// `ctrl` one per actuator.
pub fn joint_forces<T: Real>(model: &Model, q: &[T], qd: &[T], ctrl: &[T]) -> Vec<T> {
    assert_eq!((q.len(), qd.len()), (model.nq, model.nv), "joint_forces: q and q̇ sizes");
    let mut tau = actuator_forces(model, ctrl);
    for link in &model.links {
        let j = &link.joint;
        let (qs, vs) = (j.q_start, j.v_start);
        match j.kind {
            JointType::Revolute | JointType::Prismatic => {
                tau[vs] = scalar_joint_force(j, q[qs], qd[vs], tau[vs]);
            }
            JointType::Ball => {
                let omega = Vector3::new(qd[vs], qd[vs + 1], qd[vs + 2]);
                let t = ball_joint_force(j, &quaternion_at(q, qs), &omega);
                for k in 0..3 {
                    tau[vs + k] += t[k];
                }
            }
            JointType::Free | JointType::Fixed => {}
        }
    }
    tau
}

/// Adjoint of [`joint_forces`]: given τ̄ (nv), returns (q̄ (nq), q̇̄ (nv), ū (one per actuator)).
pub fn joint_forces_vjp(
    model: &Model,
    q: &[f64],
    tau_bar: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut q_bar = vec![0.0; model.nq];
    let mut qd_bar = vec![0.0; model.nv];
    for link in &model.links {
        let j = &link.joint;
        let (qs, vs) = (j.q_start, j.v_start);
        match j.kind {
            JointType::Revolute | JointType::Prismatic => {
                let (qb, qdb, _) = scalar_joint_force_vjp(j, q[qs], tau_bar[vs]);
                q_bar[qs] += qb;
                qd_bar[vs] += qdb;
            }
            JointType::Ball => {
                let tb = Vector3::new(tau_bar[vs], tau_bar[vs + 1], tau_bar[vs + 2]);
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
    (q_bar, qd_bar, actuator_forces_vjp(model, tau_bar))
}

/// [`scalar_joint_force`] flattened for the gradient oracles: x = (q, q̇, applied) ↦ (τ).
pub struct ScalarJointCheck(pub Joint);

impl shac_oracles::GenericFunction for ScalarJointCheck {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![scalar_joint_force(&self.0, x[0], x[1], x[2])]
    }
}

impl ScalarJointCheck {
    /// The adjoint in the flattened layout, from [`scalar_joint_force_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (q, qd, applied) = scalar_joint_force_vjp(&self.0, x[0], ybar[0]);
        vec![q, qd, applied]
    }
}

/// The `shac check` entries of this module: the scalar joint force below, inside and above its
/// range, q kept ≥ 0.05 rad from each bound (the finite differences move it by ≤ 10⁻⁴).
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use rand::RngExt;
    use shac_oracles::check::dot_product_test_random;
    vec![shac_oracles::NamedCheck {
        name: "sim::joint: revolute/prismatic force with spring, damping, actuation and limits",
        run: |rng, opts| {
            let (lower, upper) = (-0.5, 0.8);
            let joint = Joint {
                name: String::new(),
                kind: JointType::Revolute,
                axis: Vector3::z(),
                q_start: 0,
                v_start: 0,
                stiffness: rng.random_range(0.0..5.0),
                damping: rng.random_range(0.0..2.0),
                armature: 0.0,
                target: rng.random_range(-0.3..0.3),
                range: Some((lower, upper)),
                limit_ke: rng.random_range(10.0..1000.0),
                limit_kd: rng.random_range(0.0..10.0),
            };
            let q = match rng.random_range(0..3) {
                0 => rng.random_range(lower - 1.0..lower - 0.05),
                1 => rng.random_range(lower + 0.05..upper - 0.05),
                _ => rng.random_range(upper + 0.05..upper + 1.0),
            };
            let x = [q, rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)];
            let f = ScalarJointCheck(joint);
            dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
        },
    }]
}
