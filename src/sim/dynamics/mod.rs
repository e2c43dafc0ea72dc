//! The smooth dynamics of a substep, split as MuJoCo's `mj_forward` is (engine_forward.c), each
//! stage reading and writing named fields of [`ForwardDynamics`] (MuJoCo's `mjData`), and
//! each stage's adjoint accumulating into [`ForwardDynamicsBar`]:
//!
//! | stage | computes | fields written | algorithm |
//! |---|---|---|---|
//! | [`position_stage`] | link poses X_i(q), motion subspace S, world inertias I_i | `kinematics` | forward kinematics (`sim::kinematics`) |
//! | [`velocity_stage`] | link twists v_i(q, q̇) | `cvel` | Featherstone eq. 3.29 |
//! | (passive, `sim::passive`) | joint springs, damping, limits | `qfrc_passive` | per joint |
//! | (external, `sim::contact`, `sim::muscle`) | contact and muscle wrenches | `cfrc_ext` | per point |
//! | (actuation, `sim::joint::actuator_forces`) | gear·u | `qfrc_actuator` | per actuator |
//! | [`acceleration_stage`] | c(q, q̇) − Σ Jᵢᵀ f_ext,i; with [`MassMatrixMode::Refresh`] H + diag(armature) and H = LᵀL; q̈ = H⁻¹(τ − c) | `cacc`, `cfrc_int`, `qfrc_bias`, `crb`, `qm`, `qld`, `qacc` | RNEA ([`rnea`]), CRBA ([`crba`]), tree Cholesky (`linalg::cholesky`) |
//!
//! with τ = `qfrc_passive` + `qfrc_actuator` + `qfrc_applied`. World-frame spatial vectors
//! throughout (`sim::kinematics`). [`forward_dynamics`] runs the stages with τ given (the
//! public, length-checked entry point). The adjoints run in reverse:
//! [`acceleration_stage_vjp`] (yields τ̄, f̄_ext and the twists' cotangents), then the callers'
//! passive/contact/muscle adjoints add pose and twist cotangents into [`ForwardDynamicsBar`],
//! then [`velocity_stage_vjp`] and [`position_stage_vjp`] give q̇̄ and q̄. With a cached factor,
//! H̄ accumulates in `ForwardDynamicsBar::qm` until the adjoint of the substep that formed H
//! (mode `Refresh`) pushes it into that substep's q̄.
//!
//! The stages' kernels check no lengths: the workspace is made for the model
//! ([`ForwardDynamics::new`]) and the public entry points check the state once.

pub mod crba;
mod data;
pub mod rnea;

pub use crba::{crb, crb_vjp};
pub use data::{ForwardDynamics, ForwardDynamicsBar};
pub use rnea::{rne, rne_vjp};

use super::kinematics::{body_velocities, body_velocities_vjp, forward_kinematics, forward_kinematics_at, forward_kinematics_vjp};
use super::model::Model;
use super::state::{check_len, StateError};
use crate::linalg::cholesky::{ltl_factor_lanes, ltl_solve_in_place, ltl_solve_vjp, CholeskyError};
use crate::scalar::{non_finite_lanes, Lane, Real};
use crate::spatial::{Force, Motion};

/// Why forward dynamics failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// A state, force or cotangent vector has the wrong length.
    #[error(transparent)]
    State(#[from] StateError),
    /// The mass matrix's factorisation failed structurally (a parent array or a length that
    /// does not fit; a programmer error).
    #[error("mass matrix: {0}")]
    MassMatrix(#[from] CholeskyError),
    /// The mass matrix is singular or not finite (e.g. a massless link without armature): the
    /// failing pivot's dof, with the joint and body it belongs to.
    #[error("the mass matrix is not positive definite at dof {dof} (joint \"{joint}\" of body \"{body}\", pivot {pivot:e}): the bodies this dof moves need mass and inertia along it, or the joint armature")]
    SingularMassMatrix {
        /// The dof of the failing pivot.
        dof: usize,
        /// Its joint's name.
        joint: String,
        /// Its body's name.
        body: String,
        /// The pivot's value (its real part).
        pivot: f64,
    },
    /// A result is NaN or infinite (a non-finite input, or a state far outside the model's range).
    #[error("{quantity}[{index}] is {value}, not finite")]
    NonFinite {
        /// Which result (q̈, q̄, q̇̄, τ̄).
        quantity: &'static str,
        /// Its first non-finite entry.
        index: usize,
        /// That entry's value (its real part).
        value: f64,
    },
}

/// Reports through `fail(lane, NonFinite)` each lane with a non-finite entry in `v` (on the real
/// part), at its first such entry.
fn check_finite<T: Lane>(quantity: &'static str, v: &[T], fail: &mut dyn FnMut(usize, DynamicsError)) {
    for (lane, index, value) in non_finite_lanes(v) {
        fail(lane, DynamicsError::NonFinite { quantity, index, value });
    }
}

/// Runs a lane stage on a one-lane scalar: its first reported failure as the `Err`.
fn first_failure(stage: impl FnOnce(&mut dyn FnMut(usize, DynamicsError))) -> Result<(), DynamicsError> {
    let mut first = None;
    stage(&mut |_, e| {
        first.get_or_insert(e);
    });
    first.map_or(Ok(()), Err)
}

/// A failed pivot of H's factorisation as [`DynamicsError::SingularMassMatrix`], naming the dof's
/// joint and body; other Cholesky errors pass through.
fn named_pivot(model: &Model, e: CholeskyError) -> DynamicsError {
    match e {
        CholeskyError::NonPositivePivot { index, value } => {
            let link = model.links.iter().find(|l| (l.joint.v_start..l.joint.v_start + l.joint.kind.nv()).contains(&index));
            DynamicsError::SingularMassMatrix {
                dof: index,
                joint: link.map_or_else(String::new, |l| l.joint.name.clone()),
                body: link.map_or_else(String::new, |l| l.name.clone()),
                pivot: value,
            }
        }
        other => other.into(),
    }
}

/// Whether the acceleration stage forms and factors H at this call or reuses the last one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MassMatrixMode {
    /// Form H(q) + diag(armature) and its Cholesky factor now.
    Refresh,
    /// Reuse H and L from the last `Refresh` call (dflex's `MM_caching_frequency`).
    Cached,
}

/// Forward dynamics q̈ = H(q)⁻¹(τ − c(q, q̇) + Σ Jᵢᵀ f_ext,i) with τ given (no passive or
/// actuator forces: `tau` goes into `qfrc_applied`): [`position_stage`], [`velocity_stage`]
/// and [`acceleration_stage`] in a row. `tau` is the generalised force (N, N·m) per dof;
/// `f_ext` world-frame wrenches per link, or empty. Results in `data`. Errors: wrong lengths, a
/// mass matrix that is not positive definite, a non-finite q̈.
pub fn forward_dynamics<T: Real>(
    model: &Model,
    q: &[T],
    qd: &[T],
    tau: &[T],
    f_ext: &[Force<T>],
    mode: MassMatrixMode,
    data: &mut ForwardDynamics<T>,
) -> Result<(), DynamicsError> {
    check_len("qd", model.nv, qd.len())?;
    check_len("tau", model.nv, tau.len())?;
    if !f_ext.is_empty() {
        check_len("f_ext", model.links.len(), f_ext.len())?;
    }
    position_stage(model, q, data)?;
    velocity_stage(model, qd, data)?;
    data.qfrc_passive.iter_mut().for_each(|x| *x = T::zero());
    data.qfrc_actuator.iter_mut().for_each(|x| *x = T::zero());
    data.qfrc_applied.copy_from_slice(tau);
    if f_ext.is_empty() {
        data.cfrc_ext.iter_mut().for_each(|f| *f = Force::zero());
    } else {
        data.cfrc_ext.copy_from_slice(f_ext);
    }
    acceleration_stage(model, qd, mode, data)
}

/// Position stage: forward kinematics at q into `data.kinematics` (link poses
/// `data.kinematics.pose`, world frame).
pub fn position_stage<T: Lane>(model: &Model, q: &[T], data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    Ok(forward_kinematics(model, q, &mut data.kinematics)?)
}

/// [`position_stage`] with the joints' (sin θ, cos θ) already in `data.kinematics.sin_cos`
/// ([`forward_kinematics_at`]).
pub fn position_stage_at<T: Lane>(model: &Model, q: &[T], data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    Ok(forward_kinematics_at(model, q, &mut data.kinematics)?)
}

/// Velocity stage: the link twists at (q, q̇) into `data.cvel` (world frame about the world
/// origin). Needs the position stage.
pub fn velocity_stage<T: Lane>(model: &Model, qd: &[T], data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    Ok(body_velocities(model, &data.kinematics, qd, &mut data.cvel)?)
}

/// Acceleration stage: RNEA ([`rne`], with the external wrenches `data.cfrc_ext`), then with
/// [`MassMatrixMode::Refresh`] CRBA ([`crb`]) and the tree Cholesky factor `data.qld`, then
/// the solve q̈ = H⁻¹(τ − c) into `data.qacc`, τ = `qfrc_passive` + `qfrc_actuator` +
/// `qfrc_applied`. Needs the position and velocity stages and the force stages' fields.
pub fn acceleration_stage<T: Real>(model: &Model, qd: &[T], mode: MassMatrixMode, data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    first_failure(|fail| acceleration_stage_lanes(model, qd, mode, data, fail))
}

/// [`acceleration_stage`] on any lane type: each lane's failures (a pivot of H that is not
/// positive, a non-finite q̈) are reported as `fail(lane, error)`, the first of a lane being its
/// scalar error; the other lanes are unaffected.
pub fn acceleration_stage_lanes<T: Lane>(model: &Model, qd: &[T], mode: MassMatrixMode, data: &mut ForwardDynamics<T>, fail: &mut dyn FnMut(usize, DynamicsError)) {
    acceleration_stage_intermediates(model, qd, mode, data);
    if mode == MassMatrixMode::Refresh {
        data.qld.copy_from_slice(&data.qm);
        let structure = ltl_factor_lanes(&mut data.qld, &data.kinematics.dof_tree, |lane, e| fail(lane, named_pivot(model, e)));
        structure.expect("the workspace is made for the model: H is nv×nv over its dof tree");
    }
    for k in 0..model.nv {
        data.qacc[k] = data.qfrc_passive[k] + data.qfrc_actuator[k] + data.qfrc_applied[k] - data.qfrc_bias[k];
    }
    ltl_solve_in_place(&data.qld, &data.kinematics.dof_tree, &mut data.qacc).expect("the workspace is made for the model: q̈ has nv entries");
    check_finite("qdd", &data.qacc, fail)
}

/// The part of [`acceleration_stage`] whose results its adjoint reads besides q̈ and the factor
/// of H: RNEA ([`rne`]: `cacc`, `cfrc_int`, `qfrc_bias`) and, with [`MassMatrixMode::Refresh`],
/// CRBA ([`crb`]: `crb`, `qm`). The reverse sweep runs it alone, with q̈ and the factor taken
/// from the forward's tape.
pub fn acceleration_stage_intermediates<T: Lane>(model: &Model, qd: &[T], mode: MassMatrixMode, data: &mut ForwardDynamics<T>) {
    rne(model, qd, data);
    if mode == MassMatrixMode::Refresh {
        crb(model, data);
    }
}

/// Adjoint of [`forward_dynamics`] (all three stages) at (q, q̇) with `data` its forward
/// result and q̈̄ in `bar.qacc`: [`acceleration_stage_vjp`], [`velocity_stage_vjp`],
/// [`position_stage_vjp`] in a row; τ̄ (of `qfrc_applied`) is then in `bar.qfrc`, f̄_ext in
/// `bar.cfrc_ext`.
pub fn forward_dynamics_vjp(model: &Model, q: &[f64], qd: &[f64], data: &ForwardDynamics<f64>, mode: MassMatrixMode, bar: &mut ForwardDynamicsBar) -> Result<(), DynamicsError> {
    check_len("q", model.nq, q.len())?;
    check_len("qd", model.nv, qd.len())?;
    acceleration_stage_vjp(model, qd, data, mode, bar)?;
    velocity_stage_vjp(model, qd, data, bar)?;
    position_stage_vjp(model, q, data, bar)?;
    first_failure(|fail| {
        check_finite("qd_bar", &bar.qd, fail);
        check_finite("q_bar", &bar.q, fail);
    })
}

/// Adjoint of [`acceleration_stage`]: given q̈̄ in `bar.qacc`, sets τ̄ = b̄ = H⁻¹q̈̄ in
/// `bar.qfrc`; adds H̄ += −sym(b̄ q̈ᵀ) into `bar.qm`; with c̄ = −b̄ the RNEA adjoint adds
/// f̄_ext (into `bar.cfrc_ext`), q̇̄, S̄ and Ī (into `bar.kinematics`) and the twist
/// cotangents (into `bar.cvel`). If `mode` is `Refresh` (H was formed at this call), the
/// accumulated H̄ is also pushed through [`crb_vjp`] and cleared; with `Cached`, H̄ waits for
/// the `Refresh` call (sweep the substeps in reverse).
pub fn acceleration_stage_vjp(model: &Model, qd: &[f64], data: &ForwardDynamics<f64>, mode: MassMatrixMode, bar: &mut ForwardDynamicsBar) -> Result<(), DynamicsError> {
    first_failure(|fail| acceleration_stage_vjp_lanes(model, qd, data, mode, bar, fail))
}

/// [`acceleration_stage_vjp`] on any lane type, each lane's non-finite cotangents reported as
/// `fail(lane, error)` (as [`acceleration_stage_lanes`]).
pub fn acceleration_stage_vjp_lanes<T: Lane>(model: &Model, qd: &[T], data: &ForwardDynamics<T>, mode: MassMatrixMode, bar: &mut ForwardDynamicsBar<T>, fail: &mut dyn FnMut(usize, DynamicsError)) {
    let nv = model.nv;
    ltl_solve_vjp(&data.qld, &data.kinematics.dof_tree, &data.qacc, &bar.qacc, &mut bar.qfrc, &mut bar.qm).expect("the workspace is made for the model: H is nv×nv over its dof tree");
    for k in 0..nv {
        bar.qfrc_bias[k] = -bar.qfrc[k];
    }
    rne_vjp(model, qd, data, bar);
    if mode == MassMatrixMode::Refresh {
        crb_vjp(model, data, bar);
        bar.qm.iter_mut().for_each(|x| *x = T::zero());
    }
    check_finite("qd_bar", &bar.qd, fail);
    check_finite("tau_bar", &bar.qfrc, fail);
}

/// Adjoint of [`velocity_stage`]: pushes the twist cotangents in `bar.cvel` (from the
/// acceleration stage's adjoint and any other consumer) into S̄ and q̇̄, and leaves
/// `bar.cvel` zero.
pub fn velocity_stage_vjp<T: Lane>(model: &Model, qd: &[T], data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>) -> Result<(), DynamicsError> {
    body_velocities_vjp(model, &data.kinematics, qd, &mut bar.cvel, &mut bar.kinematics.subspace, &mut bar.qd)?;
    bar.cvel.iter_mut().for_each(|x| *x = Motion::zero());
    Ok(())
}

/// Adjoint of [`position_stage`]: pushes `bar.kinematics` (poses, including any other
/// consumer's cotangents, S̄ and Ī) into q̄, and leaves `bar.kinematics` zero.
pub fn position_stage_vjp<T: Lane>(model: &Model, q: &[T], data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>) -> Result<(), DynamicsError> {
    Ok(forward_kinematics_vjp(model, q, &data.kinematics, &mut bar.kinematics, &mut bar.q)?)
}
