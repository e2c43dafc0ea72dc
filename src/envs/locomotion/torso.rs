//! Observation and reward of the free-torso tasks, Ant (DiffRL's `envs/ant.py`) and Humanoid
//! (`envs/humanoid.py`), in our z-up convention, with their adjoints.
//!
//! # From the reference's y-up world to ours
//!
//! The reference rotates the z-up model files into a y-up world with C = rot(x, −π/2), which
//! maps our z axis to its y axis and our y axis to its −z axis; its torso quaternion is
//! q_ref = C ⊗ q (start_rot = C, so q = identity at the start). With the reference's
//! `quat_rotate` polynomial, rotate(u, v) = (2w² − 1)·v + 2w·(u_v × v) + 2·u_v·(u_v·v) (u_v the
//! vector part), which commutes with rotating the vector part, rotate(C u C⁻¹, C v) = C·rotate(u, v)
//! for any (even non-unit) u. Hence, for the raw stored torso quaternion q = (w, x, y, z):
//!
//! - **height** y_ref = our z = `q[2]`;
//! - **up_vec** rotate(q_ref ⊗ start_rot⁻¹, e_y)·e_y = rotate(C q C⁻¹, C e_z)·C e_z
//!   = rotate(q, e_z)·e_z = 2w² − 1 + 2z² (the torso z axis' height component);
//! - **heading** rotate(q_ref ⊗ start_rot⁻¹, e_x)·t_ref = rotate(q, e_x)·t, with
//!   rotate(q, e_x) = (2w² − 1 + 2x², 2wz + 2xy, 2xz − 2wy) and t the unit vector from the torso
//!   toward (start x + target, start y) with its z zeroed (the reference zeroes y, then
//!   normalises);
//! - **linear velocity** of the torso origin p: our free joint's q̇ = (ω, v) is the world twist
//!   with v the velocity of the body point at the world origin (`sim::kinematics`), so
//!   ṗ = v + ω × p, the reference's `v − p × ω`, expressed in our world axes; x is the same axis
//!   in both worlds, so the reward's forward velocity v_x is unchanged;
//! - **quaternion** the reference emits C ⊗ q in (x, y, z, w) order; we emit our q in the same
//!   (x, y, z, w) order, the same orientation in our world axes (C ⊗ · is a fixed orthogonal
//!   map of the four numbers, so the information is identical).
//!
//! Observation (length 11 + 2n + 2 + n for n hinges), with q = [p, quat, θ], q̇ = [ω, v, θ̇]:
//! [h, quat (x y z w), ṗ, ω, θ, 0.1·θ̇, up, heading, a_prev].

use nalgebra::Vector3;

use super::terms::{action_cost, action_cost_vjp, ClippedHeight};
use super::StateBar;
use crate::scalar::{c, Real};

/// How the torso height enters the reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HeightReward {
    /// h − offset, unclipped (Ant: offset 0.27 m, the termination height).
    Linear {
        /// Offset (m).
        offset: f64,
    },
    /// The clipped height term (Humanoid).
    Clipped(ClippedHeight),
}

/// The parameters that tell Ant and Humanoid apart in observation and reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeTorso {
    /// Number of hinges n (Ant 8, Humanoid 21).
    pub hinges: usize,
    /// Target distance along x from the start position (m): Ant 10000, Humanoid 200.
    pub target_x: f64,
    /// The height term.
    pub height: HeightReward,
    /// Action cost coefficient (Ant 0, Humanoid 0.002).
    pub action_cost: f64,
}

/// Scale of the joint velocities in the observation (`calculateObservations`).
const JOINT_VELOCITY_SCALE: f64 = 0.1;
/// Weight of up_vec in the reward.
const UP_WEIGHT: f64 = 0.1;

fn vec3<T: Real>(v: &[T]) -> Vector3<T> {
    Vector3::new(v[0], v[1], v[2])
}

/// ṗ = v + ω × p, the velocity of the torso origin p (m/s, world axes), from the free joint's
/// q̇ = (ω, v) (module doc).
pub fn torso_velocity<T: Real>(q: &[T], qd: &[T]) -> Vector3<T> {
    vec3(&qd[3..6]) + vec3(&qd[0..3]).cross(&vec3(&q[0..3]))
}

/// Adjoint of [`torso_velocity`]: ⟨ȳ, ω × p⟩ = ⟨p × ȳ, ω⟩ = ⟨ȳ × ω, p⟩.
fn torso_velocity_vjp(q: &[f64], qd: &[f64], yb: &Vector3<f64>, bar: &mut StateBar) {
    let (p, w) = (vec3(&q[0..3]), vec3(&qd[0..3]));
    let (pb, wb) = (yb.cross(&w), p.cross(yb));
    for k in 0..3 {
        bar.q[k] += pb[k];
        bar.qd[k] += wb[k];
        bar.qd[3 + k] += yb[k];
    }
}

/// up = 2w² − 1 + 2z², the world-z component of the torso's z axis (module doc).
pub fn up_projection<T: Real>(quat: &[T]) -> T {
    let two = c::<T>(2.0);
    two * quat[0] * quat[0] - T::one() + two * quat[3] * quat[3]
}

impl FreeTorso {
    /// Observation length: 11 + 2n + 2 + n.
    pub fn obs_dim(&self) -> usize {
        13 + 3 * self.hinges
    }

    /// heading = rotate(q, e_x)·t, t = normalise(target_x − p_x, −p_y) (module doc).
    pub fn heading<T: Real>(&self, q: &[T]) -> T {
        let (w, x, y, z) = (q[3], q[4], q[5], q[6]);
        let two = c::<T>(2.0);
        let hx = two * w * w - T::one() + two * x * x;
        let hy = two * (w * z + x * y);
        let (dx, dy) = (c::<T>(self.target_x) - q[0], -q[1]);
        let n = (dx * dx + dy * dy).sqrt();
        (hx * dx + hy * dy) / n
    }

    fn heading_vjp(&self, q: &[f64], hb: f64, bar: &mut StateBar) {
        let (w, x, y, z) = (q[3], q[4], q[5], q[6]);
        let hx = 2.0 * w * w - 1.0 + 2.0 * x * x;
        let hy = 2.0 * (w * z + x * y);
        let (dx, dy) = (self.target_x - q[0], -q[1]);
        let n = (dx * dx + dy * dy).sqrt();
        let (ux, uy) = (dx / n, dy / n);
        // ∂/∂(hx, hy) = u; ū = h̄·(hx, hy); d̄ = (ū − u (u·ū))/n; p̄ = −d̄.
        let (hxb, hyb) = (hb * ux, hb * uy);
        let (ubx, uby) = (hb * hx, hb * hy);
        let ud = ux * ubx + uy * uby;
        bar.q[0] -= (ubx - ux * ud) / n;
        bar.q[1] -= (uby - uy * ud) / n;
        bar.q[3] += 4.0 * w * hxb + 2.0 * z * hyb;
        bar.q[4] += 4.0 * x * hxb + 2.0 * y * hyb;
        bar.q[5] += 2.0 * x * hyb;
        bar.q[6] += 2.0 * w * hyb;
    }

    /// The observation (module doc) from q, q̇ and the previous (clipped) action.
    pub fn observation<T: Real>(&self, q: &[T], qd: &[T], prev_action: &[T]) -> Vec<T> {
        let n = self.hinges;
        let mut o = Vec::with_capacity(self.obs_dim());
        o.push(q[2]);
        o.extend_from_slice(&[q[4], q[5], q[6], q[3]]);
        o.extend(torso_velocity(q, qd).iter().copied());
        o.extend_from_slice(&qd[0..3]);
        o.extend_from_slice(&q[7..7 + n]);
        o.extend(qd[6..6 + n].iter().map(|&v| c::<T>(JOINT_VELOCITY_SCALE) * v));
        o.push(up_projection(&q[3..7]));
        o.push(self.heading(q));
        o.extend_from_slice(prev_action);
        o
    }

    /// Adjoint of [`FreeTorso::observation`]: adds (∂o/∂(q, q̇, a))ᵀ ō into `bar`.
    pub fn observation_vjp(&self, q: &[f64], qd: &[f64], ob: &[f64], bar: &mut StateBar) {
        let n = self.hinges;
        bar.q[2] += ob[0];
        for (k, &i) in [4, 5, 6, 3].iter().enumerate() {
            bar.q[i] += ob[1 + k];
        }
        torso_velocity_vjp(q, qd, &vec3(&ob[5..8]), bar);
        for k in 0..3 {
            bar.qd[k] += ob[8 + k];
        }
        for j in 0..n {
            bar.q[7 + j] += ob[11 + j];
            bar.qd[6 + j] += JOINT_VELOCITY_SCALE * ob[11 + n + j];
        }
        let up_b = ob[11 + 2 * n];
        bar.q[3] += 4.0 * q[3] * up_b;
        bar.q[6] += 4.0 * q[6] * up_b;
        self.heading_vjp(q, ob[12 + 2 * n], bar);
        for (b, o) in bar.action.iter_mut().zip(&ob[13 + 2 * n..]) {
            *b += o;
        }
    }

    /// r = ṗ_x + 0.1·up + heading + height term − k‖a‖² (`calculateReward`).
    pub fn reward<T: Real>(&self, q: &[T], qd: &[T], action: &[T]) -> T {
        let height = match self.height {
            HeightReward::Linear { offset } => q[2] - c::<T>(offset),
            HeightReward::Clipped(term) => term.value(q[2]),
        };
        torso_velocity(q, qd).x
            + c::<T>(UP_WEIGHT) * up_projection(&q[3..7])
            + self.heading(q)
            + height
            + action_cost(self.action_cost, action)
    }

    /// Adjoint of [`FreeTorso::reward`]: adds r̄·∇r into `bar`.
    pub fn reward_vjp(&self, q: &[f64], qd: &[f64], action: &[f64], rb: f64, bar: &mut StateBar) {
        torso_velocity_vjp(q, qd, &Vector3::new(rb, 0.0, 0.0), bar);
        bar.q[3] += UP_WEIGHT * 4.0 * q[3] * rb;
        bar.q[6] += UP_WEIGHT * 4.0 * q[6] * rb;
        self.heading_vjp(q, rb, bar);
        bar.q[2] += rb
            * match self.height {
                HeightReward::Linear { .. } => 1.0,
                HeightReward::Clipped(term) => term.derivative(q[2]),
            };
        action_cost_vjp(self.action_cost, action, rb, &mut bar.action);
    }
}
