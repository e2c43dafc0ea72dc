//! Joint kinematics, forward kinematics and body velocities, with their adjoints.
//!
//! # Frame convention (dflex's, `dflex/adjoint.py` spatial kernels)
//!
//! All spatial quantities the simulator computes are **world-frame spatial vectors**: expressed
//! in world coordinates and taken **about the world origin**, angular first. In particular:
//!
//! - a link twist v_i = (ω, v) has v = the velocity of the body-fixed point at the world origin,
//!   so a point p (world) of the link moves with v + ω × p;
//! - the motion-subspace columns S (one per dof) and the link inertias I_i are world-frame;
//! - wrenches (contact, muscles) are (p × F, F) for a force F at a world point p.
//!
//! With link i's joint frame in world X_a = X_parent · x_pj (the *anchor*) and the joint
//! transform X_J(q), the link pose is X_i = X_a · X_J(q), and S_i = X_a · S_J with S_J constant
//! in the joint frame:
//!
//! | joint | q | X_J(q) | S_J (columns) | q̇ means |
//! |---|---|---|---|---|
//! | free | p, quat (w,x,y,z) | (R(quat), p) | the six unit vectors | twist (ω, v) in the anchor frame, about its origin; for a root (x_pj = 1) the world twist, v at the world origin |
//! | ball | quat (w,x,y,z) | (R(quat), 0) | (e_k, 0), k = x, y, z | ω in the anchor (parent joint) frame |
//! | revolute | θ (rad) | (Rot(a, θ), 0) | (a, 0) | θ̇ |
//! | prismatic | d (m) | (1, a·d) | (0, a) | ḋ |
//! | fixed | — | 1 | — | — |
//!
//! So for ball and free joints the quaternion obeys quaṫ = ½ (0, ω) ⊗ quat with ω in the
//! anchor frame (the "spatial" angular velocity), and a root free joint's position obeys
//! ṗ = v + ω × p — exactly dflex's integrator (`jcalc_integrate`; `sim::integrate`). A quaternion is normalised before use,
//! R(quat/‖quat‖), as MuJoCo's `mj_kinematics` does: every q then gives proper rotations (so H
//! stays positive definite off the unit sphere, e.g. under finite-difference probes), and the
//! derivative along quat itself is zero.

use nalgebra::{Matrix3, Vector3};

use super::model::{Joint, JointType, Link, Model};
use super::state::{check_len, StateError};
use crate::linalg::cholesky::TreeSparsity;
use crate::scalar::{c, sin_cos, Lane};
use crate::spatial::{add33, identity33, mul33, scale33, skew, zero3, Force, Motion, SpatialInertia, Transform};

/// The position-stage quantities of every link (MuJoCo's `mj_kinematics` + `mj_comPos`), all in
/// world coordinates about the world origin.
#[derive(Clone, Debug)]
pub struct Kinematics<T: Lane> {
    /// X_a = X_parent · x_pj: each link's joint frame in world, before the joint moves.
    pub anchor: Vec<Transform<T>>,
    /// X_i = X_a · X_J(q): each link frame in world.
    pub pose: Vec<Transform<T>>,
    /// S: one motion-subspace column per dof (index = dof), world frame.
    pub subspace: Vec<Motion<T>>,
    /// I_i: each link's spatial inertia, world frame about the world origin.
    pub inertia: Vec<SpatialInertia<T>>,
    /// (sin θ, cos θ) of each link's revolute joint angle, (0, 1) for the other joints (read
    /// again by the adjoint).
    pub sin_cos: Vec<(T, T)>,
    /// Model constant: x_pj of each link as a transform.
    pub x_pj: Vec<Transform<T>>,
    /// Model constant: Rodrigues' basis (\[a\]×, \[a\]×²) of each link's joint axis a (the revolute
    /// joint transform's and its adjoint's, formed once in f64 instead of every substep).
    pub axis_skew: Vec<AxisSkew<T>>,
    /// Model constant: each link's inertia about its origin in its frame.
    pub local_inertia: Vec<SpatialInertia<T>>,
    /// Model constant: whether a link has no mass and no rotational inertia (the intermediate
    /// links of a body with several joints, `sim::model`). Its world inertia is exactly zero,
    /// so the stages skip every term that multiplies it.
    pub massless: Vec<bool>,
    /// Model constant: the dof tree of [`Model::dof_parents`], the sparsity of H.
    pub dof_tree: TreeSparsity,
}

impl<T: Lane> Kinematics<T> {
    /// Storage for `model` (identity poses, zero subspace and inertia) with the model's
    /// constants converted once; use it only with this model.
    pub fn new(model: &Model) -> Self {
        let n = model.links.len();
        Kinematics {
            anchor: vec![Transform::identity(); n],
            pose: vec![Transform::identity(); n],
            subspace: vec![Motion::zero(); model.nv],
            inertia: vec![SpatialInertia::zero(); n],
            sin_cos: vec![(T::zero(), T::one()); n],
            x_pj: model.links.iter().map(|l| transform_from_isometry(&l.x_pj)).collect(),
            axis_skew: model.links.iter().map(|l| AxisSkew::of(&l.joint.axis)).collect(),
            local_inertia: model.links.iter().map(link_inertia_local).collect(),
            massless: model.links.iter().map(|l| l.inertia.mass == 0.0 && l.inertia.inertia == Matrix3::zeros()).collect(),
            dof_tree: TreeSparsity::new(&model.dof_parents()).expect("Model::dof_parents puts every parent before its child"),
        }
    }
}

/// \[a\]× and \[a\]×² of a joint axis a: the matrices of Rodrigues' formula Rot(a, θ) =
/// 1 + sin θ \[a\]× + (1 − cos θ)\[a\]×² (Featherstone eq. 2.19).
#[derive(Clone, Copy, Debug)]
pub struct AxisSkew<T: Lane> {
    /// \[a\]×, the cross-product matrix of a.
    pub k: Matrix3<T>,
    /// \[a\]×², formed in f64 (the same IEEE operations as in `T`, lane by lane).
    pub k2: Matrix3<T>,
}

impl<T: Lane> AxisSkew<T> {
    /// The basis of `axis`.
    pub fn of(axis: &Vector3<f64>) -> Self {
        let k = skew(axis);
        let k2 = mul33(&k, &k);
        AxisSkew { k: k.map(c), k2: k2.map(c) }
    }
}

fn vec3<T: Lane>(v: &Vector3<f64>) -> Vector3<T> {
    Vector3::new(c(v.x), c(v.y), c(v.z))
}

/// A constant f64 transform as a `T` transform.
pub fn transform_from_isometry<T: Lane>(x: &nalgebra::Isometry3<f64>) -> Transform<T> {
    let r = x.rotation.to_rotation_matrix();
    Transform::new(r.matrix().map(c), vec3(&x.translation.vector))
}

/// The link's inertia about its own origin in its own frame (from mass, com, I_c).
pub fn link_inertia_local<T: Lane>(link: &Link) -> SpatialInertia<T> {
    let b = &link.inertia;
    SpatialInertia::from_mass_com_inertia(c(b.mass), &vec3(&b.com), &b.inertia.map(c))
}

/// R(quat) for quat = (w, x, y, z): the standard polynomial map, exact for unit quaternions
/// (Featherstone 2008 eq. 4.12 transposed to a pose; MuJoCo `mju_quat2Mat`).
pub fn quat_to_rotation<T: Lane>(q: &[T]) -> Matrix3<T> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let one = T::one();
    let two = one + one;
    Matrix3::new(
        one - two * (y * y + z * z),
        two * (x * y - w * z),
        two * (x * z + w * y),
        two * (x * y + w * z),
        one - two * (x * x + z * z),
        two * (y * z - w * x),
        two * (x * z - w * y),
        two * (y * z + w * x),
        one - two * (x * x + y * y),
    )
}

/// Adjoint of [`quat_to_rotation`]: adds ∂⟨R̄, R(quat)⟩/∂quat to `q_bar`.
pub fn quat_to_rotation_vjp<T: Lane>(q: &[T], rb: &Matrix3<T>, q_bar: &mut [T]) {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let r = |i: usize, j: usize| rb[(i, j)];
    q_bar[0] += c::<T>(2.0) * (-z * r(0, 1) + y * r(0, 2) + z * r(1, 0) - x * r(1, 2) - y * r(2, 0) + x * r(2, 1));
    q_bar[1] += c::<T>(2.0) * (y * r(0, 1) + z * r(0, 2) + y * r(1, 0) - w * r(1, 2) + z * r(2, 0) + w * r(2, 1))
        - c::<T>(4.0) * x * (r(1, 1) + r(2, 2));
    q_bar[2] += c::<T>(2.0) * (x * r(0, 1) + w * r(0, 2) + x * r(1, 0) + z * r(1, 2) - w * r(2, 0) + z * r(2, 1))
        - c::<T>(4.0) * y * (r(0, 0) + r(2, 2));
    q_bar[3] += c::<T>(2.0) * (-w * r(0, 1) + x * r(0, 2) + w * r(1, 0) + y * r(1, 2) + x * r(2, 0) + y * r(2, 1))
        - c::<T>(4.0) * z * (r(0, 0) + r(1, 1));
}

/// R(quat/‖quat‖): the rotation of the normalised quaternion (w, x, y, z).
pub fn unit_quat_to_rotation<T: Lane>(q: &[T]) -> Matrix3<T> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).simd_sqrt();
    quat_to_rotation(&[q[0] / n, q[1] / n, q[2] / n, q[3] / n])
}

/// Adjoint of [`unit_quat_to_rotation`]: with q̂ = q/‖q‖ and ḡ = ∂⟨R̄, R(q̂)⟩/∂q̂, adds
/// (ḡ − q̂(q̂·ḡ))/‖q‖ to `q_bar`.
pub fn unit_quat_to_rotation_vjp<T: Lane>(q: &[T], rb: &Matrix3<T>, q_bar: &mut [T]) {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).simd_sqrt();
    let u = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    let mut g = [T::zero(); 4];
    quat_to_rotation_vjp(&u, rb, &mut g);
    let ug = u[0] * g[0] + u[1] * g[1] + u[2] * g[2] + u[3] * g[3];
    for k in 0..4 {
        q_bar[k] += (g[k] - u[k] * ug) / n;
    }
}

/// (sin θ, cos θ) of a revolute joint's angle θ = q\[0\], else (0, 1): evaluated once per link
/// by the forward ([`Kinematics::sin_cos`]) and shared by [`joint_transform_at`] and
/// [`joint_transform_vjp`].
#[inline(always)]
fn joint_sin_cos<T: Lane>(joint: &Joint, q: &[T]) -> (T, T) {
    match joint.kind {
        JointType::Revolute => sin_cos(q[0]),
        _ => (T::zero(), T::one()),
    }
}

/// X_J(q), the joint transform (the child's link frame in its joint frame), given the joint's
/// [`joint_sin_cos`]; `q` is the joint's own slice of q (length `kind.nq()`). Revolute:
/// Rodrigues, Rot(a, θ) = 1 + sin θ \[a\]× + (1 − cos θ)\[a\]×² (Featherstone eq. 2.19 for
/// the pose), with the joint's [`AxisSkew`].
#[inline(always)]
fn joint_transform_at<T: Lane>(joint: &Joint, axis: &AxisSkew<T>, q: &[T], (s, co): (T, T)) -> Transform<T> {
    match joint.kind {
        JointType::Free => Transform::new(unit_quat_to_rotation(&q[3..7]), Vector3::new(q[0], q[1], q[2])),
        JointType::Ball => Transform::new(unit_quat_to_rotation(&q[0..4]), zero3()),
        JointType::Revolute => Transform::new(add33(&add33(&identity33(), &scale33(&axis.k, s)), &scale33(&axis.k2, T::one() - co)), zero3()),
        JointType::Prismatic => Transform::new(identity33(), vec3::<T>(&joint.axis) * q[0]),
        JointType::Fixed => Transform::identity(),
    }
}

/// Adjoint of [`joint_transform_at`]: adds ∂⟨X̄, X_J(q)⟩/∂q to `q_bar` (the joint's slice), given
/// the joint's [`joint_sin_cos`] `(s, co)`. Revolute: θ̄ = ⟨R̄, cos θ \[a\]× + sin θ \[a\]×²⟩;
/// prismatic: d̄ = a·p̄.
#[inline(always)]
fn joint_transform_vjp<T: Lane>(joint: &Joint, axis: &AxisSkew<T>, q: &[T], (s, co): (T, T), xb: &Transform<T>, q_bar: &mut [T]) {
    match joint.kind {
        JointType::Free => {
            q_bar[0] += xb.pos.x;
            q_bar[1] += xb.pos.y;
            q_bar[2] += xb.pos.z;
            unit_quat_to_rotation_vjp(&q[3..7], &xb.rot, &mut q_bar[3..7]);
        }
        JointType::Ball => unit_quat_to_rotation_vjp(&q[0..4], &xb.rot, &mut q_bar[0..4]),
        JointType::Revolute => {
            let d = add33(&scale33(&axis.k, co), &scale33(&axis.k2, s));
            q_bar[0] += xb.rot.component_mul(&d).sum();
        }
        JointType::Prismatic => q_bar[0] += vec3::<T>(&joint.axis).dot(&xb.pos),
        JointType::Fixed => {}
    }
}

/// Column `k` of the joint's motion subspace S_J in the joint frame (see the module table).
pub fn joint_subspace_local<T: Lane>(joint: &Joint, k: usize) -> Motion<T> {
    let mut s = [T::zero(); 6];
    match joint.kind {
        JointType::Free => s[k] = T::one(),
        JointType::Ball => s[k] = T::one(),
        JointType::Revolute => s[..3].copy_from_slice(vec3::<T>(&joint.axis).as_slice()),
        JointType::Prismatic => s[3..].copy_from_slice(vec3::<T>(&joint.axis).as_slice()),
        JointType::Fixed => unreachable!("a fixed joint has no motion subspace"),
    }
    Motion::from_slice(&s)
}

/// Forward kinematics: for each link in order, X_a = X_parent · x_pj, X_i = X_a · X_J(q_i),
/// S_i = X_a · S_J, I_i = X_i* · I_local · X_i⁻¹ (world frame; Featherstone 2008 §4.1; dflex `eval_rigid_fk`).
/// No allocation: writes into `kin`, made by [`Kinematics::new`] for this model.
pub fn forward_kinematics<T: Lane>(model: &Model, q: &[T], kin: &mut Kinematics<T>) -> Result<(), StateError> {
    check_len("q", model.nq, q.len())?;
    for (link, sc) in model.links.iter().zip(&mut kin.sin_cos) {
        let j = &link.joint;
        *sc = joint_sin_cos(j, &q[j.q_start..j.q_start + j.kind.nq()]);
    }
    forward_kinematics_at(model, q, kin)
}

/// [`forward_kinematics`] with each revolute joint's (sin θ, cos θ) already in `kin.sin_cos`
/// (as the forward at the same q left them, e.g. from a tape): the same results without the
/// sines and cosines.
pub fn forward_kinematics_at<T: Lane>(model: &Model, q: &[T], kin: &mut Kinematics<T>) -> Result<(), StateError> {
    check_len("q", model.nq, q.len())?;
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        let anchor = match link.parent {
            Some(p) => kin.pose[p].compose(&kin.x_pj[i]),
            None => kin.x_pj[i],
        };
        let (qj, sin_cos) = (&q[j.q_start..j.q_start + j.kind.nq()], kin.sin_cos[i]);
        let pose = anchor.compose(&joint_transform_at(j, &kin.axis_skew[i], qj, sin_cos));
        for k in 0..j.kind.nv() {
            kin.subspace[j.v_start + k] = anchor.apply_motion(&joint_subspace_local(j, k));
        }
        kin.inertia[i] = if kin.massless[i] { SpatialInertia::zero() } else { pose.apply_inertia(&kin.local_inertia[i]) };
        kin.anchor[i] = anchor;
        kin.pose[i] = pose;
    }
    Ok(())
}

/// Cotangents of the [`Kinematics`] outputs (same layout), for [`forward_kinematics_vjp`].
#[derive(Clone, Debug)]
pub struct KinematicsBar<T: Lane = f64> {
    /// X̄_i, the cotangent of each link pose (R̄ any 3×3, p̄).
    pub pose: Vec<Transform<T>>,
    /// S̄, one per dof.
    pub subspace: Vec<Motion<T>>,
    /// Ī_i, per link.
    pub inertia: Vec<SpatialInertia<T>>,
}

impl<T: Lane> KinematicsBar<T> {
    /// Zero cotangents for `model`.
    pub fn new(model: &Model) -> Self {
        KinematicsBar {
            pose: vec![Transform::zero_cotangent(); model.links.len()],
            subspace: vec![Motion::zero(); model.nv],
            inertia: vec![SpatialInertia::zero(); model.links.len()],
        }
    }

    /// Resets every cotangent to zero.
    pub fn clear(&mut self) {
        self.pose.iter_mut().for_each(|x| *x = Transform::zero_cotangent());
        self.subspace.iter_mut().for_each(|x| *x = Motion::zero());
        self.inertia.iter_mut().for_each(|x| *x = SpatialInertia::zero());
    }
}

/// Adjoint of [`forward_kinematics`]: adds (∂⟨bar, Kinematics(q)⟩/∂q) to `q_bar`, sweeping
/// the links in reverse. `kin` must be the forward result at `q`. `bar.pose` is used as the
/// accumulator of the pose cotangents (children add into their parents). `bar` is consumed:
/// each entry is read once and left zero, so the next substep's adjoint can accumulate into it
/// without a separate clear (on an error return it is left as it was).
pub fn forward_kinematics_vjp<T: Lane>(
    model: &Model,
    q: &[T],
    kin: &Kinematics<T>,
    bar: &mut KinematicsBar<T>,
    q_bar: &mut [T],
) -> Result<(), StateError> {
    check_len("q", model.nq, q.len())?;
    check_len("q_bar", model.nq, q_bar.len())?;
    for (i, link) in model.links.iter().enumerate().rev() {
        let j = &link.joint;
        let (anchor, pose) = (&kin.anchor[i], &kin.pose[i]);
        let mut pose_bar = std::mem::replace(&mut bar.pose[i], Transform::zero_cotangent());
        let inertia_bar = std::mem::replace(&mut bar.inertia[i], SpatialInertia::zero());
        if !kin.massless[i] {
            let (inertia_x_bar, _) = pose.apply_inertia_vjp(&kin.local_inertia[i], &inertia_bar);
            pose_bar.accumulate(&inertia_x_bar);
        }
        let (qj, sin_cos) = (&q[j.q_start..j.q_start + j.kind.nq()], kin.sin_cos[i]);
        let (mut anchor_bar, joint_bar) = anchor.compose_vjp(&joint_transform_at(j, &kin.axis_skew[i], qj, sin_cos), &pose_bar);
        for k in 0..j.kind.nv() {
            let subspace_bar = std::mem::replace(&mut bar.subspace[j.v_start + k], Motion::zero());
            let (xb, _) = anchor.apply_motion_vjp(&joint_subspace_local(j, k), &subspace_bar);
            anchor_bar.accumulate(&xb);
        }
        joint_transform_vjp(j, &kin.axis_skew[i], qj, sin_cos, &joint_bar, &mut q_bar[j.q_start..j.q_start + j.kind.nq()]);
        if let Some(p) = link.parent {
            let (parent_bar, _) = kin.pose[p].compose_vjp(&kin.x_pj[i], &anchor_bar);
            bar.pose[p].accumulate(&parent_bar);
        }
    }
    Ok(())
}

/// The joint's velocity v_J = Σ_k S_k q̇_k over its columns `s` and rates `qd` (world frame).
#[inline(always)]
pub fn joint_velocity<T: Lane>(s: &[Motion<T>], qd: &[T]) -> Motion<T> {
    let mut v = Motion::zero();
    for (sk, &qk) in s.iter().zip(qd) {
        v += sk.scale(qk);
    }
    v
}

/// Body twists v_i = v_parent + S_i q̇_i (world frame about the world origin; Featherstone
/// eq. 3.29 in world coordinates; dflex `eval_rigid_id`'s first pass). Writes one twist per link into `v`.
pub fn body_velocities<T: Lane>(model: &Model, kin: &Kinematics<T>, qd: &[T], v: &mut [Motion<T>]) -> Result<(), StateError> {
    check_len("qd", model.nv, qd.len())?;
    check_len("velocities", model.links.len(), v.len())?;
    for (i, link) in model.links.iter().enumerate() {
        let (a, b) = (link.joint.v_start, link.joint.v_start + link.joint.kind.nv());
        let vj = joint_velocity(&kin.subspace[a..b], &qd[a..b]);
        v[i] = match link.parent {
            Some(p) => v[p] + vj,
            None => vj,
        };
    }
    Ok(())
}

/// Adjoint of [`body_velocities`]: given v̄ per link (consumed: used as the accumulator that
/// children add into their parents), adds S̄_k += q̇_k·v̄_i and q̇̄_k += S_k·v̄_i.
pub fn body_velocities_vjp<T: Lane>(
    model: &Model,
    kin: &Kinematics<T>,
    qd: &[T],
    v_bar: &mut [Motion<T>],
    subspace_bar: &mut [Motion<T>],
    qd_bar: &mut [T],
) -> Result<(), StateError> {
    check_len("qd", model.nv, qd.len())?;
    check_len("qd_bar", model.nv, qd_bar.len())?;
    check_len("velocity cotangents", model.links.len(), v_bar.len())?;
    for (i, link) in model.links.iter().enumerate().rev() {
        let vb = v_bar[i];
        joint_velocity_vjp(&kin.subspace, qd, link.joint.v_start, link.joint.kind.nv(), &vb, subspace_bar, qd_bar);
        if let Some(p) = link.parent {
            v_bar[p] += vb;
        }
    }
    Ok(())
}

/// Adjoint of [`joint_velocity`] over dofs `start..start + nv`: S̄_k += q̇_k v̄_J,
/// q̇̄_k += ⟨S_k, v̄_J⟩.
#[inline(always)]
pub fn joint_velocity_vjp<T: Lane>(
    subspace: &[Motion<T>],
    qd: &[T],
    start: usize,
    nv: usize,
    vj_bar: &Motion<T>,
    subspace_bar: &mut [Motion<T>],
    qd_bar: &mut [T],
) {
    for k in start..start + nv {
        subspace_bar[k] += vj_bar.scale(qd[k]);
        qd_bar[k] += subspace[k].euclid_dot(vj_bar);
    }
}

/// Sums world-frame wrenches (about the world origin) over subtrees, in place: on return
/// `wrenches[i]` = Σ over link i and its descendants of their input wrenches.
pub fn subtree_wrenches<T: Lane>(model: &Model, wrenches: &mut [Force<T>]) {
    for (i, link) in model.links.iter().enumerate().rev() {
        if let Some(p) = link.parent {
            let f = wrenches[i];
            wrenches[p] += f;
        }
    }
}

/// Adds the generalised force τ = Σᵢ Jᵢᵀ fᵢ (N, N·m) of world-frame wrenches fᵢ (N·m, N; about
/// the world origin, one per link) into `qfrc`: τ_k = S_k·Σ_{j ∈ subtree(i)} f_j for each dof k
/// of link i (the transpose of v_i = Σ over ancestors of S q̇, [`body_velocities`]; MuJoCo's
/// `mj_applyFT` summed over the bodies). `wrenches` is left holding the subtree sums
/// ([`subtree_wrenches`]).
pub fn add_link_wrenches<T: Lane>(model: &Model, kin: &Kinematics<T>, wrenches: &mut [Force<T>], qfrc: &mut [T]) {
    subtree_wrenches(model, wrenches);
    for (link, f) in model.links.iter().zip(wrenches.iter()) {
        let dofs = link.joint.v_start..link.joint.v_start + link.joint.kind.nv();
        for (tau, s) in qfrc[dofs.clone()].iter_mut().zip(&kin.subspace[dofs]) {
            *tau += s.dot(f);
        }
    }
}

/// Adjoint of [`add_link_wrenches`] given the forward's subtree sums `subtree` and τ̄ =
/// `qfrc_bar`: adds S̄_k += τ̄_k·f_sub,i into `subspace_bar` and returns each link's wrench
/// cotangent f̄_i = Σ over link i and its ancestors of S_k τ̄_k.
pub fn add_link_wrenches_vjp<T: Lane>(
    model: &Model,
    kin: &Kinematics<T>,
    subtree: &[Force<T>],
    qfrc_bar: &[T],
    subspace_bar: &mut [Motion<T>],
) -> Vec<Force<T>> {
    let mut wrench_bar = vec![Force::zero(); model.links.len()];
    for (i, link) in model.links.iter().enumerate() {
        let j = &link.joint;
        let mut fb = link.parent.map_or(Force::zero(), |p| wrench_bar[p]);
        for k in j.v_start..j.v_start + j.kind.nv() {
            let s = kin.subspace[k];
            fb += Force { ang: s.ang * qfrc_bar[k], lin: s.lin * qfrc_bar[k] };
            let fs = subtree[i];
            subspace_bar[k] += Motion { ang: fs.ang * qfrc_bar[k], lin: fs.lin * qfrc_bar[k] };
        }
        wrench_bar[i] = fb;
    }
    wrench_bar
}
