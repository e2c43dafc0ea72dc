//! Start states and their randomisation (the `reset` of DiffRL's `envs/ant.py`, `hopper.py`,
//! `cheetah.py` and `humanoid.py`). U denotes a fresh U[0, 1) draw; "±b" means b·2(U − ½).

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::{Locomotion, StateDims};

/// Ant's nominal hinge angles (rad), in joint order hip_1, ankle_1, …, hip_4, ankle_4.
pub const ANT_JOINTS: [f64; 8] = [0.0, 1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0];
/// Nominal torso heights (m): Ant 0.75, Humanoid 1.35.
pub const ANT_HEIGHT: f64 = 0.75;
/// See [`ANT_HEIGHT`].
pub const HUMANOID_HEIGHT: f64 = 1.35;
/// Cheetah's nominal root slide z (m): the torso about 0.8 m up.
pub const CHEETAH_Z: f64 = -0.2;

/// b·(2U − 1): uniform on [−b, b).
fn sym(rng: &mut ChaCha8Rng, b: f64) -> f64 {
    2.0 * b * (rng.random::<f64>() - 0.5)
}

impl Locomotion {
    /// The nominal start (q, q̇ = 0).
    pub fn nominal_state(self) -> (Vec<f64>, Vec<f64>) {
        let StateDims { nq, nv, .. } = self.dims();
        let mut q = vec![0.0; nq];
        match self {
            Locomotion::Hopper => {}
            Locomotion::Cheetah => q[1] = CHEETAH_Z,
            Locomotion::Ant | Locomotion::Humanoid => {
                q[2] = if self == Locomotion::Ant { ANT_HEIGHT } else { HUMANOID_HEIGHT };
                q[3] = 1.0;
                if self == Locomotion::Ant {
                    q[7..].copy_from_slice(&ANT_JOINTS);
                }
            }
        }
        (q, vec![0.0; nv])
    }

    /// A start state: the nominal one, randomised when `stochastic`:
    /// - Hopper: x, z ±0.05 m, pitch ±0.05 rad, hinges ±0.05 rad, q̇ ±0.05;
    /// - Cheetah: x, z ±0.1 m, pitch and hinges ±0.1 rad, q̇ ±0.25;
    /// - Ant, Humanoid: position ±0.1 m per axis; orientation q ⊗ rot(axis, U(−π/24, π/24)) with
    ///   axis = normalise(U³ − ½) (in the torso frame, as the reference right-multiplies);
    ///   hinges ±0.2 rad; all of q̇ set to ±0.25 (world twist, uniform per coordinate: the
    ///   reference's distribution, as the y-up/z-up change of axes only permutes and flips them).
    pub fn start_state(self, rng: &mut ChaCha8Rng, stochastic: bool) -> (Vec<f64>, Vec<f64>) {
        let (mut q, mut qd) = self.nominal_state();
        if !stochastic {
            return (q, qd);
        }
        match self {
            Locomotion::Hopper | Locomotion::Cheetah => {
                let b = if self == Locomotion::Hopper { [0.05, 0.05, 0.05] } else { [0.1, 0.1, 0.25] };
                for v in &mut q[..2] {
                    *v += sym(rng, b[0]);
                }
                for v in &mut q[2..] {
                    *v += sym(rng, b[1]);
                }
                for v in &mut qd {
                    *v += sym(rng, b[2]);
                }
            }
            Locomotion::Ant | Locomotion::Humanoid => {
                for v in &mut q[..3] {
                    *v += sym(rng, 0.1);
                }
                let axis = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
                let angle = sym(rng, std::f64::consts::PI / 24.0);
                let start = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]));
                let turned = start * UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle);
                let w = turned.quaternion();
                q[3..7].copy_from_slice(&[w.w, w.i, w.j, w.k]);
                for v in &mut q[7..] {
                    *v += sym(rng, 0.2);
                }
                for v in &mut qd {
                    *v = sym(rng, 0.25);
                }
            }
        }
        (q, qd)
    }
}
