//! Ground penalty contact at a point (dflex `eval_rigid_contacts_art` in `dflex/adjoint.py`'s
//! kernels and `Model.collide` in `dflex/model.py`), on the z-up ground plane z = 0 with
//! normal n = (0, 0, 1) (our models are z-up, as in MJCF; dflex's plane is y = 0 in its y-up
//! world), and the contact stage of a substep ([`contact_wrenches`]) that turns every contact
//! point's force into a wrench on its link.
//!
//! For a contact point at world position p with offset (radius) δ, the depth is
//! d = −(n·p − δ). Nothing acts while d ≤ 0. In contact the force on the body, applied at the
//! point p − n·δ, is
//!
//! F = n·(ke·d + kd·d·max(−v_n, 0)) − t̂·min(kf·|v_t|, μ·ke·d),
//!
//! with v_n = n·v, v_t = v − n·v_n and t̂ = v_t/|v_t| (N). The damping is Hunt–Crossley style,
//! proportional to depth and active only while approaching; friction is viscous, capped by
//! Coulomb's law on the elastic normal force only.
//!
//! **Friction near v_t = 0.** Uncapped, −t̂·kf·|v_t| = −kf·v_t exactly, so that branch is
//! written as the linear −kf·v_t: no norm, no division, smooth through v_t = 0 and zero there
//! (the reference's `normalize(0) = 0`). The normalisation t̂ appears only in the capped branch,
//! which is taken only while kf·|v_t| > μ·ke·d > 0, so |v_t| is bounded away from zero wherever
//! it is evaluated. No smoothing is needed and the adjoint is exact on both branches. The branch
//! test compares squares, kf²|v_t|² > (μ·ke·d)², so no square root is taken at v_t = 0.
//!
//! All branches (in contact, approaching, capped) are chosen lane by lane on real parts, as
//! selects ([`ContactLanes`]): f64, dual numbers and four environments in SIMD lanes run the
//! same code, each lane exactly the arithmetic of its own branch. The force is continuous across
//! each branch and has kinks there.

use nalgebra::{SimdBool, Vector3};

use crate::scalar::{c, select_zero, Lane};
use crate::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use crate::sim::model::{ContactParams, ContactPoint, Link, Model, ShapeKind};
use crate::spatial::{Force, Motion, Transform};

/// Which pieces of the contact law are active at a state (from real parts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ContactRegime {
    /// d > 0.
    pub in_contact: bool,
    /// v_n < 0 (the damping term acts).
    pub approaching: bool,
    /// kf·|v_t| > μ·ke·d (friction at the Coulomb cap).
    pub friction_capped: bool,
}

/// Whether a point at height `z` (m) with offset `offset` (m) is in contact: d = δ − z > 0,
/// lane by lane.
#[inline(always)]
pub fn in_contact<T: Lane>(z: T, offset: f64) -> T::SimdBool {
    (c::<T>(offset) - z).simd_gt(T::zero())
}

/// The regime of the contact law at world position `p` (m), velocity `v` (m/s), offset `offset`
/// ([`ContactLanes::at`] on f64).
pub fn contact_regime(
    params: &ContactParams,
    p: &Vector3<f64>,
    v: &Vector3<f64>,
    offset: f64,
) -> ContactRegime {
    let r = ContactLanes::at(params, p, v, offset);
    ContactRegime { in_contact: r.in_contact, approaching: r.approaching, friction_capped: r.friction_capped }
}

/// The regime of the contact law lane by lane ([`contact_regime`] for every lane at once).
#[derive(Clone, Copy, Debug)]
pub struct ContactLanes<B> {
    /// d > 0.
    pub in_contact: B,
    /// v_n < 0.
    pub approaching: B,
    /// kf²·|v_t|² > (μ·ke·d)².
    pub friction_capped: B,
}

impl<B: SimdBool> ContactLanes<B> {
    /// The regime at world position `p` (m), velocity `v` (m/s), offset `offset` (m), with the
    /// same arithmetic as [`contact_regime`].
    pub fn at<T: Lane<SimdBool = B>>(params: &ContactParams, p: &Vector3<T>, v: &Vector3<T>, offset: f64) -> Self {
        let d = c::<T>(offset) - p.z;
        let vt2 = v.x * v.x + v.y * v.y;
        let cap = c::<T>(params.mu * params.ke) * d;
        ContactLanes {
            in_contact: in_contact(p.z, offset),
            approaching: v.z.simd_lt(T::zero()),
            friction_capped: (c::<T>(params.kf * params.kf) * vt2).simd_gt(cap * cap),
        }
    }
}

/// The point where the contact force acts: p − n·offset (m), the lowest point of a sphere or
/// capsule cap. Its material velocity is the `v` that [`ground_contact_force`] takes.
pub fn contact_application_point<T: Lane>(p: &Vector3<T>, offset: f64) -> Vector3<T> {
    Vector3::new(p.x, p.y, p.z - c::<T>(offset))
}

/// The ground force (N, world frame) on a body at the contact point of world position `p` (m)
/// with `offset` (m), where the body's material point at the application point moves with
/// velocity `v` (m/s). Zero out of contact. See the module docs for the law and its source.
pub fn ground_contact_force<T: Lane>(
    params: &ContactParams,
    p: &Vector3<T>,
    v: &Vector3<T>,
    offset: f64,
) -> Vector3<T> {
    let regime = ContactLanes::at(params, p, v, offset);
    let d = c::<T>(offset) - p.z;
    let (ke, kd, kf, mu) =
        (c::<T>(params.ke), c::<T>(params.kd), c::<T>(params.kf), c::<T>(params.mu));
    let elastic = ke * d;
    let normal = (elastic - kd * d * v.z).select(regime.approaching, elastic);
    let vt = Vector3::new(v.x, v.y, T::zero());
    let capped = vt * (mu * ke * d / vt.norm());
    let friction = capped.zip_map(&(vt * kf), |a, b| a.select(regime.friction_capped, b));
    (Vector3::new(T::zero(), T::zero(), normal) - friction).map(|x| select_zero(!regime.in_contact, x))
}

/// Adjoint of [`ground_contact_force`]: given F̄ (world), returns (p̄, v̄).
///
/// With d = δ − p_z: ∂(ke·d)/∂p_z = −ke; the damping term −kd·d·v_n gives p̄_z += kd·v_n·F̄_z and
/// v̄_z −= kd·d·F̄_z; uncapped friction −kf·v_t gives v̄_t −= kf·F̄_t; capped friction
/// −μ·ke·d·t̂ gives p̄_z += μ·ke·(t̂·F̄_t) and v̄_t −= μ·ke·d·(I − t̂t̂ᵀ)F̄_t/|v_t|.
pub fn ground_contact_force_vjp<T: Lane>(
    params: &ContactParams,
    p: &Vector3<T>,
    v: &Vector3<T>,
    offset: f64,
    force_bar: &Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    let regime = ContactLanes::at(params, p, v, offset);
    let zero = T::zero();
    let d = c::<T>(offset) - p.z;
    let (ke, kd, kf, mu) = (c::<T>(params.ke), c::<T>(params.kd), c::<T>(params.kf), c::<T>(params.mu));
    // Normal: F_z = ke·d − kd·d·v_z (approaching only).
    let pz = zero - ke * force_bar.z;
    let pz = (pz + kd * v.z * force_bar.z).select(regime.approaching, pz);
    let v_bar = Vector3::new(zero, zero, (zero - kd * d * force_bar.z).select(regime.approaching, zero));
    // Friction: F_t = −(…), tangential components only.
    let fb_t = Vector3::new(force_bar.x, force_bar.y, zero);
    let vt = Vector3::new(v.x, v.y, zero);
    let speed = vt.norm();
    let t_hat = vt / speed;
    let along = t_hat.dot(&fb_t);
    let pz = (pz + mu * ke * along).select(regime.friction_capped, pz);
    let capped = v_bar - (fb_t - t_hat * along) * (mu * ke * d / speed);
    let v_bar = capped.zip_map(&(v_bar - fb_t * kf), |a, b| a.select(regime.friction_capped, b));
    let out = !regime.in_contact;
    (Vector3::new(zero, zero, select_zero(out, pz)), v_bar.map(|x| select_zero(out, x)))
}

/// The spatial force (torque about the world origin, force) = (p×F, F) of a force F (N) acting
/// at world point p (m): N·m and N, angular first (Featherstone 2008 §2.9). Used for
/// contact and muscle forces alike.
pub fn point_force_wrench<T: Lane>(p: &Vector3<T>, force: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    (p.cross(force), *force)
}

/// Adjoint of [`point_force_wrench`]: given (τ̄, F̄), returns (p̄, F̄_in) = (F×τ̄, τ̄×p + F̄).
pub fn point_force_wrench_vjp<T: Lane>(
    p: &Vector3<T>,
    force: &Vector3<T>,
    torque_bar: &Vector3<T>,
    force_bar: &Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    (force.cross(torque_bar), torque_bar.cross(p) + force_bar)
}

/// The ground's spatial force on the body at one contact point, about the world origin:
/// (p_c×F, F) with F = [`ground_contact_force`] and p_c = [`contact_application_point`]
/// (N·m, N; angular first). Inputs as for [`ground_contact_force`].
pub fn ground_contact_wrench<T: Lane>(
    params: &ContactParams,
    p: &Vector3<T>,
    v: &Vector3<T>,
    offset: f64,
) -> (Vector3<T>, Vector3<T>) {
    let force = ground_contact_force(params, p, v, offset);
    point_force_wrench(&contact_application_point(p, offset), &force)
}

/// Adjoint of [`ground_contact_wrench`]: given (τ̄, F̄), returns (p̄, v̄), chaining
/// [`point_force_wrench_vjp`] (p_c̄ = p̄ contribution, since ∂p_c/∂p = I) and
/// [`ground_contact_force_vjp`].
pub fn ground_contact_wrench_vjp<T: Lane>(
    params: &ContactParams,
    p: &Vector3<T>,
    v: &Vector3<T>,
    offset: f64,
    torque_bar: &Vector3<T>,
    force_bar: &Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    let force = ground_contact_force(params, p, v, offset);
    let pc = contact_application_point(p, offset);
    let (pc_bar, f_bar) = point_force_wrench_vjp(&pc, &force, torque_bar, force_bar);
    let (p_bar, v_bar) = ground_contact_force_vjp(params, p, v, offset, &f_bar);
    (p_bar + pc_bar, v_bar)
}

/// The ground-contact points of a set of links (dflex `Model.collide`), fixed on the
/// links, in link order and shape order:
/// - sphere: its centre, offset = radius;
/// - capsule: its two end points, ±half_length along the shape's local x axis, offset = radius;
/// - box: its 8 corners, offset 0.
pub fn contact_points(links: &[Link]) -> Vec<ContactPoint> {
    let mut points = Vec::new();
    for (index, link) in links.iter().enumerate() {
        for shape in &link.shapes {
            let mut push = |local: Vector3<f64>, offset: f64| {
                let local = shape.pose.transform_point(&local.into()).coords;
                points.push(ContactPoint { link: index, local, offset });
            };
            match shape.kind {
                ShapeKind::Sphere { radius } => push(Vector3::zeros(), radius),
                ShapeKind::Capsule { radius, half_length } => {
                    push(Vector3::new(-half_length, 0.0, 0.0), radius);
                    push(Vector3::new(half_length, 0.0, 0.0), radius);
                }
                ShapeKind::Box { half_extents: h } => {
                    for corner in 0..8 {
                        let sign = |bit: usize| if corner >> bit & 1 == 1 { 1.0 } else { -1.0 };
                        push(Vector3::new(sign(0) * h.x, sign(1) * h.y, sign(2) * h.z), 0.0);
                    }
                }
            }
        }
    }
    points
}

/// The velocity (m/s) of the material point at world position p of a body with world twist
/// (ω, v₀) about the world origin: v₀ + ω × p (Featherstone 2008 §2.8).
#[inline(always)]
pub fn point_velocity<T: Lane>(twist: &Motion<T>, p: &Vector3<T>) -> Vector3<T> {
    twist.lin + twist.ang.cross(p)
}

/// Adjoint of [`point_velocity`]: given v̄, adds (ω̄ += p × v̄, v̄₀ += v̄) to `twist_bar` and
/// returns p̄ = v̄ × ω.
#[inline(always)]
pub fn point_velocity_vjp<T: Lane>(twist: &Motion<T>, p: &Vector3<T>, v_bar: &Vector3<T>, twist_bar: &mut Motion<T>) -> Vector3<T> {
    twist_bar.ang += p.cross(v_bar);
    twist_bar.lin += v_bar;
    v_bar.cross(&twist.ang)
}

/// The contact stage: adds the ground's wrench at every contact point of `model` into
/// `data.cfrc_ext` (per link, world frame about the world origin; N·m, N). For a point c on
/// link i, p = X_i·c, the application point p_c = p − n·offset moves with
/// v = [`point_velocity`](v_i, p_c), and f_ext,i += [`ground_contact_wrench`](p, v). A lane out
/// of contact ([`in_contact`]) keeps its wrench as it was (no zero is added), and a point out of
/// contact in every lane is skipped. Needs the position and velocity stages.
pub fn contact_wrenches<T: Lane>(model: &Model, data: &mut ForwardDynamics<T>) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for cp in &model.contacts {
        let p = pose[cp.link].transform_point(&cp.local.map(c));
        let touching = in_contact(p.z, cp.offset);
        if !touching.any() {
            continue; // no force, and so no wrench (exactly zero)
        }
        let v = point_velocity(&twist[cp.link], &contact_application_point(&p, cp.offset));
        let (ang, lin) = ground_contact_wrench(&model.contact, &p, &v, cp.offset);
        let f = &mut data.cfrc_ext[cp.link];
        *f = Force::select(touching, &(*f + Force::new(ang, lin)), f);
    }
}

/// Adjoint of [`contact_wrenches`]: given f̄_ext in `bar.cfrc_ext`, adds X̄_i into
/// `bar.kinematics.pose` and v̄_i into `bar.cvel`, lane by lane only where the point is in
/// contact ([`in_contact`], d > 0): elsewhere [`ground_contact_force_vjp`] passes nothing back
/// (d < 0 has zero force all around; d = 0 takes the same branch as the forward), so leaving
/// those lanes untouched is exact.
pub fn contact_wrenches_vjp<T: Lane>(model: &Model, data: &ForwardDynamics<T>, bar: &mut ForwardDynamicsBar<T>) {
    let (pose, twist) = (&data.kinematics.pose, &data.cvel);
    for cp in &model.contacts {
        let (x, local) = (&pose[cp.link], cp.local.map(c));
        let p = x.transform_point(&local);
        let touching = in_contact(p.z, cp.offset);
        if !touching.any() {
            continue; // nothing passes back from a point out of contact
        }
        let pc = contact_application_point(&p, cp.offset);
        let v = point_velocity(&twist[cp.link], &pc);
        let fb = &bar.cfrc_ext[cp.link];
        let (mut p_bar, v_bar) = ground_contact_wrench_vjp(&model.contact, &p, &v, cp.offset, &fb.ang, &fb.lin);
        let mut twist_bar = bar.cvel[cp.link];
        p_bar += point_velocity_vjp(&twist[cp.link], &pc, &v_bar, &mut twist_bar);
        bar.cvel[cp.link] = Motion::select(touching, &twist_bar, &bar.cvel[cp.link]);
        let mut pose_bar = bar.kinematics.pose[cp.link];
        pose_bar.accumulate(&x.transform_point_vjp(&local, &p_bar).0);
        bar.kinematics.pose[cp.link] = Transform::select(touching, &pose_bar, &bar.kinematics.pose[cp.link]);
    }
}
