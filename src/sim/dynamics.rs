//! Bias forces (Newton–Euler), the joint-space mass matrix (composite rigid bodies) with
//! armature, and forward dynamics q̈ = H⁻¹(τ − c), with their adjoints. World-frame spatial
//! vectors throughout (see `sim::kinematics` for the convention).
//!
//! The stages follow MuJoCo's split, each reading and writing named fields of
//! [`ForwardDynamics`]:
//! 1. [`position_stage`]: forward kinematics → `kinematics` (poses, S, world inertias);
//! 2. [`velocity_stage`]: link twists → `bias.velocity`;
//! 3. (the caller computes external wrenches f_ext from the poses and twists: contact, muscles);
//! 4. [`acceleration_stage`]: Newton–Euler bias c(q, q̇) − Σ Jᵢᵀ f_ext,i → `bias.bias`; with
//!    [`MassMatrixMode::Refresh`] the CRBA mass matrix H + diag(armature) → `mass_matrix` and its
//!    tree Cholesky factor H = LᵀL → `factor`; then q̈ = H⁻¹(τ − c) → `qdd`.
//!
//! [`forward_dynamics`] runs stages 1, 2, 4 (f_ext given). The adjoints run in reverse:
//! [`acceleration_stage_vjp`] (yields f̄_ext and the twists' cotangents), then the caller's
//! contact/muscle adjoints add pose and twist cotangents into [`ForwardDynamicsBar`], then
//! [`velocity_stage_vjp`] and [`position_stage_vjp`] give q̇̄ and q̄. With a cached factor,
//! H̄ accumulates in `ForwardDynamicsBar::mass_matrix` until the adjoint of the substep that
//! formed H (mode `Refresh`) pushes it into that substep's q̄ (and the armature's cotangent).

use super::kinematics::{
    body_velocities, body_velocities_vjp, forward_kinematics, forward_kinematics_vjp, joint_velocity,
    joint_velocity_vjp, Kinematics, KinematicsBar,
};
use super::model::Model;
use super::state::{check_len, StateError};
use crate::linalg::cholesky::{ltl_factor_in_place, ltl_factor_work_len, ltl_solve_in_place, ltl_solve_vjp, CholeskyError};
use crate::scalar::{c, re, Real};
use crate::spatial::{Force, Motion, SpatialInertia};

/// Why forward dynamics failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// A state, force or cotangent vector has the wrong length.
    #[error(transparent)]
    State(#[from] StateError),
    /// The mass matrix is not positive definite (e.g. a massless link without armature).
    #[error("mass matrix: {0}")]
    MassMatrix(#[from] CholeskyError),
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

/// `Ok` if every entry of `v` is finite (on the real part), else [`DynamicsError::NonFinite`].
fn check_finite<T: Real>(quantity: &'static str, v: &[T]) -> Result<(), DynamicsError> {
    match v.iter().position(|x| !re(*x).is_finite()) {
        None => Ok(()),
        Some(index) => Err(DynamicsError::NonFinite { quantity, index, value: re(v[index]) }),
    }
}

/// The Newton–Euler intermediates of [`bias_forces`], kept for its adjoint.
#[derive(Clone, Debug)]
pub struct BiasForces<T: Real> {
    /// v_i, link twists (world frame).
    pub velocity: Vec<Motion<T>>,
    /// a_i, link accelerations with q̈ = 0, gravity included as a base acceleration −g.
    pub acceleration: Vec<Motion<T>>,
    /// After the backward pass, the force transmitted across each link's joint (its subtree's
    /// net inertial force minus external forces, world frame).
    pub force: Vec<Force<T>>,
    /// c = C(q, q̇)q̇ + g(q) − Σ Jᵢᵀ f_ext,i, one entry per dof (N or N·m).
    pub bias: Vec<T>,
}

impl<T: Real> BiasForces<T> {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.links.len();
        BiasForces {
            velocity: vec![Motion::zero(); n],
            acceleration: vec![Motion::zero(); n],
            force: vec![Force::zero(); n],
            bias: vec![T::zero(); model.nv],
        }
    }
}

/// The base acceleration (0, −g) that puts gravity into the Newton–Euler pass (Featherstone
/// 2008 §5.3): a world frame accelerating upward at −g.
fn base_acceleration<T: Real>(model: &Model) -> Motion<T> {
    let g = &model.gravity;
    Motion::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::new(c(-g.x), c(-g.y), c(-g.z)))
}

/// Bias forces by the recursive Newton–Euler algorithm with q̈ = 0 (Featherstone 2008, Table
/// 5.1, in world coordinates; spec/shac-reference §3.3 steps 2 and 5):
///
/// v_i = v_p + S_i q̇_i,  a_i = a_p + v_i ×ₘ (S_i q̇_i),  a_root's parent = (0, −g),
/// f_i = I_i a_i + v_i ×_f (I_i v_i) − f_ext,i,  then from the leaves: f_p += f_i,  c_k = S_kᵀ f_i.
///
/// So c = C(q, q̇)q̇ + g(q) − Σ Jᵢᵀ f_ext,i (N, N·m), and H q̈ = τ − c. `f_ext` (world-frame
/// wrenches about the world origin, one per link, e.g. contact and muscle forces) may be empty.
pub fn bias_forces<T: Real>(
    model: &Model,
    kin: &Kinematics<T>,
    qd: &[T],
    f_ext: &[Force<T>],
    out: &mut BiasForces<T>,
) -> Result<(), StateError> {
    body_velocities(model, kin, qd, &mut out.velocity)?;
    bias_forces_given_velocities(model, kin, qd, f_ext, out)
}

/// [`bias_forces`] after its first pass: `out.velocity` must already hold the link twists of
/// (kin, qd) (from [`body_velocities`]), e.g. because contact forces were computed from them.
pub fn bias_forces_given_velocities<T: Real>(
    model: &Model,
    kin: &Kinematics<T>,
    qd: &[T],
    f_ext: &[Force<T>],
    out: &mut BiasForces<T>,
) -> Result<(), StateError> {
    check_len("qd", model.nv, qd.len())?;
    if !f_ext.is_empty() {
        check_len("f_ext", model.links.len(), f_ext.len())?;
    }
    let a0 = base_acceleration::<T>(model);
    for (i, link) in model.links.iter().enumerate() {
        let (s, e) = (link.joint.v_start, link.joint.v_start + link.joint.kind.nv());
        let vj = joint_velocity(&kin.subspace[s..e], &qd[s..e]);
        let ap = match link.parent {
            Some(p) => out.acceleration[p],
            None => a0,
        };
        let v = out.velocity[i];
        let a = ap + v.cross_motion(&vj);
        let inertia = &kin.inertia[i];
        let mut f = inertia.apply(&a) + v.cross_force(&inertia.apply(&v));
        if !f_ext.is_empty() {
            f = f - f_ext[i];
        }
        out.acceleration[i] = a;
        out.force[i] = f;
    }
    for (i, link) in model.links.iter().enumerate().rev() {
        let f = out.force[i];
        for k in link.joint.v_start..link.joint.v_start + link.joint.kind.nv() {
            out.bias[k] = kin.subspace[k].dot(&f);
        }
        if let Some(p) = link.parent {
            out.force[p] += f;
        }
    }
    Ok(())
}

/// Per-link cotangent storage for the adjoints of this module (no allocation on the hot path).
#[derive(Clone, Debug)]
pub struct DynamicsScratch {
    velocity: Vec<Motion<f64>>,
    acceleration: Vec<Motion<f64>>,
    force: Vec<Force<f64>>,
    composite: Vec<SpatialInertia<f64>>,
}

impl DynamicsScratch {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.links.len();
        DynamicsScratch {
            velocity: vec![Motion::zero(); n],
            acceleration: vec![Motion::zero(); n],
            force: vec![Force::zero(); n],
            composite: vec![SpatialInertia::zero(); n],
        }
    }
}

/// Adjoint of [`bias_forces`]: given c̄, **adds** S̄ and Ī into `kin_bar`, q̇̄ into `qd_bar`,
/// and (if `f_ext_bar` is non-empty) f̄_ext,i = −f̄_i. `fwd` is the forward result.
#[allow(clippy::too_many_arguments)] // the forward's inputs, its tape, and one cotangent per input
pub fn bias_forces_vjp(
    model: &Model,
    kin: &Kinematics<f64>,
    qd: &[f64],
    fwd: &BiasForces<f64>,
    bias_bar: &[f64],
    kin_bar: &mut KinematicsBar,
    qd_bar: &mut [f64],
    f_ext_bar: &mut [Force<f64>],
    scratch: &mut DynamicsScratch,
) -> Result<(), StateError> {
    let mut velocity_bar = std::mem::take(&mut scratch.velocity);
    velocity_bar.iter_mut().for_each(|v| *v = Motion::zero());
    let result = bias_forces_given_velocities_vjp(model, kin, qd, fwd, bias_bar, kin_bar, qd_bar, f_ext_bar, &mut velocity_bar, scratch)
        .and_then(|()| body_velocities_vjp(model, kin, qd, &mut velocity_bar, &mut kin_bar.subspace, qd_bar));
    scratch.velocity = velocity_bar;
    result
}

/// Adjoint of [`bias_forces_given_velocities`]: given c̄, **adds** S̄ and Ī into `kin_bar`, q̇̄
/// into `qd_bar`, f̄_ext,i = −f̄_i into `f_ext_bar` (if non-empty), and the cotangents of the
/// link twists `fwd.velocity` into `velocity_bar` (to be pushed through
/// [`body_velocities_vjp`] together with any other consumer's). Sweeps the backward pass's
/// adjoint root-to-leaves, then the acceleration pass's leaves-to-root.
#[allow(clippy::too_many_arguments)] // the forward's inputs, its tape, and one cotangent per input
pub fn bias_forces_given_velocities_vjp(
    model: &Model,
    kin: &Kinematics<f64>,
    qd: &[f64],
    fwd: &BiasForces<f64>,
    bias_bar: &[f64],
    kin_bar: &mut KinematicsBar,
    qd_bar: &mut [f64],
    f_ext_bar: &mut [Force<f64>],
    velocity_bar: &mut [Motion<f64>],
    scratch: &mut DynamicsScratch,
) -> Result<(), StateError> {
    check_len("qd", model.nv, qd.len())?;
    check_len("bias_bar", model.nv, bias_bar.len())?;
    check_len("qd_bar", model.nv, qd_bar.len())?;
    check_len("velocity_bar", model.links.len(), velocity_bar.len())?;
    if !f_ext_bar.is_empty() {
        check_len("f_ext_bar", model.links.len(), f_ext_bar.len())?;
    }
    let (vb, ab, fb) = (velocity_bar, &mut scratch.acceleration, &mut scratch.force);
    // Backward pass, adjoint (parents first): f̄_i = f̄_p + Σ c̄_k S_k, S̄_k += c̄_k f_i.
    for (i, link) in model.links.iter().enumerate() {
        let mut f = match link.parent {
            Some(p) => fb[p],
            None => Force::zero(),
        };
        let dofs = link.joint.v_start..link.joint.v_start + link.joint.kind.nv();
        for ((s, sb), &w) in kin.subspace[dofs.clone()].iter().zip(&mut kin_bar.subspace[dofs.clone()]).zip(&bias_bar[dofs]) {
            f += s.as_cotangent().scale(w);
            *sb += fwd.force[i].as_cotangent().scale(w);
        }
        fb[i] = f;
    }
    // Link forces, adjoint: f_i = I a + v ×_f (I v) − f_ext.
    for i in 0..model.links.len() {
        let (v, a, f) = (&fwd.velocity[i], &fwd.acceleration[i], &fb[i]);
        let inertia = &kin.inertia[i];
        let (i_bar_a, a_bar) = inertia.apply_vjp(a, f);
        let (v_bar_cross, h_bar) = Motion::cross_force_vjp(v, &inertia.apply(v), f);
        let (i_bar_v, v_bar_h) = inertia.apply_vjp(v, &h_bar);
        kin_bar.inertia[i] += i_bar_a + i_bar_v;
        ab[i] = a_bar;
        vb[i] += v_bar_cross + v_bar_h;
        if !f_ext_bar.is_empty() {
            f_ext_bar[i] += -*f;
        }
    }
    // Acceleration pass, adjoint (leaves first): a_i = a_p + v_i ×ₘ v_J,i.
    for (i, link) in model.links.iter().enumerate().rev() {
        let (s, nv) = (link.joint.v_start, link.joint.kind.nv());
        let vj = joint_velocity(&kin.subspace[s..s + nv], &qd[s..s + nv]);
        let (v_bar, vj_bar) = Motion::cross_motion_vjp(&fwd.velocity[i], &vj, &ab[i]);
        vb[i] += v_bar;
        joint_velocity_vjp(&kin.subspace, qd, s, nv, &vj_bar, &mut kin_bar.subspace, qd_bar);
        if let Some(p) = link.parent {
            let a_bar = ab[i];
            ab[p] += a_bar;
        }
    }
    Ok(())
}

/// The joint-space mass matrix H(q) + diag(armature), row-major nv×nv with both triangles
/// filled, by the composite-rigid-body algorithm in world coordinates (Featherstone 2008,
/// Table 6.2; world-frame inertias need no transforms):
///
/// I^c_i = I_i + Σ_{children} I^c_j,  F = I^c_i S_k,  H_kl = H_lk = S_lᵀ F for k and every
/// ancestor dof l of k (`Model::dof_parents`),  H_kk += armature_k (kg·m², kg).
///
/// The other entries are zero (branch-induced sparsity), which the tree factorisation uses.
///
/// This equals the reference's Jᵀ M J (spec §3.6) at O(nv·depth) instead of O(n²·nv) cost.
/// `composite` (one per link) is scratch.
pub fn mass_matrix<T: Real>(
    model: &Model,
    kin: &Kinematics<T>,
    composite: &mut [SpatialInertia<T>],
    h: &mut [T],
) -> Result<(), StateError> {
    let nv = model.nv;
    check_len("mass matrix", nv * nv, h.len())?;
    check_len("composite inertias", model.links.len(), composite.len())?;
    composite.copy_from_slice(&kin.inertia);
    for (i, link) in model.links.iter().enumerate().rev() {
        if let Some(p) = link.parent {
            let ic = composite[i];
            composite[p] += ic;
        }
    }
    h.iter_mut().for_each(|x| *x = T::zero());
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        for k in j.v_start..j.v_start + j.kind.nv() {
            let f = composite[i].apply(&kin.subspace[k]);
            let mut l = Some(k);
            while let Some(ll) = l {
                let v = kin.subspace[ll].dot(&f);
                h[k * nv + ll] = v;
                h[ll * nv + k] = v;
                l = kin.dof_parent[ll];
            }
            h[k * nv + k] += c(j.armature);
        }
    }
    Ok(())
}

/// Adjoint of [`mass_matrix`] as a function of H's lower triangle (the convention of
/// `linalg::cholesky`): given H̄ in the lower triangle of `h_bar` (upper ignored), **adds** S̄
/// and Ī into `kin_bar`. For each computed H_kl: S̄_l += H̄_kl F, F̄ += H̄_kl S_l, then
/// (Ī^c_i, S̄_k) += I^cᵀ-adjoint of F = I^c_i S_k; finally Ī_i = Σ over the ancestors-or-self
/// of Ī^c. `kin.inertia` must be the forward's; `composite` as the forward left it.
pub fn mass_matrix_vjp(
    model: &Model,
    kin: &Kinematics<f64>,
    composite: &[SpatialInertia<f64>],
    h_bar: &[f64],
    kin_bar: &mut KinematicsBar,
    scratch: &mut DynamicsScratch,
) -> Result<(), StateError> {
    let nv = model.nv;
    check_len("mass matrix cotangent", nv * nv, h_bar.len())?;
    let cb = &mut scratch.composite;
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        let mut ic_bar = SpatialInertia::zero();
        for k in j.v_start..j.v_start + j.kind.nv() {
            let f = composite[i].apply(&kin.subspace[k]);
            let mut f_bar = Force::zero();
            let mut l = Some(k);
            while let Some(ll) = l {
                let w = h_bar[k * nv + ll];
                kin_bar.subspace[ll] += f.as_cotangent().scale(w);
                f_bar += kin.subspace[ll].as_cotangent().scale(w);
                l = kin.dof_parent[ll];
            }
            let (i_bar, s_bar) = composite[i].apply_vjp(&kin.subspace[k], &f_bar);
            ic_bar += i_bar;
            kin_bar.subspace[k] += s_bar;
        }
        cb[i] = ic_bar;
    }
    for (i, link) in model.links.iter().enumerate() {
        if let Some(p) = link.parent {
            let parent_bar = cb[p];
            cb[i] += parent_bar;
        }
        kin_bar.inertia[i] += cb[i];
    }
    Ok(())
}

/// Whether [`forward_dynamics`] forms and factors H at this call or reuses the last one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MassMatrixMode {
    /// Form H(q) + diag(armature) and its Cholesky factor now.
    Refresh,
    /// Reuse H and L from the last `Refresh` call (the reference's `MM_caching_frequency`).
    Cached,
}

/// The forward-dynamics workspace and results (MuJoCo's `mjData` for these stages). Allocated
/// once per model with [`ForwardDynamics::new`]; every call reuses it.
#[derive(Clone, Debug)]
pub struct ForwardDynamics<T: Real> {
    /// Position stage at the current q.
    pub kinematics: Kinematics<T>,
    /// Velocity stage: the Newton–Euler intermediates and c.
    pub bias: BiasForces<T>,
    /// Composite inertias I^c at the q where H was last formed.
    pub composite: Vec<SpatialInertia<T>>,
    /// H + diag(armature) (row-major, full), as last formed.
    pub mass_matrix: Vec<T>,
    /// Its tree-sparse Cholesky factor L, H = LᵀL (lower triangle; `linalg::cholesky::ltl_*`).
    pub factor: Vec<T>,
    /// q̈ (rad/s², m/s²).
    pub qdd: Vec<T>,
    /// Scratch of the factorisation.
    factor_work: Vec<usize>,
}

impl<T: Real> ForwardDynamics<T> {
    /// Storage for `model`.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv;
        ForwardDynamics {
            kinematics: Kinematics::new(model),
            bias: BiasForces::new(model),
            composite: vec![SpatialInertia::zero(); model.links.len()],
            mass_matrix: vec![T::zero(); nv * nv],
            factor: vec![T::zero(); nv * nv],
            qdd: vec![T::zero(); nv],
            factor_work: vec![0; ltl_factor_work_len(nv)],
        }
    }
}

/// Forward dynamics q̈ = H(q)⁻¹(τ − c(q, q̇) + Σ Jᵢᵀ f_ext,i) (spec §3.3 steps 1, 2, 5–7): the
/// three stages [`position_stage`], [`velocity_stage`] and [`acceleration_stage`] in a row.
/// `tau` is the generalised force (N, N·m) per dof; `f_ext` world-frame wrenches per link, or
/// empty. Results in `data`. Errors: wrong lengths, a mass matrix that is not positive
/// definite, a non-finite q̈.
pub fn forward_dynamics<T: Real>(
    model: &Model,
    q: &[T],
    qd: &[T],
    tau: &[T],
    f_ext: &[Force<T>],
    mode: MassMatrixMode,
    data: &mut ForwardDynamics<T>,
) -> Result<(), DynamicsError> {
    position_stage(model, q, data)?;
    velocity_stage(model, qd, data)?;
    acceleration_stage(model, qd, tau, f_ext, mode, data)
}

/// Position stage: forward kinematics at q into `data.kinematics` (link poses
/// `data.kinematics.pose`, world frame).
pub fn position_stage<T: Real>(model: &Model, q: &[T], data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    Ok(forward_kinematics(model, q, &mut data.kinematics)?)
}

/// Velocity stage: the link twists at (q, q̇) into `data.bias.velocity` (world frame about the
/// world origin). Needs the position stage.
pub fn velocity_stage<T: Real>(model: &Model, qd: &[T], data: &mut ForwardDynamics<T>) -> Result<(), DynamicsError> {
    Ok(body_velocities(model, &data.kinematics, qd, &mut data.bias.velocity)?)
}

/// Acceleration stage: bias forces with the external wrenches `f_ext` (computed by the caller,
/// e.g. from `data.kinematics.pose` and `data.bias.velocity`), then with
/// [`MassMatrixMode::Refresh`] the mass matrix with armature and its tree Cholesky factor, then
/// the solve for `data.qdd`. Needs the position and velocity stages.
pub fn acceleration_stage<T: Real>(
    model: &Model,
    qd: &[T],
    tau: &[T],
    f_ext: &[Force<T>],
    mode: MassMatrixMode,
    data: &mut ForwardDynamics<T>,
) -> Result<(), DynamicsError> {
    check_len("tau", model.nv, tau.len())?;
    bias_forces_given_velocities(model, &data.kinematics, qd, f_ext, &mut data.bias)?;
    if mode == MassMatrixMode::Refresh {
        mass_matrix(model, &data.kinematics, &mut data.composite, &mut data.mass_matrix)?;
        data.factor.copy_from_slice(&data.mass_matrix);
        ltl_factor_in_place(&mut data.factor, model.nv, &data.kinematics.dof_parent, &mut data.factor_work)?;
    }
    for ((a, t), c) in data.qdd.iter_mut().zip(tau).zip(&data.bias.bias) {
        *a = *t - *c;
    }
    ltl_solve_in_place(&data.factor, model.nv, &data.kinematics.dof_parent, &mut data.qdd)?;
    check_finite("qdd", &data.qdd)
}

/// Cotangents of [`forward_dynamics`]'s inputs, and the scratch its adjoint needs.
#[derive(Clone, Debug)]
pub struct ForwardDynamicsBar {
    /// q̄ (accumulated).
    pub q: Vec<f64>,
    /// q̇̄ (accumulated).
    pub qd: Vec<f64>,
    /// τ̄ (accumulated).
    pub tau: Vec<f64>,
    /// f̄_ext per link (accumulated).
    pub f_ext: Vec<Force<f64>>,
    /// H̄ (lower triangle) accumulated over the calls that used the current cached factor;
    /// flushed into q̄ of the call that formed it.
    pub mass_matrix: Vec<f64>,
    /// The armature's cotangent per dof (accumulated): H_kk = … + armature_k, so at each flush
    /// armature̅_k += H̄_kk. A joint's armature cotangent is the sum over its dofs.
    pub armature: Vec<f64>,
    /// Cotangents of the position stage. Other consumers of the poses `data.kinematics.pose`
    /// (contact, muscles, observations) add theirs into `kinematics.pose` before
    /// [`position_stage_vjp`], which consumes everything and leaves it zero.
    pub kinematics: KinematicsBar,
    /// Cotangents of the link twists `data.bias.velocity`: [`acceleration_stage_vjp`] adds the
    /// dynamics' share, other consumers add theirs, [`velocity_stage_vjp`] consumes them.
    pub velocity: Vec<Motion<f64>>,
    scratch: DynamicsScratch,
    b_bar: Vec<f64>,
}

impl ForwardDynamicsBar {
    /// Zero cotangents for `model`.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv;
        ForwardDynamicsBar {
            q: vec![0.0; model.nq],
            qd: vec![0.0; nv],
            tau: vec![0.0; nv],
            f_ext: vec![Force::zero(); model.links.len()],
            mass_matrix: vec![0.0; nv * nv],
            armature: vec![0.0; nv],
            kinematics: KinematicsBar::new(model),
            velocity: vec![Motion::zero(); model.links.len()],
            scratch: DynamicsScratch::new(model),
            b_bar: vec![0.0; nv],
        }
    }

    /// Resets every cotangent to zero.
    pub fn clear(&mut self) {
        self.q.iter_mut().for_each(|x| *x = 0.0);
        self.qd.iter_mut().for_each(|x| *x = 0.0);
        self.tau.iter_mut().for_each(|x| *x = 0.0);
        self.f_ext.iter_mut().for_each(|x| *x = Force::zero());
        self.mass_matrix.iter_mut().for_each(|x| *x = 0.0);
        self.armature.iter_mut().for_each(|x| *x = 0.0);
        self.kinematics.clear();
        self.velocity.iter_mut().for_each(|x| *x = Motion::zero());
    }
}

/// Adjoint of [`forward_dynamics`] (all three stages) at (q, q̇) with `data` its forward
/// result: [`acceleration_stage_vjp`], [`velocity_stage_vjp`], [`position_stage_vjp`] in a row.
/// Use the three separately when other consumers of the poses or twists (contact, muscles)
/// must add their cotangents in between.
pub fn forward_dynamics_vjp(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    data: &ForwardDynamics<f64>,
    qdd_bar: &[f64],
    mode: MassMatrixMode,
    bar: &mut ForwardDynamicsBar,
) -> Result<(), DynamicsError> {
    acceleration_stage_vjp(model, qd, data, qdd_bar, mode, bar)?;
    velocity_stage_vjp(model, qd, data, bar)?;
    position_stage_vjp(model, q, data, bar)
}

/// Adjoint of [`acceleration_stage`]: given q̈̄, adds into `bar`: τ̄ += b̄ with b̄ = H⁻¹q̈̄;
/// H̄ += −sym(b̄ q̈ᵀ) (into `bar.mass_matrix`); with c̄ = −b̄ the bias-force adjoint: f̄_ext
/// (into `bar.f_ext`), q̇̄, S̄ and Ī (into `bar.kinematics`) and the twist cotangents (into
/// `bar.velocity`). If `mode` is `Refresh` (H was formed at this call), the accumulated H̄ is
/// also pushed through [`mass_matrix_vjp`] and into `bar.armature`, and cleared; with `Cached`, H̄ waits for the
/// `Refresh` call (sweep the substeps in reverse).
pub fn acceleration_stage_vjp(
    model: &Model,
    qd: &[f64],
    data: &ForwardDynamics<f64>,
    qdd_bar: &[f64],
    mode: MassMatrixMode,
    bar: &mut ForwardDynamicsBar,
) -> Result<(), DynamicsError> {
    let nv = model.nv;
    check_len("qdd_bar", nv, qdd_bar.len())?;
    ltl_solve_vjp(&data.factor, nv, &data.kinematics.dof_parent, &data.qdd, qdd_bar, &mut bar.b_bar, &mut bar.mass_matrix)?;
    for k in 0..nv {
        bar.tau[k] += bar.b_bar[k];
        bar.b_bar[k] = -bar.b_bar[k];
    }
    bias_forces_given_velocities_vjp(
        model,
        &data.kinematics,
        qd,
        &data.bias,
        &bar.b_bar,
        &mut bar.kinematics,
        &mut bar.qd,
        &mut bar.f_ext,
        &mut bar.velocity,
        &mut bar.scratch,
    )?;
    if mode == MassMatrixMode::Refresh {
        mass_matrix_vjp(model, &data.kinematics, &data.composite, &bar.mass_matrix, &mut bar.kinematics, &mut bar.scratch)?;
        for k in 0..nv {
            bar.armature[k] += bar.mass_matrix[k * nv + k];
        }
        bar.mass_matrix.iter_mut().for_each(|x| *x = 0.0);
    }
    check_finite("qd_bar", &bar.qd)?;
    check_finite("tau_bar", &bar.tau)
}

/// Adjoint of [`velocity_stage`]: pushes the twist cotangents in `bar.velocity` (from the
/// acceleration stage's adjoint and any other consumer) into S̄ and q̇̄, and leaves
/// `bar.velocity` zero.
pub fn velocity_stage_vjp(model: &Model, qd: &[f64], data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar) -> Result<(), DynamicsError> {
    body_velocities_vjp(model, &data.kinematics, qd, &mut bar.velocity, &mut bar.kinematics.subspace, &mut bar.qd)?;
    bar.velocity.iter_mut().for_each(|x| *x = Motion::zero());
    check_finite("qd_bar", &bar.qd)
}

/// Adjoint of [`position_stage`]: pushes `bar.kinematics` (poses, including any other
/// consumer's cotangents, S̄ and Ī) into q̄, and leaves `bar.kinematics` zero.
pub fn position_stage_vjp(model: &Model, q: &[f64], data: &ForwardDynamics<f64>, bar: &mut ForwardDynamicsBar) -> Result<(), DynamicsError> {
    forward_kinematics_vjp(model, q, &data.kinematics, &mut bar.kinematics, &mut bar.q)?;
    bar.kinematics.clear();
    check_finite("q_bar", &bar.q)
}

/// q̈(q, q̇, τ) of a model as one flat function, for the gradient checks: input (q, q̇, τ),
/// output q̈, with the mass matrix formed at q. [`ForwardDynamicsFn::vjp`] is its adjoint,
/// composed of [`forward_dynamics_vjp`].
pub struct ForwardDynamicsFn {
    /// The model.
    pub model: Model,
}

impl shac_oracles::GenericFunction for ForwardDynamicsFn {
    fn input_dim(&self) -> usize {
        self.model.nq + 2 * self.model.nv
    }
    fn output_dim(&self) -> usize {
        self.model.nv
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (nq, nv) = (self.model.nq, self.model.nv);
        let mut d = ForwardDynamics::new(&self.model);
        // A failure (non-SPD H) yields NaN, which every oracle reports.
        match forward_dynamics(&self.model, &x[..nq], &x[nq..nq + nv], &x[nq + nv..], &[], MassMatrixMode::Refresh, &mut d) {
            Ok(()) => d.qdd,
            Err(_) => vec![c(f64::NAN); nv],
        }
    }
}

impl ForwardDynamicsFn {
    /// (q̄, q̇̄, τ̄) = Jᵀ q̈̄ at x = (q, q̇, τ).
    pub fn vjp(&self, x: &[f64], qdd_bar: &[f64]) -> Result<Vec<f64>, DynamicsError> {
        let m = &self.model;
        let (nq, nv) = (m.nq, m.nv);
        check_len("x", nq + 2 * nv, x.len())?;
        let (q, qd, tau) = (&x[..nq], &x[nq..nq + nv], &x[nq + nv..]);
        let mut d = ForwardDynamics::new(m);
        forward_dynamics(m, q, qd, tau, &[], MassMatrixMode::Refresh, &mut d)?;
        let mut bar = ForwardDynamicsBar::new(m);
        forward_dynamics_vjp(m, q, qd, &d, qdd_bar, MassMatrixMode::Refresh, &mut bar)?;
        Ok([bar.q, bar.qd, bar.tau].concat())
    }
}

/// The dynamics layer's check for `shac check`: q̈(q, q̇, τ) on a random tree of 1–6 links and
/// a random state, against its adjoint.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    vec![shac_oracles::NamedCheck {
        name: "sim: forward dynamics q̈(q, q̇, τ) on a random 1–6 link tree",
        run: |rng, opts| {
            let model = super::builder::random_tree(rng, 6);
            let s = super::builder::random_state(&model, rng);
            let tau = shac_oracles::check::standard_normal_vec(rng, model.nv);
            let x = [s.q, s.qd, tau].concat();
            let f = ForwardDynamicsFn { model };
            let vjp = |x: &[f64], yb: &[f64]| f.vjp(x, yb).unwrap_or_else(|_| vec![f64::NAN; x.len()]);
            shac_oracles::check::dot_product_test_random(&f, vjp, &x, rng, opts)
        },
    }]
}
