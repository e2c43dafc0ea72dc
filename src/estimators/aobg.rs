//! The alpha-order batched gradient (AoBG; Suh et al. 2022, eq. 5–6).

use super::alpha::{alpha_gamma_correlated, bernstein_epsilon, AlphaBranch};
use super::batch::{squared_distance, BatchedGradient};
use super::EstimatorError;

/// How ε, the ZoBG's confidence radius, is obtained.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Confidence {
    /// A fixed ε (the seed paper treats γ − ε as one hyperparameter: set ε = 0, γ = the bound).
    Fixed(f64),
    /// The vector Bernstein bound ([`bernstein_epsilon`]) with per-sample norm bound L and
    /// failure probability δ.
    Bernstein {
        /// L, the assumed bound on ‖per-sample ZoBG‖.
        lipschitz_bound: f64,
        /// δ ∈ (0, 1), the probability that ‖ḡ₀ − ∇F‖ > ε.
        delta: f64,
    },
    /// The vector Bernstein bound with L = maxᵢ ‖g₀ᵢ‖, the largest norm among the ZoBG's own
    /// samples ([`BatchedGradient::max_norm`]): no L to tune, at the price of an L that is
    /// itself estimated (a lower bound on the true bound, so ε is optimistic).
    BernsteinSampleMax {
        /// δ ∈ (0, 1), the probability that ‖ḡ₀ − ∇F‖ > ε.
        delta: f64,
    },
}

/// The AoBG settings: the error budget γ and the rule for ε.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AobgParams {
    /// γ, the budget on FoBG bias plus ZoBG uncertainty (units of the gradient; may be ∞).
    pub gamma: f64,
    /// How ε is chosen.
    pub confidence: Confidence,
}

/// The statistics of one AoBG estimate, for logging.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AobgStats {
    /// α, the weight of the FoBG.
    pub alpha: f64,
    /// α∞ = (v₀ − c)/(v₀ + v₁ − 2c) in [0, 1], vₖ = σ̂ₖ²/Nₖ the variances of the means.
    pub alpha_inf: f64,
    /// σ̂₀², the ZoBG's (or cGSG's) per-sample variance.
    pub sigma0_sq: f64,
    /// σ̂₁², the FoBG's per-sample variance.
    pub sigma1_sq: f64,
    /// c = tr Cov(ḡ₀, ḡ₁), the covariance of the two means the rule used (0 for independent
    /// sample sets).
    pub covariance: f64,
    /// B = ‖ḡ₁ − ḡ₀‖, global norm.
    pub bias_norm: f64,
    /// ε, the confidence radius used.
    pub epsilon: f64,
    /// The branch of the α rule.
    pub branch: AlphaBranch,
}

/// An AoBG estimate and its statistics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AobgEstimate {
    /// ∇̄^\[α\]F = α·ḡ₁ + (1−α)·ḡ₀.
    pub gradient: Vec<f64>,
    /// α and the quantities it was chosen from.
    pub stats: AobgStats,
}

/// The AoBG ∇̄^\[α\]F = α∇̄^\[1\]F + (1−α)∇̄^\[0\]F (Suh et al. 2022, eq. 5) of two
/// **independent** estimates (Suh draws separate sample sets for the FoBG and the ZoBG), with α
/// from [`super::alpha_gamma`] on the variances of the two means, σ̂₀²/N₀ and σ̂₁²/N₁,
/// B = ‖ḡ₁ − ḡ₀‖ and ε per `params.confidence`. `first_order` is the FoBG, `zeroth_order` the
/// ZoBG or the cGSG, both of the same objective.
///
/// Errors: dimensions differ; ε or γ invalid ([`super::alpha_gamma`], [`bernstein_epsilon`]).
pub fn aobg(
    first_order: &BatchedGradient,
    zeroth_order: &BatchedGradient,
    params: &AobgParams,
) -> Result<AobgEstimate, EstimatorError> {
    aobg_correlated(first_order, zeroth_order, 0.0, params)
}

/// [`aobg`] for estimates drawn from shared samples, with `covariance` = tr Cov(ḡ₀, ḡ₁)
/// ([`super::mean_covariance`] of the paired samples) in the α rule
/// ([`super::alpha_gamma_correlated`]).
///
/// Errors: as [`aobg`]; a covariance no pair of estimates with these variances can have.
pub fn aobg_correlated(
    first_order: &BatchedGradient,
    zeroth_order: &BatchedGradient,
    covariance: f64,
    params: &AobgParams,
) -> Result<AobgEstimate, EstimatorError> {
    if first_order.dim() != zeroth_order.dim() {
        return Err(EstimatorError::DimensionMismatch {
            estimator: "AoBG (ZoBG vs FoBG)",
            sample: 0,
            expected: first_order.dim(),
            found: zeroth_order.dim(),
        });
    }
    let (sigma0_sq, sigma1_sq) = (zeroth_order.variance, first_order.variance);
    let bias_norm = squared_distance(&first_order.mean, &zeroth_order.mean).sqrt();
    let bernstein = |l| bernstein_epsilon(sigma0_sq, zeroth_order.n_samples, zeroth_order.dim(), l, delta_of(params));
    let epsilon = match params.confidence {
        Confidence::Fixed(epsilon) => epsilon,
        Confidence::Bernstein { lipschitz_bound, .. } => bernstein(lipschitz_bound)?,
        Confidence::BernsteinSampleMax { .. } => bernstein(zeroth_order.max_norm)?,
    };
    let (v0, v1) = (zeroth_order.variance_of_mean(), first_order.variance_of_mean());
    let choice = alpha_gamma_correlated(v0, v1, covariance, bias_norm, epsilon, params.gamma)?;
    let a = choice.alpha;
    let gradient =
        first_order.mean.iter().zip(&zeroth_order.mean).map(|(g1, g0)| a * g1 + (1.0 - a) * g0).collect();
    Ok(AobgEstimate {
        gradient,
        stats: AobgStats {
            alpha: a,
            alpha_inf: choice.alpha_inf,
            sigma0_sq,
            sigma1_sq,
            covariance,
            bias_norm,
            epsilon,
            branch: choice.branch,
        },
    })
}

/// δ of a Bernstein confidence (unused for a fixed ε).
fn delta_of(params: &AobgParams) -> f64 {
    match params.confidence {
        Confidence::Bernstein { delta, .. } | Confidence::BernsteinSampleMax { delta } => delta,
        Confidence::Fixed(_) => f64::NAN,
    }
}
