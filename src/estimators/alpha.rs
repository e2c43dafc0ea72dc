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
    /// α∞ = σ̂₀²/(σ̂₀² + σ̂₁²), the variance-minimising weight without the bias constraint.
    pub alpha_inf: f64,
    /// The branch taken.
    pub branch: AlphaBranch,
}

/// The α rule of Suh et al. (2022): the solution of
///
///   min_{α∈\[0,1\]} α²σ̂₁² + (1−α)²σ̂₀²   subject to   ε + α·B ≤ γ,
///
/// in closed form: α = 0 if ε > γ (the constraint cannot be met; Suh's choice); otherwise
/// α∞ = σ̂₀²/(σ̂₀² + σ̂₁²), and α = α∞ if α∞·B ≤ γ − ε, else α = (γ − ε)/B. The clip *is*
/// applied (the seed code drops it, defect (c)).
///
/// σ̂₀² is the ZoBG's variance, σ̂₁² the FoBG's, B = ‖ḡ₁ − ḡ₀‖ the estimated FoBG bias, ε the
/// ZoBG's confidence radius and γ the error budget (units of the gradient; γ = ∞ allowed, giving
/// pure inverse-variance weighting). When σ̂₀² = σ̂₁² = 0 every α has zero variance and α∞ = 1
/// is taken (the limit σ̂₁² → 0), still subject to the clip. Suh's code adds 10⁻⁵ to the
/// denominator of α∞; we do not, so α∞ is exact.
///
/// Errors: a negative or NaN σ̂², B or ε, or a NaN γ.
pub fn alpha_gamma(
    sigma0_sq: f64,
    sigma1_sq: f64,
    bias_norm: f64,
    epsilon: f64,
    gamma: f64,
) -> Result<AlphaChoice, EstimatorError> {
    for (name, value) in
        [("sigma0_sq", sigma0_sq), ("sigma1_sq", sigma1_sq), ("bias_norm", bias_norm), ("epsilon", epsilon)]
    {
        if value.is_nan() || value < 0.0 || value == f64::INFINITY {
            return Err(EstimatorError::OutOfRange { name, value, range: "[0, ∞)" });
        }
    }
    if gamma.is_nan() {
        return Err(EstimatorError::OutOfRange { name: "gamma", value: gamma, range: "the reals or +∞" });
    }
    let total = sigma0_sq + sigma1_sq;
    let alpha_inf = if total > 0.0 { sigma0_sq / total } else { 1.0 };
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
