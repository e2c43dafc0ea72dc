//! Each locomotion task as a [`Task`]: the simulator's control step plus the task's
//! observation, reward, termination and start distribution.
//!
//! State s = [q (nq), q̇ (nv), a (act dim)]: the configuration, its velocity and the clipped
//! action of the step that reached it (zero after a reset, as the reference zeroes the stored
//! actions of reset environments). The observation and reward read a from the state, so
//! [`Task::reward`] ignores its action argument: the reward of a step is r(s′).
//!
//! One step: a_c = clip(a, −1, 1); (q′, q̇′) = the simulator's control step with actuator input
//! u = a_c (the motor gear is the task's action strength); s′ = [q′, q̇′, a_c].
//!
//! A control step whose dynamics fail (non-finite state, a mass matrix that is not positive
//! definite) yields a NaN state: the batch then flags the environment invalid, zeroes its reward
//! and resets it, as the reference does for Humanoid (DiffRL's `humanoid.py` resets
//! environments whose state is NaN or exploded); its reverse reports the failure, and the
//! sweep passes zero cotangents ([`StepCotangents::zeros`]).

use rand_chacha::ChaCha8Rng;

use super::terms::clip_unit;
use super::{Locomotion, StateDims, DT, EPISODE_LENGTH};
use crate::envs::lockstep;
use crate::envs::task::{StepCotangents, StepVjpJob, Task};
use crate::scalar::{c, Real};
use crate::sim::mjcf::MjcfError;
use crate::sim::state::State;
use crate::sim::step::{Inputs, Simulator, StepConfig, StepError, StepWorkspace, Tape as StepTape};

/// A locomotion task ready to step.
#[derive(Clone, Debug)]
pub struct LocomotionEnv {
    task: Locomotion,
    sim: Simulator,
    dims: StateDims,
}

/// Why a locomotion task could not be built.
#[derive(Debug, thiserror::Error)]
pub enum LocomotionError {
    /// The model file did not load.
    #[error(transparent)]
    Model(#[from] MjcfError),
    /// The step configuration is invalid.
    #[error(transparent)]
    Step(#[from] StepError),
}

impl LocomotionEnv {
    /// The task exactly as the reference runs it (substeps, mass-matrix caching, contact: see
    /// [`Locomotion::physics`]).
    pub fn new(task: Locomotion) -> Result<Self, LocomotionError> {
        Self::with_substeps(task, task.physics().substeps)
    }

    /// The task with `substeps` substeps of DT/substeps and the mass matrix formed once per
    /// control step (as every locomotion task does); for cheap property tests.
    pub fn with_substeps(task: Locomotion, substeps: usize) -> Result<Self, LocomotionError> {
        let config = StepConfig { dt: DT, substeps, mass_matrix_every: substeps, ground: true };
        let sim = Simulator::new(&task.model()?, config)?;
        Ok(LocomotionEnv { task, sim, dims: task.dims() })
    }

    /// The task.
    pub fn task(&self) -> Locomotion {
        self.task
    }

    /// The simulator (model with the ground, step configuration).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Splits s into (q, q̇, a).
    fn split<'a, T>(&self, s: &'a [T]) -> (&'a [T], &'a [T], &'a [T]) {
        self.dims.split(s)
    }

    /// The control step's start (q, q̇) from s, and its inputs: the clipped action a_c as the
    /// actuators' controls (also returned, as the next state's stored action).
    fn step_inputs<T: Real>(&self, state: &[T], action: &[T]) -> (State<T>, Inputs<T>, Vec<T>) {
        let (q, qd, _) = self.split(state);
        let (ac, _) = Self::clipped(action);
        let inputs = Inputs { ctrl: ac.clone(), activations: Vec::new() };
        (State { q: q.to_vec(), qd: qd.to_vec() }, inputs, ac)
    }

    /// The reverse of a step down to its control step: s̄′ = s̄′(state output) + (∂o/∂s′)ᵀ ō +
    /// r̄ ∂r/∂s′ at the step's end `next` (stored action `ac`), split into the control step's
    /// (q̄′, q̇̄′) and ā_c.
    fn vjp_to_step(&self, job: &StepVjpJob<'_, <Self as Task>::Tape>, next: &State<f64>, ac: &[f64]) -> (State<f64>, Vec<f64>) {
        let (qb, qdb, ab) = self.split(job.next_state_bar);
        let o = self.task.observation_vjp(&next.q, &next.qd, ac, job.obs_bar);
        let r = self.task.reward_vjp(&next.q, &next.qd, ac, job.reward_bar);
        let sum3 = |a: &[f64], b: &[f64], c: &[f64]| a.iter().zip(b).zip(c).map(|((x, y), z)| x + y + z).collect::<Vec<f64>>();
        (State { q: sum3(qb, &o.q, &r.q), qd: sum3(qdb, &o.qd, &r.qd) }, sum3(ab, &o.action, &r.action))
    }

    /// (a_c, ∂a_c/∂a) elementwise.
    fn clipped<T: Real>(action: &[T]) -> (Vec<T>, Vec<f64>) {
        action.iter().map(|&a| clip_unit(a)).unzip()
    }
}

impl Task for LocomotionEnv {
    fn name(&self) -> &'static str {
        self.task.name()
    }
    fn state_dim(&self) -> usize {
        self.dims.state()
    }
    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }
    fn act_dim(&self) -> usize {
        self.dims.act
    }
    fn episode_length(&self) -> usize {
        EPISODE_LENGTH
    }

    fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64> {
        let (q, qd) = self.task.start_state(rng, stochastic);
        [q, qd, vec![0.0; self.dims.act]].concat()
    }

    fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T> {
        let (start, inputs, ac) = self.step_inputs(state, action);
        let mut work = StepWorkspace::new(self.sim.model());
        match self.sim.control_step(&start, &inputs, &mut work) {
            Ok(next) => [next.q, next.qd, ac].concat(),
            Err(_) => vec![c(f64::NAN); state.len()],
        }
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
        let starts: Vec<_> = states.iter().zip(actions).map(|(s, a)| self.step_inputs(s, a)).collect();
        lockstep::dynamics(&self.sim, &starts, tapes, self.state_dim(), |next, (_, _, ac)| [next.q.as_slice(), &next.qd, ac].concat())
    }

    fn observation<T: Real>(&self, state: &[T]) -> Vec<T> {
        let (q, qd, a) = self.split(state);
        self.task.observation(q, qd, a)
    }

    fn reward<T: Real>(&self, next_state: &[T], _action: &[T]) -> T {
        let (q, qd, a) = self.split(next_state);
        self.task.reward(q, qd, a)
    }

    fn terminated(&self, next_state: &[f64]) -> bool {
        self.task.terminated(self.split(next_state).0)
    }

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
    /// ([`Simulator::control_steps_vjp`]). None for a failed step.
    fn step_vjp_taped_lanes(&self, jobs: &[StepVjpJob<'_, Self::Tape>]) -> Vec<Option<StepCotangents>> {
        lockstep::vjp(&self.sim, jobs, |j, next, tape| self.vjp_to_step(j, next, &tape.inputs.ctrl), |j, (state_bar, inputs_bar), ac_bar| {
            // a_c is both the actuator input and the stored action; the stored previous action
            // in s does not influence the step.
            let (_, dclip) = Self::clipped(j.action);
            let action = ac_bar.iter().zip(&inputs_bar.ctrl).zip(&dclip).map(|((x, y), d)| (x + y) * d).collect();
            StepCotangents { state: [state_bar.q, state_bar.qd, vec![0.0; self.dims.act]].concat(), action }
        })
    }
}
