//! The muscle-actuated humanoid ("Humanoid MTU" in Xu et al. 2022's experiments; DiffRL's
//! `envs/snu_humanoid.py`): its pure functions, generic over the scalar, with hand-written adjoints.
//!
//! **State** s = (q, q̇) of a MASS model loaded by [`crate::sim::mass_format`]: a free pelvis first
//! (q = p (3), quat (4, w x y z), then the other joints; q̇ = the pelvis's world twist (ω, v),
//! angular first, v the velocity of the body-fixed point at the world origin (`sim::kinematics`),
//! then the other joints' rates).
//!
//! **Adapted to our conventions** (the reference is y-up with a start rotation of π/2 about y;
//! our loader maps MASS to z-up with the character facing +x at the identity, see `sim::mass_format`):
//! - height is p_z, "up" is the z component of R(quat)·e_z, "heading" is R(quat)·e_x, so the
//!   reference's `q·start_rot⁻¹` is our quat itself;
//! - the quaternion is observed in our (w, x, y, z) order (the reference: x, y, z, w);
//! - the target direction is normalise(start_pos + (10000, 0, 0) − p) with its z zeroed.
//!
//! The observation (53 values for the reference's lower body; 11 + (nq − 7) + (nv − 6) + 2 in
//! general):
//!
//! | index | content |
//! |---|---|
//! | 0 | pelvis height p_z (m) |
//! | 1..5 | pelvis quaternion (w, x, y, z) |
//! | 5..8 | pelvis-origin linear velocity v + ω × p (m/s, world) |
//! | 8..11 | ω (rad/s, world) |
//! | 11..11+nq−7 | q[7..] (ball quaternions, hinge angles) |
//! | then nv−6 | 0.1·q̇[6..] |
//! | len−2 | up_z |
//! | len−1 | heading · target_dir |

use nalgebra::{Matrix3, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::action::clip_unit;
use super::lockstep;
use super::task::{StepCotangents, StepVjpJob, Task};
use crate::scalar::{c, Real};
use crate::sim::joint::with_reference_limit_damping_all;
use crate::sim::kinematics::{forward_kinematics, unit_quat_to_rotation, unit_quat_to_rotation_vjp, Kinematics};
use crate::sim::model::Model;
use crate::sim::muscle::{path_length_and_speed, HillMuscle, LinearMuscle, MuscleModel, MuscleParamError};
use crate::sim::state::State;
use crate::sim::step::{Inputs, Simulator, StepConfig, StepError, StepWorkspace, Tape as StepTape};

/// The reference's strength scale `str_scale` = 0.6.
pub const STRENGTH_SCALE: f64 = 0.6;
/// F_max/f0 = `str_scale`² = 0.36: the reference multiplies by `str_scale` twice (once when it
/// writes the activation, once in the muscle strength), which looks unintentional;
/// reproduced here as one explicit constant.
pub const FORCE_SCALE: f64 = STRENGTH_SCALE * STRENGTH_SCALE;
/// Distance of the walking target ahead of the start (m), along +x.
pub const TARGET_DISTANCE: f64 = 10_000.0;
/// Pelvis height below which an episode terminates (m).
pub const TERMINATION_HEIGHT: f64 = 0.46;
/// Episode length (control steps).
pub const EPISODE_LENGTH: usize = 1000;
/// Weight of Σ|α| in the reward.
pub const ACTIVATION_COST: f64 = 0.001;
/// Weight of up_z in the reward.
pub const UP_WEIGHT: f64 = 0.1;
/// The muscles' activation at the start of an episode, when the activation is a state (Hill):
/// α(0), the activation of zero excitation.
pub const START_ACTIVATION: f64 = 0.5;
/// Control step (s).
pub const DT: f64 = 1.0 / 60.0;
/// Scale of the joint rates in the observation.
pub const JOINT_RATE_SCALE: f64 = 0.1;
/// Start pelvis height (m).
pub const START_HEIGHT: f64 = 1.0;
/// Randomisation half-widths: pelvis position (m, per axis), orientation angle (rad, ±7.5°
/// about a random axis), all rates (rad/s or m/s). Joint angles are not randomised.
pub const RANDOM_POSITION: f64 = 0.1;
/// See [`RANDOM_POSITION`].
pub const RANDOM_ANGLE: f64 = std::f64::consts::PI / 24.0;
/// See [`RANDOM_POSITION`].
pub const RANDOM_RATE: f64 = 0.25;

/// α = 0.5·clip(u, −1, 1) + 0.5 ∈ [0, 1] per muscle (`snu_humanoid.py`, `step`). The clip branches on the real
/// part, so f64 and dual numbers agree; its derivative is 1 inside, 0 outside.
pub fn muscle_activations<T: Real>(actions: &[T]) -> Vec<T> {
    let half = c::<T>(0.5);
    actions
        .iter()
        .map(|&u| {
            half * clip_unit(u).0 + half
        })
        .collect()
}

/// Adjoint of [`muscle_activations`]: ū = 0.5·ᾱ inside [−1, 1], 0 outside.
pub fn muscle_activations_vjp(actions: &[f64], activations_bar: &[f64]) -> Vec<f64> {
    actions
        .iter()
        .zip(activations_bar)
        .map(|(&u, &b)| if (-1.0..=1.0).contains(&u) { 0.5 * b } else { 0.0 })
        .collect()
}

/// F_max = [`FORCE_SCALE`]·f0 (N) per muscle of `model`; the tension is α·F_max.
pub fn max_forces(model: &Model) -> Vec<f64> {
    model.muscles.iter().map(|m| FORCE_SCALE * m.f0).collect()
}

/// Length of the observation for a model with `nq` positions and `nv` rates (free root first).
pub fn observation_dim(nq: usize, nv: usize) -> usize {
    11 + (nq - 7) + (nv - 6) + 2
}

/// The unit target direction in the ground plane: normalise((target − p) with z = 0).
fn target_direction<T: Real>(p: &Vector3<T>, target: &Vector3<f64>) -> (Vector3<T>, Vector3<T>) {
    let w = Vector3::new(c::<T>(target.x) - p.x, c::<T>(target.y) - p.y, T::zero());
    (w, w / w.norm())
}

/// The observation (module docs) of s = (q, q̇); `start` is the start pelvis position, the
/// target is start + (10000, 0, 0).
pub fn observation<T: Real>(q: &[T], qd: &[T], start: &Vector3<f64>) -> Vec<T> {
    let p = Vector3::new(q[0], q[1], q[2]);
    let omega = Vector3::new(qd[0], qd[1], qd[2]);
    let v = Vector3::new(qd[3], qd[4], qd[5]);
    let r = unit_quat_to_rotation(&q[3..7]);
    let target = start + Vector3::new(TARGET_DISTANCE, 0.0, 0.0);
    let (_, dir) = target_direction(&p, &target);
    let origin_velocity = v + omega.cross(&p);
    let heading = r[(0, 0)] * dir.x + r[(1, 0)] * dir.y + r[(2, 0)] * dir.z;
    let mut obs = Vec::with_capacity(observation_dim(q.len(), qd.len()));
    obs.push(p.z);
    obs.extend_from_slice(&q[3..7]);
    obs.extend(origin_velocity.iter().copied());
    obs.extend(omega.iter().copied());
    obs.extend_from_slice(&q[7..]);
    obs.extend(qd[6..].iter().map(|&x| x * c::<T>(JOINT_RATE_SCALE)));
    obs.push(r[(2, 2)]);
    obs.push(heading);
    obs
}

/// Adjoint of [`observation`]: given ō, returns (q̄, q̇̄). With u = v + ω × p:
/// v̄ = ū, ω̄ = ō_ω + p × ū, p̄ = ū × ω + (heading part); R̄₂₂ = ō_up, R̄ₖ₀ = ō_h·dₖ,
/// d̄ = ō_h·R e_x, w̄ = (d̄ − d(d·d̄))/|w|, p̄_xy −= w̄_xy; quat through R(q/‖q‖).
pub fn observation_vjp(
    q: &[f64],
    qd: &[f64],
    start: &Vector3<f64>,
    obs_bar: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let (nq, nv) = (q.len(), qd.len());
    let (mut q_bar, mut qd_bar) = (vec![0.0; nq], vec![0.0; nv]);
    let p = Vector3::new(q[0], q[1], q[2]);
    let omega = Vector3::new(qd[0], qd[1], qd[2]);
    let r = unit_quat_to_rotation(&q[3..7]);
    let target = start + Vector3::new(TARGET_DISTANCE, 0.0, 0.0);
    let (w, dir) = target_direction(&p, &target);
    let u_bar = Vector3::new(obs_bar[5], obs_bar[6], obs_bar[7]);
    let omega_bar = Vector3::new(obs_bar[8], obs_bar[9], obs_bar[10]) + p.cross(&u_bar);
    let mut p_bar = u_bar.cross(&omega);
    p_bar.z += obs_bar[0];
    let (up_bar, heading_bar) = (obs_bar[obs_bar.len() - 2], obs_bar[obs_bar.len() - 1]);
    let mut r_bar = Matrix3::zeros();
    r_bar[(2, 2)] = up_bar;
    for k in 0..3 {
        r_bar[(k, 0)] = heading_bar * dir[k];
    }
    let dir_bar = r.column(0) * heading_bar;
    let w_bar = (dir_bar - dir * dir.dot(&dir_bar)) / w.norm();
    p_bar.x -= w_bar.x;
    p_bar.y -= w_bar.y;
    q_bar[..3].copy_from_slice(p_bar.as_slice());
    q_bar[3..7].copy_from_slice(&obs_bar[1..5]);
    unit_quat_to_rotation_vjp(&q[3..7], &r_bar, &mut q_bar[3..7]);
    q_bar[7..].copy_from_slice(&obs_bar[11..11 + nq - 7]);
    qd_bar[..3].copy_from_slice(omega_bar.as_slice());
    qd_bar[3..6].copy_from_slice(u_bar.as_slice());
    let rates = &obs_bar[11 + nq - 7..11 + nq - 7 + nv - 6];
    for (b, &o) in qd_bar[6..].iter_mut().zip(rates) {
        *b = JOINT_RATE_SCALE * o;
    }
    (q_bar, qd_bar)
}

/// r = v_x + 0.1·up_z + heading − 0.001·Σ|αᵢ| from the post-step observation and the
/// activations (`snu_humanoid.py`, `calculateObservations` and the reward). The reference also computes a height term but never adds it; it is
/// absent here.
pub fn reward<T: Real>(obs: &[T], activations: &[T]) -> T {
    let n = obs.len();
    let effort = activations.iter().fold(T::zero(), |acc, &a| acc + a.abs());
    obs[5] + c::<T>(UP_WEIGHT) * obs[n - 2] + obs[n - 1] - c::<T>(ACTIVATION_COST) * effort
}

/// Adjoint of [`reward`]: (ō, ᾱ) for r̄, with d|α|/dα = sign(α), sign(0) = 0 (α ≥ 0 here).
pub fn reward_vjp(obs: &[f64], activations: &[f64], reward_bar: f64) -> (Vec<f64>, Vec<f64>) {
    let n = obs.len();
    let mut obs_bar = vec![0.0; n];
    obs_bar[5] = reward_bar;
    obs_bar[n - 2] = UP_WEIGHT * reward_bar;
    obs_bar[n - 1] = reward_bar;
    let sign = |a: f64| if a > 0.0 { 1.0 } else if a < 0.0 { -1.0 } else { 0.0 };
    let act_bar = activations.iter().map(|&a| -ACTIVATION_COST * sign(a) * reward_bar).collect();
    (obs_bar, act_bar)
}

/// Early termination: the pelvis below [`TERMINATION_HEIGHT`], or any non-finite coordinate
/// (the time-out at [`EPISODE_LENGTH`] is a truncation, handled by the batch).
pub fn terminated(q: &[f64], qd: &[f64]) -> bool {
    q[2] < TERMINATION_HEIGHT || q.iter().chain(qd).any(|x| !x.is_finite())
}

/// The start state (q, q̇) from `qpos0`: the pelvis at (0, 0, [`START_HEIGHT`]) with the
/// identity orientation, the joints at qpos0, q̇ = 0. When `stochastic` (`snu_humanoid.py`, `reset`): the position
/// ±[`RANDOM_POSITION`] per axis, the orientation multiplied on the right by a rotation of angle
/// U(−7.5°, 7.5°) about a normalised axis from U(−½, ½)³, joint angles unchanged, every rate
/// U(−0.25, 0.25) (overwritten, as the reference does).
pub fn initial_state(qpos0: &[f64], nv: usize, rng: &mut ChaCha8Rng, stochastic: bool) -> (Vec<f64>, Vec<f64>) {
    let mut q = qpos0.to_vec();
    q[..7].copy_from_slice(&[0.0, 0.0, START_HEIGHT, 1.0, 0.0, 0.0, 0.0]);
    let mut qd = vec![0.0; nv];
    if stochastic {
        for x in &mut q[..3] {
            *x += rng.random_range(-RANDOM_POSITION..RANDOM_POSITION);
        }
        let axis = loop {
            let a = Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5));
            if a.norm() > 1e-6 {
                break nalgebra::Unit::new_normalize(a);
            }
        };
        let angle = rng.random_range(-RANDOM_ANGLE..RANDOM_ANGLE);
        let turn = nalgebra::UnitQuaternion::from_axis_angle(&axis, angle);
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]))
            * turn;
        q[3..7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
        for x in &mut qd {
            *x = rng.random_range(-RANDOM_RATE..RANDOM_RATE);
        }
    }
    (q, qd)
}

/// The reference's stepping (`snu_humanoid.py`: `sim_substeps`, `MM_caching_frequency`): dt = 1/60 s, 48 substeps (1/2880 s), the mass
/// matrix formed every 8 substeps, ground on.
pub const STEP_CONFIG: StepConfig = StepConfig { dt: DT, substeps: 48, mass_matrix_every: 8, ground: true };

/// Why the muscle humanoid could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SnuError {
    /// The model cannot be simulated (a wrong-length qpos0, an invalid step configuration).
    #[error(transparent)]
    Step(#[from] StepError),
    /// A muscle's MASS parameters do not make a Hill-type muscle.
    #[error(transparent)]
    Muscle(#[from] MuscleParamError),
}

/// The `snu_humanoid` task on a MASS model (free pelvis first): actions are muscle excitations
/// u ∈ [−1, 1] per muscle, mapped to α by [`muscle_activations`]; the muscle model `M` turns α
/// into tension ([`LinearMuscle`] with F_max = 0.36·f0 by default, as the reference; or
/// [`HillMuscle`]). Joints get the reference's always-on limit damping
/// (`joint::with_reference_limit_damping_all`, docs/deviations.md).
pub struct SnuHumanoid<M: MuscleModel = LinearMuscle> {
    sim: Simulator<M>,
    start: Vector3<f64>,
}

impl SnuHumanoid<LinearMuscle> {
    /// The reference's linear muscles, T = α·0.36·f0.
    pub fn new(model: &Model) -> Result<Self, StepError> {
        let muscles = max_forces(model).into_iter().map(|max_force| LinearMuscle { max_force }).collect();
        Self::with_muscles(model, muscles)
    }
}

impl SnuHumanoid<HillMuscle> {
    /// Hill-type muscles from the MASS parameters ([`HillMuscle::from_mass`]) with their path
    /// lengths at qpos0 as reference lengths, f0 scaled by [`FORCE_SCALE`] like the linear model.
    pub fn with_hill(model: &Model) -> Result<Self, SnuError> {
        let mut kin = Kinematics::new(model);
        forward_kinematics(model, &model.qpos0, &mut kin).map_err(StepError::from)?;
        let mut muscles = Vec::with_capacity(model.muscles.len());
        for m in &model.muscles {
            let points: Vec<Vector3<f64>> =
                m.path.iter().map(|v| kin.pose[v.link].transform_point(&v.local)).collect();
            let (length, _) = path_length_and_speed(&points, &vec![Vector3::zeros(); points.len()]);
            let mut hill = HillMuscle::from_mass(m, length)?;
            hill.max_isometric_force *= FORCE_SCALE;
            muscles.push(hill);
        }
        Ok(Self::with_muscles(model, muscles)?)
    }
}

impl<M: MuscleModel + Send + Sync> SnuHumanoid<M> {
    /// The task with one tension model per muscle of `model`.
    pub fn with_muscles(model: &Model, muscles: Vec<M>) -> Result<Self, StepError> {
        let model = with_reference_limit_damping_all(model);
        let sim = Simulator::with_muscles(&model, STEP_CONFIG, muscles)?;
        Ok(SnuHumanoid { sim, start: Vector3::new(0.0, 0.0, START_HEIGHT) })
    }

    /// The simulator (its prepared model and configuration).
    pub fn simulator(&self) -> &Simulator<M> {
        &self.sim
    }

    /// Splits s into (q, q̇, a); a is empty without activation dynamics.
    fn split<'a, T>(&self, state: &'a [T]) -> (&'a [T], &'a [T], &'a [T]) {
        let (nq, nv) = (self.sim.model().nq, self.sim.model().nv);
        (&state[..nq], &state[nq..nq + nv], &state[nq + nv..])
    }

    /// How many activations the state carries: one per muscle with activation dynamics, else 0.
    fn activation_states(&self) -> usize {
        if M::ACTIVATION_STATE {
            self.sim.model().muscles.len()
        } else {
            0
        }
    }

    /// The control step's start (q, q̇) and its muscle activations: α(u) ([`muscle_activations`])
    /// without activation dynamics; with them, a' = `next_activation`(α(u), a, DT) per muscle,
    /// integrated once per control step and held over its substeps.
    fn step_inputs<T: Real>(&self, state: &[T], action: &[T]) -> (State<T>, Inputs<T>) {
        let (q, qd, last) = self.split(state);
        let excitations = muscle_activations(action);
        let activations = if M::ACTIVATION_STATE {
            self.sim.muscles().iter().zip(excitations.iter().zip(last)).map(|(m, (&u, &a))| m.next_activation(u, a, DT)).collect()
        } else {
            excitations
        };
        (State { q: q.to_vec(), qd: qd.to_vec() }, Inputs { ctrl: Vec::new(), activations })
    }

    /// s' = (q', q̇') and, with activation dynamics, the activations the step ran with.
    fn next_state<T: Real>(&self, next: &State<T>, inputs: &Inputs<T>) -> Vec<T> {
        let activations: &[T] = if M::ACTIVATION_STATE { &inputs.activations } else { &[] };
        [next.q.as_slice(), &next.qd, activations].concat()
    }

    /// The first half of [`Task::step_vjp_taped`], up to the control step: reward → (ō, ᾱ),
    /// observation → (q̄', q̇̄') added to s̄'. Returns (q̄', q̇̄') and ᾱ so far.
    fn vjp_to_step(&self, job: &StepVjpJob<'_, <Self as Task>::Tape>, next: &State<f64>) -> (State<f64>, Vec<f64>) {
        let excitations = muscle_activations(job.action);
        let obs = observation(&next.q, &next.qd, &self.start);
        let (obs_from_reward, act_bar) = reward_vjp(&obs, &excitations, job.reward_bar);
        let obs_total: Vec<f64> = job.obs_bar.iter().zip(&obs_from_reward).map(|(a, b)| a + b).collect();
        let (mut q_bar, mut qd_bar) = observation_vjp(&next.q, &next.qd, &self.start, &obs_total);
        let (nq_bar, nqd_bar, _) = self.split(job.next_state_bar);
        q_bar.iter_mut().zip(nq_bar).for_each(|(a, b)| *a += b);
        qd_bar.iter_mut().zip(nqd_bar).for_each(|(a, b)| *a += b);
        (State { q: q_bar, qd: qd_bar }, act_bar)
    }

    /// The second half of [`Task::step_vjp_taped`], after the control step's VJP gave (s̄, ā'):
    /// the activation dynamics → (ᾱ, ā), then the excitation map.
    fn vjp_from_step(&self, job: &StepVjpJob<'_, <Self as Task>::Tape>, state_bar: State<f64>, mut inputs_bar: Inputs<f64>, mut act_bar: Vec<f64>) -> StepCotangents {
        let excitations = muscle_activations(job.action);
        let (_, _, na_bar) = self.split(job.next_state_bar);
        // ā' of the activations the step ran with: from the step, and from the next state.
        inputs_bar.activations.iter_mut().zip(na_bar).for_each(|(a, b)| *a += b);
        let (_, _, activations) = self.split(job.state);
        let mut activations_bar = vec![0.0; activations.len()];
        for (m, muscle) in self.sim.muscles().iter().enumerate() {
            let last = activations.get(m).copied().unwrap_or(0.0);
            let (u_bar, a_bar) = muscle.next_activation_vjp(excitations[m], last, DT, inputs_bar.activations[m]);
            act_bar[m] += u_bar;
            if let Some(slot) = activations_bar.get_mut(m) {
                *slot = a_bar;
            }
        }
        StepCotangents {
            state: [state_bar.q, state_bar.qd, activations_bar].concat(),
            action: muscle_activations_vjp(job.action, &act_bar),
        }
    }
}

impl<M: MuscleModel + Send + Sync> Task for SnuHumanoid<M> {
    fn name(&self) -> &'static str {
        super::registry::TaskKind::SnuHumanoid.name()
    }
    /// (q, q̇), and with activation dynamics ([`MuscleModel::ACTIVATION_STATE`], Hill) the
    /// muscles' activations a.
    fn state_dim(&self) -> usize {
        self.sim.model().nq + self.sim.model().nv + self.activation_states()
    }
    fn obs_dim(&self) -> usize {
        observation_dim(self.sim.model().nq, self.sim.model().nv)
    }
    fn act_dim(&self) -> usize {
        self.sim.model().muscles.len()
    }
    fn episode_length(&self) -> usize {
        EPISODE_LENGTH
    }
    /// [`initial_state`], and the activations at [`START_ACTIVATION`] (when they are a state).
    fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64> {
        let model = self.sim.model();
        let (q, qd) = initial_state(&model.qpos0, model.nv, rng, stochastic);
        [q, qd, vec![START_ACTIVATION; self.activation_states()]].concat()
    }
    /// One control step; a failed step (non-SPD H, non-finite state) gives a NaN state, which
    /// [`terminated`] and the batch's explosion check catch.
    fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T> {
        let (start, inputs) = self.step_inputs(state, action);
        let mut work = StepWorkspace::new(self.sim.model());
        match self.sim.control_step(&start, &inputs, &mut work) {
            Ok(next) => self.next_state(&next, &inputs),
            Err(_) => vec![c::<T>(f64::NAN); state.len()],
        }
    }
    fn observation<T: Real>(&self, state: &[T]) -> Vec<T> {
        let (q, qd, _) = self.split(state);
        observation(q, qd, &self.start)
    }
    /// The reference's reward, with Σ|α| on the excitation map α(u).
    fn reward<T: Real>(&self, next_state: &[T], action: &[T]) -> T {
        reward(&self.observation(next_state), &muscle_activations(action))
    }
    fn terminated(&self, next_state: &[f64]) -> bool {
        let (q, qd, _) = self.split(next_state);
        terminated(q, qd)
    }
    /// The control step's end state and substep-start states; None if the step failed.
    type Tape = Option<(State<f64>, StepTape)>;

    fn dynamics_taped(&self, state: &[f64], action: &[f64]) -> (Vec<f64>, Self::Tape) {
        let mut tape = None;
        let next = self.dynamics_taped_into(state, action, &mut tape);
        (next, tape)
    }

    fn dynamics_taped_into(&self, state: &[f64], action: &[f64], tape: &mut Self::Tape) -> Vec<f64> {
        self.dynamics_taped_into_lanes(&[state], &[action], &mut [tape]).remove(0)
    }

    /// The environments' control steps in lockstep, one per SIMD lane
    /// ([`Simulator::control_steps_taped_into`]).
    fn dynamics_taped_into_lanes(&self, states: &[&[f64]], actions: &[&[f64]], tapes: &mut [&mut Self::Tape]) -> Vec<Vec<f64>> {
        let starts: Vec<_> = states.iter().zip(actions).map(|(s, a)| self.step_inputs(s, a)).map(|(s, u)| (s, u, ())).collect();
        lockstep::dynamics(&self.sim, &starts, tapes, self.state_dim(), |next, (_, inputs, ())| self.next_state(next, inputs))
    }

    /// Reverse of one step: reward → (ō, ᾱ), observation → (q̄', q̇̄') added to s̄', the control
    /// step's VJP → (s̄, ā'), the activation dynamics → (ᾱ, ā), then the excitation map. None
    /// for a failed step.
    fn step_vjp_taped(
        &self,
        tape: &Self::Tape,
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> Option<StepCotangents> {
        self.step_vjp_taped_lanes(&[StepVjpJob { tape, state, action, next_state_bar, obs_bar, reward_bar }]).remove(0)
    }

    /// The environments' reverse steps, the control steps' VJPs in lockstep
    /// ([`Simulator::control_steps_vjp`]).
    fn step_vjp_taped_lanes(&self, jobs: &[StepVjpJob<'_, Self::Tape>]) -> Vec<Option<StepCotangents>> {
        lockstep::vjp(&self.sim, jobs, |j, next, _| self.vjp_to_step(j, next), |j, (state_bar, inputs_bar), act_bar| self.vjp_from_step(j, state_bar, inputs_bar, act_bar))
    }
}
