//! The choice of α (Suh et al. 2022, §4; seed paper eq. 6) and the confidence radius ε.

use super::EstimatorError;

/// Which branch of the α rule was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaBranch {
    /// ε > γ: even the pure ZoBG may miss the error budget, so α = 0 (Suh's "too uncertain").
    TooUncertain,
    /// α∞·B ≤ γ − ε: the inverse-variance weight α∞ meets the budget.
    InverseVariance,
    /// α∞·B > γ − ε: α is clipped to (γ − ε)/B so that ε + α·B = γ.
    BiasClipped,
}

/// The chosen α, the unconstrained optimum α∞ and the branch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AlphaChoice {
    /// α ∈ [0, 1], the weight of the FoBG.
    pub alpha: f64,
    /// α∞ = (v₀ − c)/(v₀ + v₁ − 2c) clipped to [0, 1], the variance-minimising weight without
    /// the bias constraint (v₀/(v₀ + v₁) for independent estimates, c = 0).
    pub alpha_inf: f64,
    /// The branch taken.
    pub branch: AlphaBranch,
}

/// The α rule of Suh et al. (2022, §4, eq. 6) for two independent estimates: the solution of
///
///   min_{α∈\[0,1\]} α²v₁ + (1−α)²v₀   subject to   ε + α·B ≤ γ,
///
/// in closed form: α = 0 if ε > γ (the constraint cannot be met; Suh's choice); otherwise
/// α∞ = v₀/(v₀ + v₁), and α = α∞ if α∞·B ≤ γ − ε, else α = (γ − ε)/B. The clip *is*
/// applied (the seed code drops it).
///
/// v₀ and v₁ are the variances of the two **estimates being blended**, the ZoBG mean and the
/// FoBG mean: σ̂₀²/N₀ and σ̂₁²/N₁, each with its own sample count
/// ([`crate::estimators::BatchedGradient::variance_of_mean`]); with equal counts this is
/// Suh's σ̂₀²/(σ̂₀² + σ̂₁²). B = ‖ḡ₁ − ḡ₀‖ is the estimated FoBG bias, ε the ZoBG's confidence
/// radius and γ the error budget (units of the gradient; γ = ∞ allowed, giving pure
/// inverse-variance weighting). When v₀ = v₁ = 0 every α has zero variance and α∞ = 1 is
/// taken (the limit v₁ → 0), still subject to the clip. Suh's code adds 10⁻⁵ to the
/// denominator of α∞; we do not, so α∞ is exact.
///
/// Errors: a negative or NaN variance, B or ε, or a NaN γ.
pub fn alpha_gamma(v0: f64, v1: f64, bias_norm: f64, epsilon: f64, gamma: f64) -> Result<AlphaChoice, EstimatorError> {
    alpha_gamma_correlated(v0, v1, 0.0, bias_norm, epsilon, gamma)
}

/// [`alpha_gamma`] for two estimates that are **not** independent, with c = tr Cov(ḡ₀, ḡ₁) the
/// covariance of the two means ([`crate::estimators::mean_covariance`] for paired samples). The
/// variance of the blend α·ḡ₁ + (1−α)·ḡ₀ is then
///
///   q(α) = α²v₁ + (1−α)²v₀ + 2α(1−α)c,
///
/// convex in α (q″ = 2(v₀ + v₁ − 2c) = 2 tr Var(ḡ₁ − ḡ₀) ≥ 0), minimised at
/// α∞ = (v₀ − c)/(v₀ + v₁ − 2c), clipped to [0, 1] (α∞ = 1 when the denominator is 0: then
/// ḡ₀ − ḡ₁ is constant and every α has the same variance). The bias constraint is applied as in
/// [`alpha_gamma`]; since q is convex, min(α∞, (γ − ε)/B) is the constrained optimum.
///
/// Errors: as [`alpha_gamma`]; c not finite, or |c| > √(v₀v₁) beyond rounding (no covariance
/// of two estimates with these variances; Cauchy–Schwarz).
pub fn alpha_gamma_correlated(
    v0: f64,
    v1: f64,
    covariance: f64,
    bias_norm: f64,
    epsilon: f64,
    gamma: f64,
) -> Result<AlphaChoice, EstimatorError> {
    for (name, value) in [("v0", v0), ("v1", v1), ("bias_norm", bias_norm), ("epsilon", epsilon)] {
        if value.is_nan() || value < 0.0 || value == f64::INFINITY {
            return Err(EstimatorError::OutOfRange { name, value, range: "[0, ∞)" });
        }
    }
    if gamma.is_nan() {
        return Err(EstimatorError::OutOfRange { name: "gamma", value: gamma, range: "the reals or +∞" });
    }
    let cs_bound = (v0 * v1).sqrt();
    if !covariance.is_finite() || covariance.abs() > cs_bound * (1.0 + 1e-9) + f64::MIN_POSITIVE {
        return Err(EstimatorError::OutOfRange { name: "covariance", value: covariance, range: "[−√(v₀v₁), √(v₀v₁)]" });
    }
    let curvature = v0 + v1 - 2.0 * covariance;
    let alpha_inf = if curvature > 0.0 { ((v0 - covariance) / curvature).clamp(0.0, 1.0) } else { 1.0 };
    let (alpha, branch) = if epsilon > gamma {
        (0.0, AlphaBranch::TooUncertain)
    } else if alpha_inf * bias_norm <= gamma - epsilon {
        (alpha_inf, AlphaBranch::InverseVariance)
    } else {
        // Here B > 0, since α∞·B > γ − ε ≥ 0.
        ((gamma - epsilon) / bias_norm, AlphaBranch::BiasClipped)
    };
    Ok(AlphaChoice { alpha, alpha_inf, branch })
}

/// The confidence radius of a ZoBG mean from the vector Bernstein inequality (Suh et al. 2022,
/// `compute_confidence_interval` in `hjsuh94/alpha_gradient`):
///
///   ε = √(2σ̂₀² ln((d+1)/δ) / N) + (2L / (3N)) ln((d+1)/δ),
///
/// so that ‖ḡ₀ − ∇F‖ ≤ ε with probability at least 1 − δ when every per-sample ZoBG has norm at
/// most L. **δ is the failure probability** (δ = 0.05 for 95 % confidence; Suh's examples pass
/// 0.95, which read literally is a 95 % failure probability). d is the parameter dimension and
/// N the number of ZoBG samples. Units: those of the gradient.
///
/// Errors: N = 0, d = 0, δ outside (0, 1), L negative or not finite, σ̂₀² negative.
pub fn bernstein_epsilon(
    sigma0_sq: f64,
    n_samples: usize,
    dim: usize,
    lipschitz_bound: f64,
    delta: f64,
) -> Result<f64, EstimatorError> {
    if n_samples == 0 || dim == 0 {
        let (name, value) = if n_samples == 0 { ("n_samples", 0.0) } else { ("dim", 0.0) };
        return Err(EstimatorError::OutOfRange { name, value, range: "[1, ∞)" });
    }
    if !(delta > 0.0 && delta < 1.0) {
        return Err(EstimatorError::OutOfRange { name: "delta", value: delta, range: "(0, 1)" });
    }
    if !(lipschitz_bound >= 0.0 && lipschitz_bound.is_finite()) {
        return Err(EstimatorError::OutOfRange { name: "lipschitz_bound", value: lipschitz_bound, range: "[0, ∞)" });
    }
    if !(sigma0_sq >= 0.0 && sigma0_sq.is_finite()) {
        return Err(EstimatorError::OutOfRange { name: "sigma0_sq", value: sigma0_sq, range: "[0, ∞)" });
    }
    let n = n_samples as f64;
    let log_term = ((dim as f64 + 1.0) / delta).ln();
    Ok((2.0 * sigma0_sq * log_term / n).sqrt() + 2.0 * lipschitz_bound / (3.0 * n) * log_term)
}
