//! N environments of one task stepped together, with gymnasium's terminated/truncated
//! semantics and the reference's reset-inside-step (DiffRL's `envs/*.py`: each `step` resets the environments
//! that are done before it returns).
//!
//! Each environment has its own random stream ([`super::rng::env_rng`]) and is stepped in
//! parallel with rayon; every environment's result depends only on its own state and stream, so
//! the batch is bitwise identical whatever the thread count.

use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::rng::{env_rng, RngSnapshot};
use super::task::{Task, LANES};

/// A state, observation or reward beyond this magnitude counts as an explosion.
pub const EXPLOSION_LIMIT: f64 = 1e6;

/// What one batched step returns. Arrays are environment-major (`N × dim`).
#[derive(Clone, Debug, Default)]
pub struct StepOutput {
    /// oₜ₊₁, **after** the reset of the environments that are done.
    pub obs: Vec<f64>,
    /// rₜ, computed from the pre-reset sₜ₊₁ (0 for an invalid step).
    pub rewards: Vec<f64>,
    /// The episode ended early (the task's failure condition, or an invalid step).
    pub terminated: Vec<bool>,
    /// The episode hit the time-out (and was not terminated).
    pub truncated: Vec<bool>,
    /// The step produced NaN/Inf or a magnitude above [`EXPLOSION_LIMIT`] in the state, the
    /// observation or the reward. The environment was reset and its reward set to 0; its
    /// pre-reset observation must not be used.
    pub invalid: Vec<bool>,
    /// The observation of sₜ₊₁ before any reset (equal to `obs` for environments not done).
    pub obs_before_reset: Vec<f64>,
}

impl StepOutput {
    /// Whether environment `i` is done (terminated or truncated) and was reset.
    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }
}

/// The saved state of a batch, for checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatchSnapshot {
    /// States, `N × state_dim`.
    pub states: Vec<f64>,
    /// Steps taken in each current episode.
    pub progress: Vec<usize>,
    /// Each environment's random stream.
    pub rngs: Vec<RngSnapshot>,
}

/// N environments of task `K`.
pub struct BatchedEnv<K: Task> {
    task: K,
    states: Vec<f64>,
    progress: Vec<usize>,
    rngs: Vec<ChaCha8Rng>,
    stochastic_init: bool,
}

/// Per-environment result of one step, before it is scattered into a [`StepOutput`].
struct EnvStep {
    obs: Vec<f64>,
    obs_before_reset: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
    invalid: bool,
}

fn exploded(values: &[f64]) -> bool {
    values.iter().any(|v| !v.is_finite() || v.abs() > EXPLOSION_LIMIT)
}

impl<K: Task> BatchedEnv<K> {
    /// `num_envs` environments of `task`, streams seeded from `seed`, all reset.
    pub fn new(task: K, num_envs: usize, seed: u64, stochastic_init: bool) -> Self {
        let rngs = (0..num_envs).map(|i| env_rng(seed, i)).collect();
        let mut env = Self {
            states: vec![0.0; num_envs * task.state_dim()],
            progress: vec![0; num_envs],
            task,
            rngs,
            stochastic_init,
        };
        env.reset();
        env
    }

    /// The task.
    pub fn task(&self) -> &K {
        &self.task
    }
    /// N.
    pub fn num_envs(&self) -> usize {
        self.progress.len()
    }
    /// The current states, `N × state_dim`.
    pub fn states(&self) -> &[f64] {
        &self.states
    }
    /// Steps taken in each current episode.
    pub fn progress(&self) -> &[usize] {
        &self.progress
    }

    /// Resets every environment to a fresh start state; returns the observations (`N × obs_dim`).
    pub fn reset(&mut self) -> Vec<f64> {
        let sd = self.task.state_dim();
        for i in 0..self.num_envs() {
            let s = self.task.initial_state(&mut self.rngs[i], self.stochastic_init);
            self.states[i * sd..(i + 1) * sd].copy_from_slice(&s);
            self.progress[i] = 0;
        }
        self.observations()
    }

    /// The observations of the current states (`N × obs_dim`).
    pub fn observations(&self) -> Vec<f64> {
        self.states.chunks(self.task.state_dim()).flat_map(|s| self.task.observation(s)).collect()
    }

    /// One control step of every environment with `actions` (`N × act_dim`). Done environments
    /// are reset inside the step; the time-out sets `truncated`. Episodes continue across calls.
    pub fn step(&mut self, actions: &[f64]) -> StepOutput {
        let mut untaped = vec![(); self.num_envs()];
        self.step_with(actions, &mut untaped, |task, states, actions, _| states.iter().zip(actions).map(|(s, a)| task.dynamics(s, a)).collect())
    }

    /// [`BatchedEnv::step`], also writing each environment's step tape
    /// ([`Task::dynamics_taped_into`]) into `tapes` (resized to N; the tapes it already holds
    /// are refilled in place) for the reverse sweep. Environments step [`LANES`] at a time
    /// ([`Task::dynamics_taped_into_lanes`]).
    pub fn step_taped(&mut self, actions: &[f64], tapes: &mut Vec<K::Tape>) -> StepOutput {
        tapes.resize_with(self.num_envs(), K::Tape::default);
        self.step_with(actions, tapes, |task, states, actions, tapes| task.dynamics_taped_into_lanes(states, actions, tapes))
    }

    /// One control step of every environment, in groups of up to [`LANES`] environments, each
    /// group advanced by `advance(task, states, actions, tapes)` and the groups run in parallel.
    fn step_with<P: Send>(
        &mut self,
        actions: &[f64],
        tapes: &mut [P],
        advance: impl Fn(&K, &[&[f64]], &[&[f64]], &mut [&mut P]) -> Vec<Vec<f64>> + Sync,
    ) -> StepOutput {
        let (task, sd, ad) = (&self.task, self.task.state_dim(), self.task.act_dim());
        assert_eq!(actions.len(), self.num_envs() * ad, "actions must be N × act_dim");
        let stochastic = self.stochastic_init;
        let groups: Vec<Vec<EnvStep>> = self
            .states
            .par_chunks_mut(sd * LANES)
            .zip(self.progress.par_chunks_mut(LANES))
            .zip(self.rngs.par_chunks_mut(LANES))
            .zip(actions.par_chunks(ad * LANES))
            .zip(tapes.par_chunks_mut(LANES))
            .map(|((((states, progress), rngs), actions), tapes)| {
                let nexts = {
                    let (state_refs, action_refs): (Vec<&[f64]>, Vec<&[f64]>) = (states.chunks(sd).collect(), actions.chunks(ad).collect());
                    advance(task, &state_refs, &action_refs, &mut tapes.iter_mut().collect::<Vec<_>>())
                };
                states
                    .chunks_mut(sd)
                    .zip(progress)
                    .zip(rngs)
                    .zip(actions.chunks(ad))
                    .zip(nexts)
                    .map(|((((state, progress), rng), action), next)| {
                        let obs = task.observation(&next);
                        let reward = task.reward(&next, action);
                        let invalid = exploded(&next) || exploded(&obs) || exploded(&[reward]);
                        *progress += 1;
                        let terminated = invalid || task.terminated(&next);
                        let truncated = !terminated && *progress >= task.episode_length();
                        state.copy_from_slice(&next);
                        let obs_after = if terminated || truncated {
                            state.copy_from_slice(&task.initial_state(rng, stochastic));
                            *progress = 0;
                            task.observation(state)
                        } else {
                            obs.clone()
                        };
                        EnvStep {
                            obs: obs_after,
                            obs_before_reset: obs,
                            reward: if invalid { 0.0 } else { reward },
                            terminated,
                            truncated,
                            invalid,
                        }
                    })
                    .collect()
            })
            .collect();
        let mut out = StepOutput::default();
        for r in groups.into_iter().flatten() {
            out.obs.extend(r.obs);
            out.obs_before_reset.extend(r.obs_before_reset);
            out.rewards.push(r.reward);
            out.terminated.push(r.terminated);
            out.truncated.push(r.truncated);
            out.invalid.push(r.invalid);
        }
        out
    }

    /// The batch's state, for a checkpoint.
    pub fn snapshot(&self) -> BatchSnapshot {
        BatchSnapshot {
            states: self.states.clone(),
            progress: self.progress.clone(),
            rngs: self.rngs.iter().map(RngSnapshot::of).collect(),
        }
    }

    /// Restores a snapshot taken from a batch of the same task and size.
    pub fn restore(&mut self, snap: &BatchSnapshot) -> Result<(), String> {
        if snap.states.len() != self.states.len() || snap.progress.len() != self.num_envs() || snap.rngs.len() != self.num_envs() {
            return Err(format!(
                "snapshot holds {} environments of state size {}, this batch has {} of size {}",
                snap.progress.len(),
                snap.states.len().checked_div(snap.progress.len()).unwrap_or(0),
                self.num_envs(),
                self.task.state_dim()
            ));
        }
        let rngs: Option<Vec<_>> = snap.rngs.iter().map(RngSnapshot::restore).collect();
        self.rngs = rngs.ok_or("a random-stream position is not a number")?;
        self.states.clone_from(&snap.states);
        self.progress.clone_from(&snap.progress);
        Ok(())
    }
}
