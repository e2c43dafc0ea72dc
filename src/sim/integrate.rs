//! Semi-implicit (symplectic) Euler over joint coordinates, with h = dt/substeps
//! (spec/shac-reference §3.7, dflex `jcalc_integrate`):
//!
//! - revolute, prismatic: q̇' = q̇ + q̈·h, then q' = q + q̇'·h;
//! - ball: ω' = ω + ω̇·h, then r' = normalise(r + ½·Ω(ω')·h) (the rotation step below);
//! - free: the same for the angular part; the linear part per [`FreeConvention`].
//!
//! **Quaternions.** (w, x, y, z) order, as in MuJoCo and `sim::model`; r maps the child (joint)
//! frame into the parent frame. The rotation step is
//! r' = normalise(r + ½h·(0, ω)⊗r) for ω in the parent frame ([`AngularFrame::Parent`], dflex) or
//! r' = normalise(r + ½h·r⊗(0, ω)) for ω in the child frame ([`AngularFrame::Child`], MuJoCo).
//! Both are first-order in h and keep |r'| = 1 exactly up to rounding; for a constant ω each step
//! is an exact rotation by 2·atan(|ω|h/2) = |ω|h − (|ω|h)³/12 + … about ω.
//!
//! Every adjoint is exact (no branches, no kinks).

use nalgebra::{Quaternion, Vector3};

use crate::scalar::{c, Real};
use crate::sim::joint::quaternion_at;
use crate::sim::model::{JointType, Model};

/// The frame in which an angular velocity ω is given, relative to the rotation r it moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AngularFrame {
    /// ω in the parent frame (the world, for a free joint): ṙ = ½·(0, ω)⊗r. The reference's
    /// convention (spec §3.4, §3.7: the ball's ω is in the parent joint frame; free in world).
    Parent,
    /// ω in the child (body) frame: ṙ = ½·r⊗(0, ω). MuJoCo's convention for ball and free joints.
    Child,
}

/// How a free joint's six velocity coordinates are laid out and integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FreeConvention {
    /// The reference's spatial twist (spec §3.2): q̇ = (ω, v), angular first, both in the world
    /// frame, v the velocity of the body point at the world origin. p' = p + (v' + ω'×p)·h and
    /// r' = rotation step with [`AngularFrame::Parent`].
    SpatialTwist,
    /// MuJoCo's layout: q̇ = (v, ω), v the velocity of the body origin in the world frame, ω in
    /// the body frame. p' = p + v'·h and r' = rotation step with [`AngularFrame::Child`].
    MuJoCo,
}

/// The frame conventions of the ball and free joints, fixed by the kinematics that produced ω.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IntegratorConventions {
    /// Frame of a ball joint's ω.
    pub ball: AngularFrame,
    /// Layout and frames of a free joint's velocity.
    pub free: FreeConvention,
}

impl IntegratorConventions {
    /// dflex's conventions (spec §3.2–§3.4, §3.7).
    pub const REFERENCE: Self =
        IntegratorConventions { ball: AngularFrame::Parent, free: FreeConvention::SpatialTwist };
    /// MuJoCo's conventions (ball ω in the child frame; free (v world, ω body)).
    pub const MUJOCO: Self =
        IntegratorConventions { ball: AngularFrame::Child, free: FreeConvention::MuJoCo };
}

/// One semi-implicit Euler step of a scalar coordinate: q̇' = q̇ + q̈·h, q' = q + q̇'·h.
/// Returns (q', q̇'). Units: those of q, per second, per second squared; h in seconds.
pub fn integrate_scalar<T: Real>(q: T, qd: T, qdd: T, h: f64) -> (T, T) {
    let qd_next = qd + qdd * c(h);
    (q + qd_next * c(h), qd_next)
}

/// Adjoint of [`integrate_scalar`]: given (q̄', q̇̄'), returns (q̄, q̇̄, q̈̄) =
/// (q̄', q̇̄' + h·q̄', h·(q̇̄' + h·q̄')).
pub fn integrate_scalar_vjp(h: f64, q_bar: f64, qd_bar: f64) -> (f64, f64, f64) {
    let qd_next_bar = qd_bar + h * q_bar;
    (q_bar, qd_next_bar, h * qd_next_bar)
}

/// ½·(0, ω)⊗r (parent frame) or ½·r⊗(0, ω) (child frame): the quaternion rate ṙ.
fn quaternion_rate<T: Real>(
    r: &Quaternion<T>,
    omega: &Vector3<T>,
    frame: AngularFrame,
) -> Quaternion<T> {
    let w = Quaternion::from_imag(*omega);
    let product = match frame {
        AngularFrame::Parent => w * r,
        AngularFrame::Child => r * w,
    };
    product * c::<T>(0.5)
}

/// The rotation step r' = normalise(r + ṙ·h), ṙ = [`AngularFrame`]'s quaternion rate of ω (rad/s)
/// over h (s). Source: spec §3.7 (parent frame); MuJoCo's `mj_integratePos` frame for the child.
pub fn integrate_rotation<T: Real>(
    r: &Quaternion<T>,
    omega: &Vector3<T>,
    h: f64,
    frame: AngularFrame,
) -> Quaternion<T> {
    let s = r + quaternion_rate(r, omega, frame) * c::<T>(h);
    s / s.norm()
}

/// Adjoint of [`integrate_rotation`]: given r̄', returns (r̄, ω̄).
///
/// With s = r + ½h·P and r' = s/|s|: s̄ = (r̄' − r'(r'·r̄'))/|s|. For a product c = a⊗b,
/// ā = c̄⊗b* and b̄ = a*⊗c̄ (right and left multiplication are orthogonal up to scale), so
/// parent frame (P = w⊗r): r̄ = s̄ + ½h·w*⊗s̄, ω̄ = ½h·Im(s̄⊗r*);
/// child frame (P = r⊗w): r̄ = s̄ + ½h·s̄⊗w*, ω̄ = ½h·Im(r*⊗s̄).
pub fn integrate_rotation_vjp(
    r: &Quaternion<f64>,
    omega: &Vector3<f64>,
    h: f64,
    frame: AngularFrame,
    r_next_bar: &Quaternion<f64>,
) -> (Quaternion<f64>, Vector3<f64>) {
    let s = r + quaternion_rate(r, omega, frame) * h;
    let norm = s.norm();
    let r_next = s / norm;
    let s_bar = (r_next_bar - r_next * r_next.dot(r_next_bar)) / norm;
    let w_conj = Quaternion::from_imag(-omega);
    let half_h = 0.5 * h;
    let (r_extra, w_bar) = match frame {
        AngularFrame::Parent => (w_conj * s_bar, s_bar * r.conjugate()),
        AngularFrame::Child => (s_bar * w_conj, r.conjugate() * s_bar),
    };
    (s_bar + r_extra * half_h, w_bar.imag() * half_h)
}

/// One step of a ball joint: ω' = ω + ω̇·h, r' = [`integrate_rotation`](r, ω', h, frame).
/// Returns (r', ω').
pub fn integrate_ball<T: Real>(
    r: &Quaternion<T>,
    omega: &Vector3<T>,
    omega_dot: &Vector3<T>,
    h: f64,
    frame: AngularFrame,
) -> (Quaternion<T>, Vector3<T>) {
    let omega_next = omega + omega_dot * c::<T>(h);
    (integrate_rotation(r, &omega_next, h, frame), omega_next)
}

/// Adjoint of [`integrate_ball`]: given (r̄', ω̄'), returns (r̄, ω̄, ω̇̄).
pub fn integrate_ball_vjp(
    r: &Quaternion<f64>,
    omega: &Vector3<f64>,
    omega_dot: &Vector3<f64>,
    h: f64,
    frame: AngularFrame,
    r_next_bar: &Quaternion<f64>,
    omega_next_bar: &Vector3<f64>,
) -> (Quaternion<f64>, Vector3<f64>, Vector3<f64>) {
    let omega_next = omega + omega_dot * h;
    let (r_bar, w_bar) = integrate_rotation_vjp(r, &omega_next, h, frame, r_next_bar);
    let total = omega_next_bar + w_bar;
    (r_bar, total, total * h)
}

/// The state of a free joint: world position p (m) of the body origin, rotation r, angular
/// velocity ω (rad/s) and linear velocity v (m/s), their frames per [`FreeConvention`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeState<T: Real> {
    /// Body origin in the world frame.
    pub position: Vector3<T>,
    /// Body-to-world rotation (w, x, y, z).
    pub rotation: Quaternion<T>,
    /// ω.
    pub angular: Vector3<T>,
    /// v.
    pub linear: Vector3<T>,
}

/// One step of a free joint under `convention`, with angular and linear accelerations (the q̈
/// of its dofs). Velocities first (ω' = ω + ω̇h, v' = v + v̇h), then
/// SpatialTwist: p' = p + (v' + ω'×p)·h, r' = rotation step (Parent);
/// MuJoCo: p' = p + v'·h, r' = rotation step (Child). Source: spec §3.7; MuJoCo `mj_integratePos`.
pub fn integrate_free<T: Real>(
    state: &FreeState<T>,
    angular_acc: &Vector3<T>,
    linear_acc: &Vector3<T>,
    h: f64,
    convention: FreeConvention,
) -> FreeState<T> {
    let hh = c::<T>(h);
    let angular = state.angular + angular_acc * hh;
    let linear = state.linear + linear_acc * hh;
    let (origin_velocity, frame) = match convention {
        FreeConvention::SpatialTwist => {
            (linear + angular.cross(&state.position), AngularFrame::Parent)
        }
        FreeConvention::MuJoCo => (linear, AngularFrame::Child),
    };
    FreeState {
        position: state.position + origin_velocity * hh,
        rotation: integrate_rotation(&state.rotation, &angular, h, frame),
        angular,
        linear,
    }
}

/// Adjoint of [`integrate_free`]: given the cotangent of the next state, returns the cotangent of
/// the state and of (ω̇, v̇) (the step is linear in v̇, so v̇ itself is not needed). For the spatial twist, p' = p + (v' + ω'×p)h adds h·(p̄'×ω') to p̄
/// and h·(p×p̄') to ω̄'.
pub fn integrate_free_vjp(
    state: &FreeState<f64>,
    angular_acc: &Vector3<f64>,
    h: f64,
    convention: FreeConvention,
    next_bar: &FreeState<f64>,
) -> (FreeState<f64>, Vector3<f64>, Vector3<f64>) {
    let angular = state.angular + angular_acc * h;
    let p_bar_next = next_bar.position;
    let mut position_bar = p_bar_next;
    let mut angular_bar = next_bar.angular;
    let frame = match convention {
        FreeConvention::SpatialTwist => {
            position_bar += p_bar_next.cross(&angular) * h;
            angular_bar += state.position.cross(&p_bar_next) * h;
            AngularFrame::Parent
        }
        FreeConvention::MuJoCo => AngularFrame::Child,
    };
    let linear_bar = next_bar.linear + p_bar_next * h;
    let (rotation_bar, w_bar) =
        integrate_rotation_vjp(&state.rotation, &angular, h, frame, &next_bar.rotation);
    angular_bar += w_bar;
    let bar = FreeState {
        position: position_bar,
        rotation: rotation_bar,
        angular: angular_bar,
        linear: linear_bar,
    };
    (bar, angular_bar * h, linear_bar * h)
}

/// The (angular, linear) offsets of a free joint's velocity coordinates within its six dofs.
fn free_velocity_offsets(convention: FreeConvention) -> (usize, usize) {
    match convention {
        FreeConvention::SpatialTwist => (0, 3),
        FreeConvention::MuJoCo => (3, 0),
    }
}

fn vector_at<T: Real>(x: &[T], start: usize) -> Vector3<T> {
    Vector3::new(x[start], x[start + 1], x[start + 2])
}

fn write_vector<T: Real>(x: &mut [T], start: usize, v: &Vector3<T>) {
    x[start..start + 3].copy_from_slice(v.as_slice());
}

fn write_quaternion<T: Real>(x: &mut [T], start: usize, r: &Quaternion<T>) {
    x[start..start + 4].copy_from_slice(&[r.w, r.i, r.j, r.k]);
}

fn free_state_at<T: Real>(
    q: &[T],
    qd: &[T],
    qs: usize,
    vs: usize,
    convention: FreeConvention,
) -> FreeState<T> {
    let (a, l) = free_velocity_offsets(convention);
    FreeState {
        position: vector_at(q, qs),
        rotation: quaternion_at(q, qs + 3),
        angular: vector_at(qd, vs + a),
        linear: vector_at(qd, vs + l),
    }
}

fn write_free_state<T: Real>(
    q: &mut [T],
    qd: &mut [T],
    qs: usize,
    vs: usize,
    convention: FreeConvention,
    state: &FreeState<T>,
) {
    let (a, l) = free_velocity_offsets(convention);
    write_vector(q, qs, &state.position);
    write_quaternion(q, qs + 3, &state.rotation);
    write_vector(qd, vs + a, &state.angular);
    write_vector(qd, vs + l, &state.linear);
}

/// One semi-implicit Euler step of every joint of `model`: (q, q̇, q̈) ↦ (q', q̇'), with q of
/// length nq, q̇ and q̈ of length nv, in the layouts of `conventions` (ball: ω; free: position,
/// quaternion (w, x, y, z) in q and the [`FreeConvention`] layout in q̇). Fixed joints have no
/// coordinates.
pub fn integrate_joints<T: Real>(
    model: &Model,
    q: &[T],
    qd: &[T],
    qdd: &[T],
    h: f64,
    conventions: IntegratorConventions,
) -> (Vec<T>, Vec<T>) {
    assert_eq!(
        (q.len(), qd.len(), qdd.len()),
        (model.nq, model.nv, model.nv),
        "integrate_joints: sizes"
    );
    let (mut q_next, mut qd_next) = (q.to_vec(), qd.to_vec());
    for link in &model.links {
        let (qs, vs) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Revolute | JointType::Prismatic => {
                (q_next[qs], qd_next[vs]) = integrate_scalar(q[qs], qd[vs], qdd[vs], h);
            }
            JointType::Ball => {
                let (r, w) = integrate_ball(
                    &quaternion_at(q, qs),
                    &vector_at(qd, vs),
                    &vector_at(qdd, vs),
                    h,
                    conventions.ball,
                );
                write_quaternion(&mut q_next, qs, &r);
                write_vector(&mut qd_next, vs, &w);
            }
            JointType::Free => {
                let conv = conventions.free;
                let (a, l) = free_velocity_offsets(conv);
                let state = free_state_at(q, qd, qs, vs, conv);
                let next = integrate_free(
                    &state,
                    &vector_at(qdd, vs + a),
                    &vector_at(qdd, vs + l),
                    h,
                    conv,
                );
                write_free_state(&mut q_next, &mut qd_next, qs, vs, conv, &next);
            }
            JointType::Fixed => {}
        }
    }
    (q_next, qd_next)
}

/// Adjoint of [`integrate_joints`]: given (q̄', q̇̄'), returns (q̄, q̇̄, q̈̄).
#[allow(clippy::too_many_arguments)]
pub fn integrate_joints_vjp(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    h: f64,
    conventions: IntegratorConventions,
    q_next_bar: &[f64],
    qd_next_bar: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut q_bar, mut qd_bar, mut qdd_bar) =
        (vec![0.0; model.nq], vec![0.0; model.nv], vec![0.0; model.nv]);
    for link in &model.links {
        let (qs, vs) = (link.joint.q_start, link.joint.v_start);
        match link.joint.kind {
            JointType::Revolute | JointType::Prismatic => {
                (q_bar[qs], qd_bar[vs], qdd_bar[vs]) =
                    integrate_scalar_vjp(h, q_next_bar[qs], qd_next_bar[vs]);
            }
            JointType::Ball => {
                let (rb, wb, ab) = integrate_ball_vjp(
                    &quaternion_at(q, qs),
                    &vector_at(qd, vs),
                    &vector_at(qdd, vs),
                    h,
                    conventions.ball,
                    &quaternion_at(q_next_bar, qs),
                    &vector_at(qd_next_bar, vs),
                );
                write_quaternion(&mut q_bar, qs, &rb);
                write_vector(&mut qd_bar, vs, &wb);
                write_vector(&mut qdd_bar, vs, &ab);
            }
            JointType::Free => {
                let conv = conventions.free;
                let (a, l) = free_velocity_offsets(conv);
                let state = free_state_at(q, qd, qs, vs, conv);
                let next_bar = free_state_at(q_next_bar, qd_next_bar, qs, vs, conv);
                let (bar, ab, lb) =
                    integrate_free_vjp(&state, &vector_at(qdd, vs + a), h, conv, &next_bar);
                write_free_state(&mut q_bar, &mut qd_bar, qs, vs, conv, &bar);
                write_vector(&mut qdd_bar, vs + a, &ab);
                write_vector(&mut qdd_bar, vs + l, &lb);
            }
            JointType::Fixed => {}
        }
    }
    (q_bar, qd_bar, qdd_bar)
}

/// [`integrate_ball`] flattened for the gradient oracles: x = (r (w, x, y, z), ω, ω̇) ↦ (r', ω').
pub struct BallStepCheck {
    /// The step (s).
    pub h: f64,
    /// The frame of ω.
    pub frame: AngularFrame,
}

impl shac_oracles::GenericFunction for BallStepCheck {
    fn input_dim(&self) -> usize {
        10
    }
    fn output_dim(&self) -> usize {
        7
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (r, w) = integrate_ball(
            &quaternion_at(x, 0),
            &vector_at(x, 4),
            &vector_at(x, 7),
            self.h,
            self.frame,
        );
        vec![r.w, r.i, r.j, r.k, w.x, w.y, w.z]
    }
}

impl BallStepCheck {
    /// The adjoint in the flattened layout, from [`integrate_ball_vjp`].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (rb, wb, ab) = integrate_ball_vjp(
            &quaternion_at(x, 0),
            &vector_at(x, 4),
            &vector_at(x, 7),
            self.h,
            self.frame,
            &quaternion_at(ybar, 0),
            &vector_at(ybar, 4),
        );
        let mut out = vec![rb.w, rb.i, rb.j, rb.k];
        out.extend(wb.iter().chain(ab.iter()));
        out
    }
}

/// The `shac check` entries of this module: one ball-joint step in each frame convention.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
    fn run(
        frame: AngularFrame,
        rng: &mut rand_chacha::ChaCha8Rng,
        opts: &shac_oracles::check::DotOptions,
    ) -> Result<shac_oracles::check::DotProductReport, shac_oracles::check::CheckFailure> {
        let f = BallStepCheck { h: 1.0 / 240.0, frame };
        let x = standard_normal_vec(rng, 10);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
    }
    vec![
        shac_oracles::NamedCheck {
            name: "sim::integrate: ball-joint semi-implicit Euler step, ω in the parent frame",
            run: |rng, opts| run(AngularFrame::Parent, rng, opts),
        },
        shac_oracles::NamedCheck {
            name: "sim::integrate: ball-joint semi-implicit Euler step, ω in the child frame",
            run: |rng, opts| run(AngularFrame::Child, rng, opts),
        },
    ]
}
