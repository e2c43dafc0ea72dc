//! One window of a batched rollout, the loss parameters, and the episode semantics.

use crate::scalar::{re, Real};

/// The seed paper's blend weight: loss = α·L₀ + (1−α)·L_λ with α = 0.83 (Strozzi & Kick 2024,
/// `actor_loss_alpha` for Ant, Humanoid, SNU Humanoid, CartPole and Cheetah; 0.875 for Hopper).
pub const DEFAULT_ALPHA: f64 = 0.83;

/// Why loss inputs were rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LossError {
    /// N = 0 or h = 0.
    #[error("empty window: {n_envs} environments × {horizon} steps (both must be at least 1)")]
    EmptyWindow {
        /// N.
        n_envs: usize,
        /// h.
        horizon: usize,
    },
    /// An input array does not hold N·h entries.
    #[error("`{field}` has {found} entries, expected N·h = {expected}")]
    LengthMismatch {
        /// The input's name.
        field: &'static str,
        /// N·h.
        expected: usize,
        /// Its length.
        found: usize,
    },
    /// A parameter lies outside its range.
    #[error("`{name}` = {value} lies outside {range}")]
    OutOfRange {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, for the message.
        range: &'static str,
    },
    /// A reward or value is NaN or infinite (an exploding rollout).
    #[error("`{field}` is not finite ({value}) at environment {env}, step {step}")]
    NonFinite {
        /// The input's name.
        field: &'static str,
        /// The environment index.
        env: usize,
        /// The step index.
        step: usize,
        /// The offending value.
        value: f64,
    },
}

/// The per-window inputs of the losses, stored environment-major: entry `env·h + t` is step t
/// of environment `env`.
#[derive(Debug, Clone, Copy)]
pub struct Window<'a, T> {
    n_envs: usize,
    horizon: usize,
    rewards: &'a [T],
    next_values: &'a [T],
    terminated: &'a [bool],
    truncated: &'a [bool],
}

impl<'a, T: Real> Window<'a, T> {
    /// Checks and wraps one window.
    /// - `rewards[env·h + t]`: r_t, the reward of step t (after `rew_scale`).
    /// - `next_values[env·h + t]`: V′(s_{t+1}), the target critic's value of the state after
    ///   step t; for a truncated step, of the pre-reset state. Ignored where `terminated`.
    /// - `terminated`, `truncated`: the episode ended at step t by failure, or by a time limit.
    ///
    /// Errors: N or h zero, a length other than N·h, a reward or value not finite.
    pub fn new(
        n_envs: usize,
        horizon: usize,
        rewards: &'a [T],
        next_values: &'a [T],
        terminated: &'a [bool],
        truncated: &'a [bool],
    ) -> Result<Self, LossError> {
        if n_envs == 0 || horizon == 0 {
            return Err(LossError::EmptyWindow { n_envs, horizon });
        }
        let expected = n_envs * horizon;
        for (field, found) in [
            ("rewards", rewards.len()),
            ("next_values", next_values.len()),
            ("terminated", terminated.len()),
            ("truncated", truncated.len()),
        ] {
            if found != expected {
                return Err(LossError::LengthMismatch { field, expected, found });
            }
        }
        for (field, values) in [("rewards", rewards), ("next_values", next_values)] {
            if let Some(i) = values.iter().position(|v| !re(*v).is_finite()) {
                let (env, step) = (i / horizon, i % horizon);
                return Err(LossError::NonFinite { field, env, step, value: re(values[i]) });
            }
        }
        Ok(Window { n_envs, horizon, rewards, next_values, terminated, truncated })
    }
}

impl<T: Real> Window<'_, T> {
    /// N, the number of environments.
    pub fn n_envs(&self) -> usize {
        self.n_envs
    }

    /// h, the number of steps.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The flat index of step t of environment `env`.
    #[inline]
    pub(crate) fn index(&self, env: usize, t: usize) -> usize {
        env * self.horizon + t
    }

    /// r_t.
    #[inline]
    pub(crate) fn reward(&self, env: usize, t: usize) -> T {
        self.rewards[self.index(env, t)]
    }

    /// Whether the episode terminated at step t (termination wins over truncation).
    #[inline]
    pub(crate) fn is_terminated(&self, env: usize, t: usize) -> bool {
        self.terminated[self.index(env, t)]
    }

    /// Whether a segment ends at step t: termination, truncation or the window end. This is the
    /// reference's `done_mask` with its entry at h−1 forced to 1.
    #[inline]
    pub(crate) fn ends_segment(&self, env: usize, t: usize) -> bool {
        let i = self.index(env, t);
        t + 1 == self.horizon || self.terminated[i] || self.truncated[i]
    }

    /// Whether a segment starts at step t: the window start, or the step after a segment end.
    #[inline]
    pub(crate) fn starts_segment(&self, env: usize, t: usize) -> bool {
        t == 0 || self.ends_segment(env, t - 1)
    }

    /// V̂_{t+1}, the value bootstrapped after step t: 0 after a termination, else the given
    /// next value (the pre-reset state's after a truncation).
    #[inline]
    pub(crate) fn bootstrap_value(&self, env: usize, t: usize) -> T {
        if self.is_terminated(env, t) {
            T::zero()
        } else {
            self.next_values[self.index(env, t)]
        }
    }

    /// 1/(N·h), the reference's normalisation of the actor loss.
    pub(crate) fn normalisation(&self) -> f64 {
        1.0 / (self.n_envs * self.horizon) as f64
    }
}

/// The weights of the blend `loss = w₀·L₀ + w_λ·L_λ`.
///
/// Any real weights are allowed. [`LossWeights::blend`] gives the paper's convex blend.
/// [`LossWeights::seed_code`] gives the objective the seed repository actually minimises
/// (`algorithms/shac_tdlambda.py` of `vstrozzi/FRL-SHAC-Extension`; docs/training.md): its
/// `td_lambda_loss` is a *positive* λ-return, i.e. −L_λ, so
/// `α·L₀ + (1−α)·td_lambda_loss = α·L₀ − (1−α)·L_λ`, the weights (α, −(1−α)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossWeights {
    /// w₀, the weight of L₀.
    pub l0: f64,
    /// w_λ, the weight of L_λ.
    pub l_lambda: f64,
}

impl LossWeights {
    /// α·L₀ + (1−α)·L_λ (Strozzi & Kick 2024, §3.2). α = 1 is plain SHAC, α = 0 pure L_λ.
    pub fn blend(alpha: f64) -> Self {
        LossWeights { l0: alpha, l_lambda: 1.0 - alpha }
    }

    /// The seed code's effective objective α·L₀ − (1−α)·L_λ (defect (a)), for studying it.
    pub fn seed_code(alpha: f64) -> Self {
        LossWeights { l0: alpha, l_lambda: -(1.0 - alpha) }
    }
}

impl Default for LossWeights {
    /// The paper's blend with α = [`DEFAULT_ALPHA`].
    fn default() -> Self {
        LossWeights::blend(DEFAULT_ALPHA)
    }
}

/// The loss parameters: discount γ, trace decay λ and the blend weights.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossParams {
    /// γ ∈ [0, 1], the discount (0.99 in every reference config).
    pub gamma: f64,
    /// λ ∈ [0, 1], the TD(λ) trace decay (0.95 in every reference config).
    pub lambda: f64,
    /// The blend weights.
    pub weights: LossWeights,
}

impl LossParams {
    /// Checked parameters: γ and λ in [0, 1], finite weights.
    pub fn new(gamma: f64, lambda: f64, weights: LossWeights) -> Result<Self, LossError> {
        check_unit("gamma", gamma)?;
        check_unit("lambda", lambda)?;
        for (name, value) in [("weights[0]", weights.l0), ("weights[1]", weights.l_lambda)] {
            if !value.is_finite() {
                return Err(LossError::OutOfRange { name, value, range: "the finite reals" });
            }
        }
        Ok(LossParams { gamma, lambda, weights })
    }
}

impl Default for LossParams {
    /// γ = 0.99, λ = 0.95 and the default blend.
    fn default() -> Self {
        LossParams { gamma: 0.99, lambda: 0.95, weights: LossWeights::default() }
    }
}

fn check_unit(name: &'static str, value: f64) -> Result<(), LossError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(LossError::OutOfRange { name, value, range: "[0, 1]" })
    }
}
