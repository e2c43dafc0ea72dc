//! L₀, L_λ and their blend (forward, generic), and the blend's adjoint.

use super::td_lambda::td_lambda_targets;
use super::window::{LossParams, Window};
use crate::scalar::{c, Real};

/// The actor losses of one window and the critic targets.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorLoss<T> {
    /// L₀ = −(1/(N·h)) Σ_env Σ_segments [Σ_{k<K} γᵏ r_{t₀+k} + γᴷ V̂_{t₀+K}] (SHAC, eq. 1).
    pub l0: T,
    /// L_λ = −(1/(N·h)) Σ_env Σ_segments G^λ_{t₀} (paper sign: a negative return).
    pub l_lambda: T,
    /// w₀·L₀ + w_λ·L_λ.
    pub loss: T,
    /// Each environment's share ℓᵢ of the loss, scaled so that loss = (1/N) Σᵢ ℓᵢ: the
    /// per-sample objective of the estimators (FoBG sample i = ∇ℓᵢ; ZoBG sample i from ℓᵢ of the
    /// noisy and the noise-free rollout).
    pub env_losses: Vec<T>,
    /// y_t = G^λ_t, the TD(λ) target of the state before step t, env-major.
    pub critic_targets: Vec<T>,
}

/// The gradient of `loss` with respect to the window's inputs, env-major like them.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorLossGradient {
    /// ∂loss/∂r_t.
    pub d_rewards: Vec<f64>,
    /// ∂loss/∂V′(s_{t+1}); zero at terminated steps, whose value is not used.
    pub d_next_values: Vec<f64>,
}

/// L₀, L_λ, their blend and the critic targets of one window (module docs; DiffRL's
/// `SHAC.compute_actor_loss` and `compute_target_values`; Strozzi & Kick 2024, §3.2). Units: those of the rewards, per step.
///
/// L₀ sums, per segment starting at t₀ and ending at e (K = e − t₀ + 1 steps), the discounted
/// rewards and the discounted bootstrap value γᴷ V̂_{e+1}; L_λ sums the λ-return G^λ_{t₀} of
/// every segment start ([`td_lambda_targets`]). Both are divided by N·h.
pub fn actor_loss<T: Real>(window: &Window<T>, params: &LossParams) -> ActorLoss<T> {
    let g = c::<T>(params.gamma);
    let (w0, w_lambda) = (c::<T>(params.weights.l0), c::<T>(params.weights.l_lambda));
    let critic_targets = td_lambda_targets(window, params.gamma, params.lambda);
    let (mut sum_l0, mut sum_lambda) = (T::zero(), T::zero());
    let env_scale = c::<T>(-1.0 / window.horizon() as f64);
    let mut env_losses = Vec::with_capacity(window.n_envs());
    for env in 0..window.n_envs() {
        let (mut env_l0, mut env_lambda) = (T::zero(), T::zero());
        let (mut partial, mut discount) = (T::zero(), T::one());
        for t in 0..window.horizon() {
            if window.starts_segment(env, t) {
                env_lambda += critic_targets[window.index(env, t)];
            }
            partial += discount * window.reward(env, t);
            if window.ends_segment(env, t) {
                env_l0 += partial + discount * g * window.bootstrap_value(env, t);
                partial = T::zero();
                discount = T::one();
            } else {
                discount *= g;
            }
        }
        env_losses.push((w0 * env_l0 + w_lambda * env_lambda) * env_scale);
        sum_l0 += env_l0;
        sum_lambda += env_lambda;
    }
    let scale = c::<T>(-window.normalisation());
    let (l0, l_lambda) = (sum_l0 * scale, sum_lambda * scale);
    let loss = w0 * l0 + w_lambda * l_lambda;
    ActorLoss { l0, l_lambda, loss, env_losses, critic_targets }
}

/// The adjoint of [`actor_loss`]: `loss_bar`·∂loss/∂r_t and `loss_bar`·∂loss/∂V′(s_{t+1}).
///
/// Both losses are linear in the inputs, so the adjoint is one forward sweep per environment:
/// - L₀: ∂/∂r_t = −w₀γ^{t−t₀}/(Nh); at a segment end e that is not a termination,
///   ∂/∂V̂_{e+1} = −w₀γ^{e−t₀+1}/(Nh).
/// - L_λ: the cotangent ȳ_t of y_t starts at −w_λ/(Nh) at each segment start and flows
///   forward: r̄_t = ȳ_t; before a segment end V̄_{t+1} = γ(1−λ)ȳ_t and ȳ_{t+1} = γλȳ_t; at a
///   segment end V̄_{e+1} = γȳ_e (0 after a termination).
///
/// Row `env` of the result depends only on that environment's inputs: N times it is the gradient
/// of the environment's share ℓ_env ([`ActorLoss::env_losses`]), i.e. what the caller back-
/// propagates to get FoBG sample `env`.
///
/// Checked against dual numbers and finite differences by the dot-product test.
pub fn actor_loss_vjp(window: &Window<f64>, params: &LossParams, loss_bar: f64) -> ActorLossGradient {
    let (g, l) = (params.gamma, params.lambda);
    let unit = -loss_bar * window.normalisation();
    let (c0, c_lambda) = (unit * params.weights.l0, unit * params.weights.l_lambda);
    let size = window.n_envs() * window.horizon();
    let (mut d_rewards, mut d_next_values) = (vec![0.0; size], vec![0.0; size]);
    for env in 0..window.n_envs() {
        let (mut discount, mut y_bar) = (1.0, 0.0);
        for t in 0..window.horizon() {
            let i = window.index(env, t);
            if window.starts_segment(env, t) {
                discount = 1.0;
                y_bar = c_lambda;
            }
            d_rewards[i] = c0 * discount + y_bar;
            if window.ends_segment(env, t) {
                if !window.is_terminated(env, t) {
                    d_next_values[i] = g * (c0 * discount + y_bar);
                }
            } else {
                d_next_values[i] = g * (1.0 - l) * y_bar;
                discount *= g;
                y_bar *= g * l;
            }
        }
    }
    ActorLossGradient { d_rewards, d_next_values }
}
