//! The locomotion tasks Hopper, Cheetah, Ant and Humanoid (DiffRL's `envs/hopper.py`, `cheetah.py`,
//! `ant.py`, `humanoid.py`) in our z-up convention: observation, reward, termination, start
//! distribution and the physics configuration (substeps, mass-matrix caching, contact and joint
//! parameters) of each.
//!
//! - [`terms`]: reward terms shared by several tasks (clipped height, action cost, clip);
//! - [`planar`]: Hopper and Cheetah (planar root), observation and reward with adjoints;
//! - [`torso`]: Ant and Humanoid (free torso), observation and reward with adjoints, and the
//!   derivation of the reference's y-up features in our z-up world;
//! - [`start`]: the start states and their randomisation;
//! - [`check`]: observation + reward as one function for the oracles, and `shac check`'s checks;
//! - [`env`](mod@env): each task as a [`Task`](crate::envs::Task) over the simulator's control step.
//!
//! Observation and reward are functions of (q, q̇, a): q, q̇ after the step, a the clipped action
//! of the step (the reference's `self.actions`, which the observation shows as "previous
//! actions" and the reward penalises). All are generic over [`Real`] with hand-written adjoints.

pub mod check;
pub mod env;
pub mod planar;
pub mod start;
pub mod terms;
pub mod torso;

use crate::envs::registry::TaskKind;
use crate::scalar::Real;
use crate::sim::contact::contact_points;
use crate::sim::joint::with_reference_limit_damping_all;
use crate::sim::mjcf::{BuiltinModel, MjcfError};
use crate::sim::model::{ContactParams, JointType, Model};
use planar::{Planar, Posture};
use terms::ClippedHeight;
use torso::{FreeTorso, HeightReward};

/// Cotangents of (q, q̇, a).
#[derive(Clone, Debug, PartialEq)]
pub struct StateBar {
    /// q̄ (nq).
    pub q: Vec<f64>,
    /// q̄̇ (nv).
    pub qd: Vec<f64>,
    /// ā (act dim).
    pub action: Vec<f64>,
}

impl StateBar {
    /// Zero cotangents of the given lengths.
    pub fn zeros(nq: usize, nv: usize, na: usize) -> Self {
        StateBar { q: vec![0.0; nq], qd: vec![0.0; nv], action: vec![0.0; na] }
    }
}

/// The lengths of the parts of a locomotion state s = [q, q̇, a].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateDims {
    /// nq, the configuration's length.
    pub nq: usize,
    /// nv, the velocity's length.
    pub nv: usize,
    /// The action's length (one per actuator).
    pub act: usize,
}

impl StateDims {
    /// nq + nv + act, the state's length.
    pub fn state(self) -> usize {
        self.nq + self.nv + self.act
    }

    /// Splits s (or its cotangent) into (q, q̇, a).
    pub fn split<T>(self, s: &[T]) -> (&[T], &[T], &[T]) {
        let (q, rest) = s.split_at(self.nq);
        let (qd, a) = rest.split_at(self.nv);
        (q, qd, a)
    }
}

/// One of the four locomotion tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Locomotion {
    /// `envs/hopper.py`.
    Hopper,
    /// `envs/cheetah.py`.
    Cheetah,
    /// `envs/ant.py`.
    Ant,
    /// `envs/humanoid.py`.
    Humanoid,
}

/// How observation and reward are built: planar root or free torso.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Features {
    /// Hopper, Cheetah.
    Planar(Planar),
    /// Ant, Humanoid.
    FreeTorso(FreeTorso),
}

/// The simulation parameters of a task (each task file's `sim_substeps`, `MM_caching_frequency`
/// and its model-building code).
#[derive(Clone, Copy, Debug)]
pub struct Physics {
    /// Substeps per control step of 1/60 s.
    pub substeps: usize,
    /// The mass matrix is rebuilt on substeps i with i % mm_caching == 0 (i counted within a
    /// control step).
    pub mm_caching: usize,
    /// Ground contact (ke N/m, kd N·s/m², kf N·s/m, μ).
    pub contact: ContactParams,
    /// Joint-limit stiffness (N·m/rad or N/m), on every hinge and slide.
    pub limit_ke: f64,
    /// Joint-limit damping, applied at every instant as the reference does (dflex's `jcalc_tau`;
    /// docs/deviations.md).
    pub limit_kd: f64,
}

/// Control step (s), every task (`sim_dt` = 1/60).
pub const DT: f64 = 1.0 / 60.0;
/// Episode length (control steps) of every locomotion task: a time-out, i.e. truncation.
pub const EPISODE_LENGTH: usize = 1000;
/// limit_ke, limit_kd of every locomotion task (the task files pass them to every joint).
const LIMIT_KE: f64 = 1e3;
const LIMIT_KD: f64 = 1e1;

impl Locomotion {
    /// Every task.
    pub const ALL: [Locomotion; 4] = [Locomotion::Hopper, Locomotion::Cheetah, Locomotion::Ant, Locomotion::Humanoid];

    /// The name on the command line ([`crate::envs::registry::TASKS`]).
    pub fn name(self) -> &'static str {
        TaskKind::Locomotion(self).name()
    }

    /// Our model file (z-up; the motor gears are the task's action strengths in the task files).
    pub fn builtin(self) -> BuiltinModel {
        match self {
            Locomotion::Hopper => BuiltinModel::Hopper,
            Locomotion::Cheetah => BuiltinModel::HalfCheetah,
            Locomotion::Ant => BuiltinModel::Ant,
            Locomotion::Humanoid => BuiltinModel::Humanoid,
        }
    }

    /// Substeps, caching, contact and limit parameters, as the task files set them.
    pub fn physics(self) -> Physics {
        let (substeps, [ke, kd, kf, mu]) = match self {
            Locomotion::Hopper => (16, [2e4, 1e3, 1e3, 0.9]),
            Locomotion::Cheetah => (16, [2e4, 1e3, 1e3, 1.0]),
            Locomotion::Ant => (16, [4e4, 1e4, 3e3, 0.75]),
            Locomotion::Humanoid => (48, [2e4, 5e3, 1e3, 0.75]),
        };
        Physics {
            substeps,
            // One rebuild per control step in all four (MM_caching_frequency = sim_substeps).
            mm_caching: substeps,
            contact: ContactParams { ke, kd, kf, mu },
            limit_ke: LIMIT_KE,
            limit_kd: LIMIT_KD,
        }
    }

    /// The model as the task simulates it: our file, with the ground on (contact points from
    /// the shapes, as dflex's `Model.collide` places them, and the task's contact parameters) and the limit parameters on every
    /// hinge and slide, limit damping applied at every instant (`jcalc_tau`). Stiffness, damping and
    /// armature come from the file, which carries the task's values.
    pub fn model(self) -> Result<Model, MjcfError> {
        let physics = self.physics();
        let mut model = self.builtin().load()?;
        for link in &mut model.links {
            if matches!(link.joint.kind, JointType::Revolute | JointType::Prismatic) {
                link.joint.limit_ke = physics.limit_ke;
                link.joint.limit_kd = physics.limit_kd;
            }
        }
        model.contacts = contact_points(&model.links);
        model.contact = physics.contact;
        Ok(with_reference_limit_damping_all(&model))
    }

    /// Observation and reward parameters.
    pub fn features(self) -> Features {
        match self {
            Locomotion::Hopper => Features::Planar(Planar {
                dofs: 6,
                posture: Some(Posture {
                    height: ClippedHeight { offset: -0.45 + 0.15, cap: 0.3, slope: 1.0 },
                    angle_scale: std::f64::consts::PI / 6.0,
                }),
                action_cost: 0.1,
            }),
            Locomotion::Cheetah => Features::Planar(Planar { dofs: 9, posture: None, action_cost: 0.1 }),
            Locomotion::Ant => Features::FreeTorso(FreeTorso {
                hinges: 8,
                target_x: 10000.0,
                height: HeightReward::Linear { offset: ANT_TERMINATION_HEIGHT },
                action_cost: 0.0,
            }),
            Locomotion::Humanoid => Features::FreeTorso(FreeTorso {
                hinges: 21,
                target_x: 200.0,
                height: HeightReward::Clipped(ClippedHeight { offset: 0.74 + 0.1, cap: 0.1, slope: 10.0 }),
                action_cost: 0.002,
            }),
        }
    }

    /// The lengths of q, q̇ and a.
    pub fn dims(self) -> StateDims {
        let (nq, nv, act) = match self {
            Locomotion::Hopper => (6, 6, 3),
            Locomotion::Cheetah => (9, 9, 6),
            Locomotion::Ant => (15, 14, 8),
            Locomotion::Humanoid => (28, 27, 21),
        };
        StateDims { nq, nv, act }
    }

    /// Observation length (Hopper 11, Cheetah 17, Ant 37, Humanoid 76).
    pub fn obs_dim(self) -> usize {
        match self.features() {
            Features::Planar(p) => p.obs_dim(),
            Features::FreeTorso(t) => t.obs_dim(),
        }
    }

    /// The observation after a step, from q, q̇ and the step's clipped action.
    pub fn observation<T: Real>(self, q: &[T], qd: &[T], action: &[T]) -> Vec<T> {
        match self.features() {
            Features::Planar(p) => p.observation(q, qd),
            Features::FreeTorso(t) => t.observation(q, qd, action),
        }
    }

    /// Adjoint of [`Locomotion::observation`]: (∂o/∂(q, q̇, a))ᵀ ō.
    pub fn observation_vjp(self, q: &[f64], qd: &[f64], action: &[f64], obs_bar: &[f64]) -> StateBar {
        let mut bar = StateBar::zeros(q.len(), qd.len(), action.len());
        match self.features() {
            Features::Planar(p) => p.observation_vjp(obs_bar, &mut bar),
            Features::FreeTorso(t) => t.observation_vjp(q, qd, obs_bar, &mut bar),
        }
        bar
    }

    /// The reward of a step, from the post-step q, q̇ and the step's clipped action.
    pub fn reward<T: Real>(self, q: &[T], qd: &[T], action: &[T]) -> T {
        match self.features() {
            Features::Planar(p) => p.reward(q, qd, action),
            Features::FreeTorso(t) => t.reward(q, qd, action),
        }
    }

    /// Adjoint of [`Locomotion::reward`]: r̄·∇r.
    pub fn reward_vjp(self, q: &[f64], qd: &[f64], action: &[f64], reward_bar: f64) -> StateBar {
        let mut bar = StateBar::zeros(q.len(), qd.len(), action.len());
        match self.features() {
            Features::Planar(p) => p.reward_vjp(q, action, reward_bar, &mut bar),
            Features::FreeTorso(t) => t.reward_vjp(q, qd, action, reward_bar, &mut bar),
        }
        bar
    }

    /// Early termination (a failure, not the time-out): Hopper root z < −0.45 m, Ant torso
    /// height < 0.27 m, Humanoid < 0.74 m; Cheetah never (each task's
    /// `calculateReward` sets `reset_buf`). Non-finite states are the
    /// batch's explosion check.
    pub fn terminated(self, q: &[f64]) -> bool {
        match self {
            Locomotion::Hopper => q[1] < HOPPER_TERMINATION_HEIGHT,
            Locomotion::Cheetah => false,
            Locomotion::Ant => q[2] < ANT_TERMINATION_HEIGHT,
            Locomotion::Humanoid => q[2] < HUMANOID_TERMINATION_HEIGHT,
        }
    }
}

/// Hopper's termination height of the root slide z (m; the torso at about 0.8 m).
pub const HOPPER_TERMINATION_HEIGHT: f64 = -0.45;
/// Ant's termination height (m).
pub const ANT_TERMINATION_HEIGHT: f64 = 0.27;
/// Humanoid's termination height (m).
pub const HUMANOID_TERMINATION_HEIGHT: f64 = 0.74;
