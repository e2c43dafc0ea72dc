//! Gradient estimators for a Gaussian-smoothed objective, after Suh, Simchowitz, Zhang & Tedrake
//! (2022), "Do differentiable simulators give better policy gradients?", and the cGSG of
//! Berahas, Cao, Choromanski & Scheinberg (2022), as the seed paper uses them (§2.2, §3.1).
//!
//! All estimators estimate the gradient of **the same quantity**: whatever objective F the caller
//! feeds them (a loss to be minimised, as the training loop does, or a cost). The first-order
//! samples must be gradients of F and the zeroth-order rollouts must report values of F. No
//! estimator flips a sign, so the seed code's mix of a reward-ascent ZoBG with a
//! loss-descent FoBG cannot arise inside this module (`proptests/estimators.rs` checks that the
//! ZoBG and the FoBG of one objective agree).
//!
//! | estimator | per sample gᵢ | function |
//! |---|---|---|
//! | FoBG | ∇_θ V(s₁ⁱ, wⁱ, θ) | [`fobg`] |
//! | ZoBG | (1/σ²)[V(wⁱ) − V(0)] Σ_t D_θπ(s_tⁱ)ᵀ w_tⁱ | [`zobg`] |
//! | cGSG | (L(θ+σuᵢ) − L(θ−σuᵢ))/(2σ) uᵢ | [`cgsg`] |
//! | AoBG | α·ḡ₁ + (1−α)·ḡ₀, α from [`alpha_gamma`] | [`aobg`] |
//!
//! Every estimator returns its statistics ([`BatchedGradient`], [`AobgStats`]): the mean and the
//! trace of the sample covariance σ̂² = Σ‖gᵢ − ḡ‖²/(N−1) over unscaled per-sample estimates
//! (the seed code's scaling, which makes σ̂² ≈ ‖ḡ‖², avoided), and for the AoBG α, α∞, σ̂₀²,
//! σ̂₁², the covariance c of the two means, B = ‖ḡ₁ − ḡ₀‖ (global norm) and ε. The α rule weighs
//! the variances of the **means**, σ̂²/N, each with its own N, and takes the covariance of the
//! means into account when the two estimates share samples ([`aobg_correlated`]).
//!
//! # Feeding them from a SHAC window
//! With ℓᵢ the share of environment i of the actor loss ([`crate::loss::ActorLoss::env_losses`],
//! loss = (1/N) Σ ℓᵢ):
//! - **FoBG**: sample i is ∇_θ ℓᵢ: back-propagate N × row i of
//!   [`crate::loss::actor_loss_vjp`] (its `d_rewards`, `d_next_values`) through environment i's
//!   rollout and the policy. [`fobg`] takes the N samples. Their mean is ∇_θ loss.
//! - **ZoBG** (Suh's full-window form, not the seed code's one-step variant): per
//!   environment, one rollout with noise w_t on every step and one noise-free rollout from the
//!   same start state; `value_noisy` / `value_baseline` are ℓᵢ of each. The [`PolicyVjp`] is the
//!   policy's reverse pass along the noisy trajectory with action cotangent c_t at step t (the
//!   current observation s_t, not s_{t+1} as in the seed code). [`NoiseStd`] gives σ, per coordinate if
//!   the policy's σ is per action. Only the parameters of the policy *mean* get this estimate:
//!   the score of a learned σ (w²/σ² − 1 per coordinate) is not included.
//! - **cGSG**: `objective(k, θ′)` evaluates the window loss with the policy weights θ′ from the
//!   same start states, with the policy's own noise drawn from random numbers common to both
//!   sides θ ± σuₖ of query k ([`cgsg`]).
//! - **AoBG**: [`aobg`]`(&fobg, &zobg_or_cgsg, &params)`; log [`AobgEstimate::stats`].

mod alpha;
mod aobg;
mod batch;
mod cgsg;
mod zobg;

pub use alpha::{alpha_gamma, alpha_gamma_correlated, bernstein_epsilon, AlphaBranch, AlphaChoice};
pub use aobg::{aobg, aobg_correlated, AobgEstimate, AobgParams, AobgStats, Confidence};
pub use batch::{fobg, global_norm, mean_covariance, BatchedGradient};
pub use cgsg::{cgsg, cgsg_sample};
pub use zobg::{zobg, zobg_samples, NoiseStd, PolicyVjp, ZobgRollout};

/// Why an estimate could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// Fewer than two samples: the variance is undefined.
    #[error("{estimator}: {found} samples, at least 2 are needed for the variance")]
    TooFewSamples {
        /// Which estimator.
        estimator: &'static str,
        /// The number given.
        found: usize,
    },
    /// Samples of different dimensions, or of dimension 0.
    #[error("{estimator}: sample {sample} has dimension {found}, expected {expected} (≥ 1)")]
    DimensionMismatch {
        /// Which estimator.
        estimator: &'static str,
        /// The offending sample.
        sample: usize,
        /// The dimension of the first sample.
        expected: usize,
        /// Its dimension.
        found: usize,
    },
    /// A sample holds NaN or ±∞ (an exploding rollout or gradient).
    #[error("{estimator}: sample {sample} is not finite ({value}) at coordinate {coordinate}")]
    NonFinite {
        /// Which estimator.
        estimator: &'static str,
        /// The offending sample.
        sample: usize,
        /// The coordinate.
        coordinate: usize,
        /// The value.
        value: f64,
    },
    /// A parameter lies outside its range.
    #[error("`{name}` = {value} lies outside {range}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, for the message.
        range: &'static str,
    },
}
