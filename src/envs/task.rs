//! One environment as pure functions: the forward step generic over the scalar, and its
//! hand-written adjoint on `f64`.
//!
//! A control step maps the state sₜ and the action aₜ to sₜ₊₁ = f(sₜ, aₜ), the observation
//! oₜ₊₁ = obs(sₜ₊₁) and the reward rₜ = r(sₜ₊₁, aₜ) (computed after the step, as the reference
//! does in DiffRL's `envs/*.py`). [`Task::step_vjp`] is the reverse of that whole map.

use rand_chacha::ChaCha8Rng;

use crate::scalar::Real;

/// The cotangents a step's reverse returns: of the previous state and of the action.
#[derive(Clone, Debug, PartialEq)]
pub struct StepCotangents {
    /// s̄ₜ = (∂sₜ₊₁/∂sₜ)ᵀ s̄ₜ₊₁ + (∂oₜ₊₁/∂sₜ)ᵀ ōₜ₊₁ + (∂rₜ/∂sₜ)ᵀ r̄ₜ.
    pub state: Vec<f64>,
    /// āₜ, the same with ∂/∂aₜ.
    pub action: Vec<f64>,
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
    /// The reverse of one step: given sₜ, aₜ, the step's tape and the cotangents s̄ₜ₊₁, ōₜ₊₁,
    /// r̄ₜ of the step's outputs, returns s̄ₜ and āₜ (see [`StepCotangents`]).
    #[allow(clippy::too_many_arguments)] // the forward's inputs, its tape, one cotangent per output
    fn step_vjp_taped(
        &self,
        tape: &Self::Tape,
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> StepCotangents;
    /// [`Task::step_vjp_taped`] after re-running the forward for its tape.
    fn step_vjp(
        &self,
        state: &[f64],
        action: &[f64],
        next_state_bar: &[f64],
        obs_bar: &[f64],
        reward_bar: f64,
    ) -> StepCotangents {
        let (_, tape) = self.dynamics_taped(state, action);
        self.step_vjp_taped(&tape, state, action, next_state_bar, obs_bar, reward_bar)
    }
}

/// One step of `task` as a vector function [sₜ, aₜ] ↦ [sₜ₊₁, oₜ₊₁, rₜ] over `steps` consecutive
/// steps: input [s₀, a₀, …, a_{K−1}], output [s₁, o₁, r₀, …, s_K, o_K, r_{K−1}]. For the oracles.
pub struct Rollout<'a, K: Task> {
    /// The task.
    pub task: &'a K,
    /// K, the number of steps.
    pub steps: usize,
}

impl<K: Task> Rollout<'_, K> {
    /// Length of one step's output block [s, o, r].
    fn block(&self) -> usize {
        self.task.state_dim() + self.task.obs_dim() + 1
    }

    /// The adjoint of [`Rollout`]: chains [`Task::step_vjp`] backwards over the K steps.
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let (sd, ad, od) = (self.task.state_dim(), self.task.act_dim(), self.task.obs_dim());
        let mut states = vec![x[..sd].to_vec()];
        for k in 0..self.steps {
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            let next = self.task.dynamics(&states[k], a);
            states.push(next);
        }
        let mut xbar = vec![0.0; x.len()];
        let mut sbar = vec![0.0; sd];
        for k in (0..self.steps).rev() {
            let out = &ybar[k * self.block()..(k + 1) * self.block()];
            let next_bar: Vec<f64> = out[..sd].iter().zip(&sbar).map(|(a, b)| a + b).collect();
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            let cot = self.task.step_vjp(&states[k], a, &next_bar, &out[sd..sd + od], out[sd + od]);
            xbar[sd + k * ad..sd + (k + 1) * ad].copy_from_slice(&cot.action);
            sbar = cot.state;
        }
        xbar[..sd].copy_from_slice(&sbar);
        xbar
    }
}

impl<K: Task> shac_oracles::GenericFunction for Rollout<'_, K> {
    fn input_dim(&self) -> usize {
        self.task.state_dim() + self.steps * self.task.act_dim()
    }
    fn output_dim(&self) -> usize {
        self.steps * self.block()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (sd, ad) = (self.task.state_dim(), self.task.act_dim());
        let mut s = x[..sd].to_vec();
        let mut y = Vec::with_capacity(self.output_dim());
        for k in 0..self.steps {
            let a = &x[sd + k * ad..sd + (k + 1) * ad];
            s = self.task.dynamics(&s, a);
            y.extend_from_slice(&s);
            y.extend(self.task.observation(&s));
            y.push(self.task.reward(&s, a));
        }
        y
    }
}
