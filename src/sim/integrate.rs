//! Semi-implicit (symplectic) Euler over joint coordinates, with h = dt/substeps (dflex
//! `jcalc_integrate` in `dflex/adjoint.py`'s kernels):
//!
//! - revolute, prismatic: q̇' = q̇ + q̈·h, then q' = q + q̇'·h;
//! - ball: ω' = ω + ω̇·h, then r' = normalise(r + ½h·(0, ω')⊗r);
//! - free: the same for the angular part; the position moves with the body point at its
//!   origin, p' = p + (v' + ω'×p)·h.
//!
//! **Conventions** (`sim::kinematics`): quaternions (w, x, y, z), r maps the child (joint)
//! frame into the parent frame; ω is in the parent frame (the world, for a free joint), and a
//! free joint's q̇ = (ω, v) is the world twist about the world origin. The rotation step is
//! first-order in h and keeps |r'| = 1 exactly up to rounding; for a constant ω each step is an
//! exact rotation by 2·atan(|ω|h/2) = |ω|h − (|ω|h)³/12 + … about ω.
//!
//! Every adjoint is exact (no branches, no kinks).

use nalgebra::{Quaternion, Vector3};

use crate::scalar::{c, Lane};
use crate::sim::dynamics::ForwardDynamicsBar;
use crate::sim::joint::quaternion_at;
use crate::sim::model::{JointType, Model};

/// One semi-implicit Euler step of a scalar coordinate: q̇' = q̇ + q̈·h, q' = q + q̇'·h.
/// Returns (q', q̇'). Units: those of q, per second, per second squared; h in seconds.
pub fn integrate_scalar<T: Lane>(q: T, qd: T, qdd: T, h: f64) -> (T, T) {
    let qd_next = qd + qdd * c(h);
    (q + qd_next * c(h), qd_next)
}

/// Adjoint of [`integrate_scalar`]: given (q̄', q̇̄'), returns (q̄, q̇̄, q̈̄) =
/// (q̄', q̇̄' + h·q̄', h·(q̇̄' + h·q̄')).
pub fn integrate_scalar_vjp<T: Lane>(h: f64, q_bar: T, qd_bar: T) -> (T, T, T) {
    let qd_next_bar = qd_bar + c::<T>(h) * q_bar;
    (q_bar, qd_next_bar, c::<T>(h) * qd_next_bar)
}

/// The rotation step r' = normalise(r + ṙ·h) with ṙ = ½·(0, ω)⊗r, ω (rad/s) in the parent
/// frame, over h (s). Source: dflex `jcalc_integrate`.
pub fn integrate_rotation<T: Lane>(r: &Quaternion<T>, omega: &Vector3<T>, h: f64) -> Quaternion<T> {
    let s = r + Quaternion::from_imag(*omega) * r * c::<T>(0.5) * c::<T>(h);
    s / s.norm()
}

/// Adjoint of [`integrate_rotation`]: given r̄', returns (r̄, ω̄).
///
/// With s = r + ½h·w⊗r and r' = s/|s|: s̄ = (r̄' − r'(r'·r̄'))/|s|. For a product c = a⊗b,
/// ā = c̄⊗b* and b̄ = a*⊗c̄, so r̄ = s̄ + ½h·w*⊗s̄ and ω̄ = ½h·Im(s̄⊗r*).
pub fn integrate_rotation_vjp<T: Lane>(r: &Quaternion<T>, omega: &Vector3<T>, h: f64, r_next_bar: &Quaternion<T>) -> (Quaternion<T>, Vector3<T>) {
    let s = r + Quaternion::from_imag(*omega) * r * c::<T>(0.5) * c::<T>(h);
    let norm = s.norm();
    let r_next = s / norm;
    let s_bar = (r_next_bar - r_next * r_next.dot(r_next_bar)) / norm;
    let half_h = c::<T>(0.5 * h);
    let (r_extra, w_bar) = (Quaternion::from_imag(-omega) * s_bar, s_bar * r.conjugate());
    (s_bar + r_extra * half_h, w_bar.imag() * half_h)
}

/// One step of a ball joint: ω' = ω + ω̇·h, r' = [`integrate_rotation`](r, ω', h).
/// Returns (r', ω').
pub fn integrate_ball<T: Lane>(r: &Quaternion<T>, omega: &Vector3<T>, omega_dot: &Vector3<T>, h: f64) -> (Quaternion<T>, Vector3<T>) {
    let omega_next = omega + omega_dot * c::<T>(h);
    (integrate_rotation(r, &omega_next, h), omega_next)
}

/// Adjoint of [`integrate_ball`]: given (r̄', ω̄'), returns (r̄, ω̄, ω̇̄).
pub fn integrate_ball_vjp<T: Lane>(
    r: &Quaternion<T>,
    omega: &Vector3<T>,
    omega_dot: &Vector3<T>,
    h: f64,
    r_next_bar: &Quaternion<T>,
    omega_next_bar: &Vector3<T>,
) -> (Quaternion<T>, Vector3<T>, Vector3<T>) {
    let omega_next = omega + omega_dot * c::<T>(h);
    let (r_bar, w_bar) = integrate_rotation_vjp(r, &omega_next, h, r_next_bar);
    let total = omega_next_bar + w_bar;
    (r_bar, total, total * c::<T>(h))
}

/// The state of a free joint: world position p (m) of the body origin, rotation r, and the
/// world twist about the world origin, angular velocity ω (rad/s) and linear velocity v (m/s)
/// (v the velocity of the body point at the world origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeState<T: Lane> {
    /// Body origin in the world frame.
    pub position: Vector3<T>,
    /// Body-to-world rotation (w, x, y, z).
    pub rotation: Quaternion<T>,
    /// ω.
    pub angular: Vector3<T>,
    /// v.
    pub linear: Vector3<T>,
}

/// One step of a free joint with angular and linear accelerations (the q̈ of its dofs).
/// Velocities first (ω' = ω + ω̇h, v' = v + v̇h), then p' = p + (v' + ω'×p)·h and the rotation
/// step. Source: dflex `jcalc_integrate` (free joint).
pub fn integrate_free<T: Lane>(state: &FreeState<T>, angular_acc: &Vector3<T>, linear_acc: &Vector3<T>, h: f64) -> FreeState<T> {
    let hh = c::<T>(h);
    let angular = state.angular + angular_acc * hh;
    let linear = state.linear + linear_acc * hh;
    let origin_velocity = linear + angular.cross(&state.position);
    FreeState {
        position: state.position + origin_velocity * hh,
        rotation: integrate_rotation(&state.rotation, &angular, h),
        angular,
        linear,
    }
}

/// Adjoint of [`integrate_free`]: given the cotangent of the next state, returns the cotangent of
/// the state and of (ω̇, v̇) (the step is linear in v̇, so v̇ itself is not needed).
/// p' = p + (v' + ω'×p)h adds h·(p̄'×ω') to p̄ and h·(p×p̄') to ω̄'.
pub fn integrate_free_vjp<T: Lane>(state: &FreeState<T>, angular_acc: &Vector3<T>, h: f64, next_bar: &FreeState<T>) -> (FreeState<T>, Vector3<T>, Vector3<T>) {
    let hh = c::<T>(h);
    let angular = state.angular + angular_acc * hh;
    let p_bar_next = next_bar.position;
    let position_bar = p_bar_next + p_bar_next.cross(&angular) * hh;
    let mut angular_bar = next_bar.angular + state.position.cross(&p_bar_next) * hh;
    let linear_bar = next_bar.linear + p_bar_next * hh;
    let (rotation_bar, w_bar) = integrate_rotation_vjp(&state.rotation, &angular, h, &next_bar.rotation);
    angular_bar += w_bar;
    let bar = FreeState { position: position_bar, rotation: rotation_bar, angular: angular_bar, linear: linear_bar };
    (bar, angular_bar * hh, linear_bar * hh)
}

/// The 3-vector at `start` of `x`.
pub fn vector_at<T: Lane>(x: &[T], start: usize) -> Vector3<T> {
    Vector3::new(x[start], x[start + 1], x[start + 2])
}

fn write_vector<T: Lane>(x: &mut [T], start: usize, v: &Vector3<T>) {
    x[start..start + 3].copy_from_slice(v.as_slice());
}

fn add_vector<T: Lane>(x: &mut [T], start: usize, v: &Vector3<T>) {
    for k in 0..3 {
        x[start + k] += v[k];
    }
}

fn write_quaternion<T: Lane>(x: &mut [T], start: usize, r: &Quaternion<T>) {
    x[start..start + 4].copy_from_slice(&[r.w, r.i, r.j, r.k]);
}

fn add_quaternion<T: Lane>(x: &mut [T], start: usize, r: &Quaternion<T>) {
    for (k, v) in [r.w, r.i, r.j, r.k].into_iter().enumerate() {
        x[start + k] += v;
    }
}

fn free_state_at<T: Lane>(q: &[T], qd: &[T], qs: usize, vs: usize) -> FreeState<T> {
    FreeState { position: vector_at(q, qs), rotation: quaternion_at(q, qs + 3), angular: vector_at(qd, vs), linear: vector_at(qd, vs + 3) }
}

/// One semi-implicit Euler step of every joint of `model`: (q, q̇, q̈) ↦ (q', q̇') into
/// (`q_next`, `qd_next`), with q of length nq, q̇ and q̈ of length nv (module docs for the
/// layouts). Fixed joints have no coordinates.
#[track_caller]
pub fn integrate_joints<T: Lane>(model: &Model, q: &[T], qd: &[T], qdd: &[T], h: f64, q_next: &mut [T], qd_next: &mut [T]) {
    assert_eq!((q.len(), qd.len(), qdd.len(), q_next.len(), qd_next.len()), (model.nq, model.nv, model.nv, model.nq, model.nv), "integrate_joints: sizes");
    for link in &model.links {
        let (qs, vs) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Revolute | JointType::Prismatic => {
                (q_next[qs], qd_next[vs]) = integrate_scalar(q[qs], qd[vs], qdd[vs], h);
            }
            JointType::Ball => {
                let (r, w) = integrate_ball(&quaternion_at(q, qs), &vector_at(qd, vs), &vector_at(qdd, vs), h);
                write_quaternion(q_next, qs, &r);
                write_vector(qd_next, vs, &w);
            }
            JointType::Free => {
                let next = integrate_free(&free_state_at(q, qd, qs, vs), &vector_at(qdd, vs), &vector_at(qdd, vs + 3), h);
                write_vector(q_next, qs, &next.position);
                write_quaternion(q_next, qs + 3, &next.rotation);
                write_vector(qd_next, vs, &next.angular);
                write_vector(qd_next, vs + 3, &next.linear);
            }
            JointType::Fixed => {}
        }
    }
}

/// Adjoint of [`integrate_joints`]: given (q̄', q̇̄') = `next_bar`, **adds** q̄ into `bar.q`
/// and q̇̄ into `bar.qd`, and **sets** q̈̄ in `bar.qacc`.
pub fn integrate_joints_vjp<T: Lane>(model: &Model, q: &[T], qd: &[T], qdd: &[T], h: f64, next_bar: (&[T], &[T]), bar: &mut ForwardDynamicsBar<T>) {
    let (q_next_bar, qd_next_bar) = next_bar;
    let ForwardDynamicsBar { q: q_bar, qd: qd_bar, qacc: qdd_bar, .. } = bar;
    for link in &model.links {
        let (qs, vs) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Revolute | JointType::Prismatic => {
                let (a, b, c) = integrate_scalar_vjp(h, q_next_bar[qs], qd_next_bar[vs]);
                q_bar[qs] += a;
                qd_bar[vs] += b;
                qdd_bar[vs] = c;
            }
            JointType::Ball => {
                let (rb, wb, ab) = integrate_ball_vjp(&quaternion_at(q, qs), &vector_at(qd, vs), &vector_at(qdd, vs), h, &quaternion_at(q_next_bar, qs), &vector_at(qd_next_bar, vs));
                add_quaternion(q_bar, qs, &rb);
                add_vector(qd_bar, vs, &wb);
                write_vector(qdd_bar, vs, &ab);
            }
            JointType::Free => {
                let next = free_state_at(q_next_bar, qd_next_bar, qs, vs);
                let (fb, ab, lb) = integrate_free_vjp(&free_state_at(q, qd, qs, vs), &vector_at(qdd, vs), h, &next);
                add_vector(q_bar, qs, &fb.position);
                add_quaternion(q_bar, qs + 3, &fb.rotation);
                add_vector(qd_bar, vs, &fb.angular);
                add_vector(qd_bar, vs + 3, &fb.linear);
                write_vector(qdd_bar, vs, &ab);
                write_vector(qdd_bar, vs + 3, &lb);
            }
            JointType::Fixed => {}
        }
    }
}
