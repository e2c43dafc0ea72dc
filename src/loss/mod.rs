//! The actor losses of SHAC and of its TD(λ) extension, and the critic's TD(λ) targets.
//!
//! Inputs come from one window of h control steps on N environments (a [`Window`]): the rewards
//! r_t, the values V′ of the state after each step, and the termination and truncation masks.
//! Outputs ([`ActorLoss`]):
//! - L₀, SHAC's actor loss (Xu et al. 2022, eq. 1; the per-segment closed form of DiffRL's
//!   `SHAC.compute_actor_loss`): L₀ = −(1/(N·h)) Σ_env Σ_segments [Σ_{k<K} γᵏ r_{t₀+k} + γᴷ V̂_{t₀+K}];
//! - L_λ, the TD(λ) actor loss of Strozzi & Kick (2024, §3.2) with the paper's sign (a negative
//!   return), one λ-return per segment start: L_λ = −(1/(N·h)) Σ_env Σ_segments G^λ_{t₀};
//! - the blend `loss = w₀·L₀ + w_λ·L_λ` ([`LossWeights`]), by default α·L₀ + (1−α)·L_λ, α = 0.83;
//! - the critic targets y_t = G^λ_t for every step (DiffRL's `SHAC.compute_target_values`),
//!   treated as constants.
//!
//! [`actor_loss_vjp`] is the hand-written adjoint: ∂loss/∂r and ∂loss/∂V for every step. The
//! forward code is generic over [`Real`](crate::scalar::Real); `proptests/loss.rs` checks the
//! adjoint with the dot-product test and the λ-returns against brute-force k-step returns.
//!
//! # Episode semantics
//! A segment ends at step t when the episode terminates (bootstrap value V̂ = 0), is truncated
//! by a time limit (V̂ = the value of the pre-reset state, which the caller passes in
//! `next_values[t]`), or at the window end t = h−1 (V̂ = the value there). A step both
//! terminated and truncated counts as terminated. The next step starts a new segment.

mod actor;
pub mod check;
mod td_lambda;
mod window;

pub use actor::{actor_loss, actor_loss_vjp, ActorLoss, ActorLossGradient};
pub use check::ActorLossFunction;
pub use td_lambda::td_lambda_targets;
pub use window::{LossError, LossParams, LossWeights, Window, DEFAULT_ALPHA};
