//! The TD(λ) return of every step, truncated at its segment's end.

use super::window::Window;
use crate::scalar::{c, Real};

/// The TD(λ) targets y_t = G^λ_t for every step (env-major, like the inputs): the critic's
/// regression targets (DiffRL's `SHAC.compute_target_values`, `critic_method: td-lambda`) and, at segment starts, the summands of L_λ.
///
/// For a segment that ends at step e ≥ t, with K = e − t + 1 steps left,
///
///   G^λ_t = (1−λ) Σ_{k=1}^{K−1} λ^{k−1} G_t^k + λ^{K−1} G_t^K,
///   G_t^k = Σ_{l<k} γˡ r_{t+l} + γᵏ V̂_{t+k},
///
/// with V̂ the bootstrap value ([`Window`]; 0 after a termination). It is computed by the
/// backward recursion
///
///   y_e = r_e + γ V̂_{e+1}  at a segment end,   y_t = r_t + γ((1−λ) V̂_{t+1} + λ y_{t+1})  before,
///
/// which equals the reference's A/B/Λ recursion (checked in `proptests/loss.rs`) but needs no
/// division by 1−λ, so λ = 1 (the bootstrapped Monte-Carlo return) is allowed. λ = 0 gives the
/// one-step target r_t + γ V̂_{t+1}. Units: those of the rewards.
pub fn td_lambda_targets<T: Real>(window: &Window<T>, gamma: f64, lambda: f64) -> Vec<T> {
    let (g, l) = (c::<T>(gamma), c::<T>(lambda));
    let one_minus_l = c::<T>(1.0 - lambda);
    let mut y = vec![T::zero(); window.n_envs() * window.horizon()];
    for env in 0..window.n_envs() {
        let mut later = T::zero();
        for t in (0..window.horizon()).rev() {
            let (r, v) = (window.reward(env, t), window.bootstrap_value(env, t));
            let target = if window.ends_segment(env, t) {
                r + g * v
            } else {
                r + g * (one_minus_l * v + l * later)
            };
            y[window.index(env, t)] = target;
            later = target;
        }
    }
    y
}
