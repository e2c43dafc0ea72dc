//! One environment as pure functions: the forward step generic over the scalar, and its
//! hand-written adjoint on `f64`.
//!
//! A control step maps the state sₜ and the action aₜ to sₜ₊₁ = f(sₜ, aₜ), the observation
//! oₜ₊₁ = obs(sₜ₊₁) and the reward rₜ = r(sₜ₊₁, aₜ) (computed after the step, as the reference
//! does: DiffRL's `envs/*.py` compute the reward from the stepped state). [`Task::step_vjp`] is the reverse of that whole map.

use rand_chacha::ChaCha8Rng;

use crate::scalar::Real;
pub use crate::sim::step::LANES;

/// The arguments of one environment's [`Task::step_vjp_taped`], for
/// [`Task::step_vjp_taped_lanes`].
#[derive(Clone, Copy, Debug)]
pub struct StepVjpJob<'a, P> {
    /// The step's tape.
    pub tape: &'a P,
    /// sₜ.
    pub state: &'a [f64],
    /// aₜ.
    pub action: &'a [f64],
    /// s̄ₜ₊₁.
    pub next_state_bar: &'a [f64],
    /// ōₜ₊₁.
    pub obs_bar: &'a [f64],
    /// r̄ₜ.
    pub reward_bar: f64,
}

/// The cotangents a step's reverse returns: of the previous state and of the action.
#[derive(Clone, Debug, PartialEq)]
pub struct StepCotangents {
    /// s̄ₜ = (∂sₜ₊₁/∂sₜ)ᵀ s̄ₜ₊₁ + (∂oₜ₊₁/∂sₜ)ᵀ ōₜ₊₁ + (∂rₜ/∂sₜ)ᵀ r̄ₜ.
    pub state: Vec<f64>,
    /// āₜ, the same with ∂/∂aₜ.
    pub action: Vec<f64>,
}

impl StepCotangents {
    /// Zero cotangents: what a failed or invalid step passes back. A step whose forward or
    /// reverse failed (a non-finite state, a mass matrix that is not positive definite) or whose
    /// result exploded has no derivative; the reverse sweep (`train::rollout`) gives it these,
    /// as the reference's NaN-to-zero gradient hooks do (DiffRL, `shac.py`). The one place the
    /// rule is applied is the sweep; tasks only report the failure ([`Task::step_vjp_taped`]
    /// returns None).
    pub fn zeros(state_dim: usize, act_dim: usize) -> Self {
        StepCotangents { state: vec![0.0; state_dim], action: vec![0.0; act_dim] }
    }
}

/// A differentiable task: dynamics, observation, reward, start distribution and time-out.
pub trait Task: Send + Sync {
    /// The task's name on the command line, e.g. `"cartpole"`.
    fn name(&self) -> &'static str;
    /// Length of the state vector s.
    fn state_dim(&self) -> usize;
    /// Length of the observation o.
    fn obs_dim(&self) -> usize;
    /// Length of the action a (each entry in [−1, 1]).
    fn act_dim(&self) -> usize;
    /// Control steps after which an episode is truncated (time-out).
    fn episode_length(&self) -> usize;
    /// A start state: the nominal one, randomised from `rng` when `stochastic`.
    fn initial_state(&self, rng: &mut ChaCha8Rng, stochastic: bool) -> Vec<f64>;
    /// sₜ₊₁ = f(sₜ, aₜ), one control step (all substeps).
    fn dynamics<T: Real>(&self, state: &[T], action: &[T]) -> Vec<T>;
    /// oₜ₊₁ = obs(sₜ₊₁).
    fn observation<T: Real>(&self, state: &[T]) -> Vec<T>;
    /// rₜ = r(sₜ₊₁, aₜ), the reward of the step that reached `next_state` with `action`.
    fn reward<T: Real>(&self, next_state: &[T], action: &[T]) -> T;
    /// Whether `next_state` ends the episode early (a failure, not a time-out).
    fn terminated(&self, next_state: &[f64]) -> bool;
    /// What [`Task::dynamics_taped`] keeps for the reverse of a step (the simulator's
    /// substep-start states and end state), so that [`Task::step_vjp_taped`] need not re-run
    /// the forward; `()` for a task whose reverse recomputes its few intermediates.
    type Tape: Clone + Default + Send + Sync;
    /// sₜ₊₁ = f(sₜ, aₜ) on f64 (the same numbers as [`Task::dynamics`]), with its tape.
    fn dynamics_taped(&self, state: &[f64], action: &[f64]) -> (Vec<f64>, Self::Tape);
    /// [`Task::dynamics_taped`] into `tape`, which a task may refill in place (reusing its
    /// buffers, as the rollout does with last window's tapes); the same numbers either way.
    fn dynamics_taped_into(&self, state: &[f64], action: &[f64], tape: &mut Self::Tape) -> Vec<f64> {
        let (next, t) = self.dynamics_taped(state, action);
        *tape = t;
        next
    }
    /// The reverse of one step: given sₜ, aₜ, the step's tape and the cotangents s̄ₜ₊₁, ōₜ₊₁,
    /// r̄ₜ of the step's outputs, returns s̄ₜ and āₜ (see [`StepCotangents`]); None if the step
    /// failed, forward (no tape) or in its reverse (see [`StepCotangents::zeros`] for the rule
    /// the caller applies).
    #[allow(clippy::too_many_arguments)] // the forward's inputs, its tape, one cotangent per output
    fn step_vjp_taped(
        &self,
        tape: &Self::Tape,
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> Option<StepCotangents>;
    /// [`Task::dynamics_taped_into`] for up to [`LANES`] environments at once, environment i
    /// from `states[i]` under `actions[i]` into `tapes[i]`; the same numbers as one by one. A task
    /// whose simulator batches environments in SIMD lanes overrides it; the default steps them
    /// one by one.
    fn dynamics_taped_into_lanes(&self, states: &[&[f64]], actions: &[&[f64]], tapes: &mut [&mut Self::Tape]) -> Vec<Vec<f64>> {
        states.iter().zip(actions).zip(tapes.iter_mut()).map(|((s, a), t)| self.dynamics_taped_into(s, a, t)).collect()
    }
    /// [`Task::step_vjp_taped`] for up to [`LANES`] environments at once, one per job; the same
    /// numbers as one by one (the default).
    fn step_vjp_taped_lanes(&self, jobs: &[StepVjpJob<'_, Self::Tape>]) -> Vec<Option<StepCotangents>> {
        jobs.iter().map(|j| self.step_vjp_taped(j.tape, j.state, j.action, j.next_state_bar, j.obs_bar, j.reward_bar)).collect()
    }
    /// [`Task::step_vjp_taped`] after re-running the forward for its tape.
    fn step_vjp(
        &self,
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> Option<StepCotangents> {
        let (_, tape) = self.dynamics_taped(state, action);
        self.step_vjp_taped(&tape, state, action, next_state_bar, obs_bar, reward_bar)
    }
}
