//! The zeroth-order batched gradient in policy form (Suh et al. 2022, eq. 4).

use super::batch::BatchedGradient;
use super::EstimatorError;

/// The policy's vector–Jacobian product along one sampled trajectory:
/// `policy_vjp(i, c)` = Σ_t D_θπ(s_tⁱ, θ)ᵀ c_t ∈ ℝᵈ, where s_tⁱ are the states of sample i's
/// *noisy* trajectory and `c` holds the cotangents c_t of all steps, laid out as the caller laid
/// out the noise (e.g. time-major, H × m). The Jacobian D_θπ is never formed: this is the
/// policy's reverse pass with the action cotangent c_t at step t.
///
/// Any `Fn(usize, &[f64]) -> Vec<f64>` is a `PolicyVjp`.
pub trait PolicyVjp {
    /// Σ_t D_θπ(s_tⁱ)ᵀ c_t for sample `sample`.
    fn policy_vjp(&self, sample: usize, cotangents: &[f64]) -> Vec<f64>;
}

impl<F: Fn(usize, &[f64]) -> Vec<f64>> PolicyVjp for F {
    fn policy_vjp(&self, sample: usize, cotangents: &[f64]) -> Vec<f64> {
        self(sample, cotangents)
    }
}

/// What one ZoBG sample needs from the caller's two rollouts from the same start state s₁ⁱ.
#[derive(Debug, Clone, Copy)]
pub struct ZobgRollout<'a> {
    /// V(s₁ⁱ, wⁱ, θ): the objective along the rollout with noise wⁱ on every step.
    pub value_noisy: f64,
    /// V(s₁ⁱ, 0, θ): the noise-free rollout from the same start state (the baseline b).
    pub value_baseline: f64,
    /// wⁱ, the action noise of every step, wⁱ_t ~ N(0, σ²I), in the caller's layout.
    pub noise: &'a [f64],
}

/// The standard deviation of the injected noise w ~ N(0, Σ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseStd<'a> {
    /// Σ = σ²I (Suh et al.'s setting).
    Isotropic(f64),
    /// Σ = diag(σⱼ²), one σ per noise coordinate in the noise's layout (for a stochastic policy
    /// with a per-action σ, repeat it for every step). Units: those of the action.
    PerCoordinate(&'a [f64]),
}

impl From<f64> for NoiseStd<'_> {
    fn from(sigma: f64) -> Self {
        NoiseStd::Isotropic(sigma)
    }
}

impl NoiseStd<'_> {
    fn check(&self) -> Result<(), EstimatorError> {
        let bad = |value: f64| !(value > 0.0 && value.is_finite());
        match *self {
            NoiseStd::Isotropic(s) if bad(s) => {
                Err(EstimatorError::OutOfRange { name: "sigma", value: s, range: "(0, ∞)" })
            }
            NoiseStd::PerCoordinate(s) => match s.iter().find(|v| bad(**v)) {
                Some(&v) => Err(EstimatorError::OutOfRange { name: "sigma", value: v, range: "(0, ∞)" }),
                None => Ok(()),
            },
            NoiseStd::Isotropic(_) => Ok(()),
        }
    }

    /// 1/σⱼ² for noise coordinate j.
    fn precision(&self, j: usize) -> f64 {
        match *self {
            NoiseStd::Isotropic(s) => 1.0 / (s * s),
            NoiseStd::PerCoordinate(s) => 1.0 / (s[j] * s[j]),
        }
    }
}

/// The per-sample ZoBG estimates (Suh et al. 2022, eq. 4; seed paper §2.2):
///
///   gᵢ = (1/σ²) [V(s₁ⁱ, wⁱ, θ) − V(s₁ⁱ, 0, θ)] · Σ_t D_θπ(s_tⁱ, θ)ᵀ wⁱ_t,
///
/// computed as one policy VJP per sample with cotangent Σ⁻¹wⁱ·ΔVᵢ (= wⁱ·ΔVᵢ/σ² for isotropic
/// noise; Σ⁻¹w is the Gaussian score ∇_μ log N(μ + w; μ, Σ)), unscaled (no 1/N). gᵢ has units of
/// V per unit of θ. With the identity policy π(θ) = θ (`|_, c| c.to_vec()`) this is the
/// trajectory form (f(θ + wᵢ) − f(θ)) wᵢ/σ².
///
/// Errors: σ not positive and finite, a per-coordinate σ of the wrong length, a non-finite
/// value or noise; a VJP output of inconsistent dimension is reported by [`zobg`].
pub fn zobg_samples<P: PolicyVjp + ?Sized>(
    rollouts: &[ZobgRollout<'_>],
    noise_std: NoiseStd<'_>,
    policy: &P,
) -> Result<Vec<Vec<f64>>, EstimatorError> {
    noise_std.check()?;
    rollouts
        .iter()
        .enumerate()
        .map(|(i, rollout)| {
            if let NoiseStd::PerCoordinate(s) = noise_std {
                if s.len() != rollout.noise.len() {
                    return Err(EstimatorError::DimensionMismatch {
                        estimator: "ZoBG (noise vs its σ)",
                        sample: i,
                        expected: s.len(),
                        found: rollout.noise.len(),
                    });
                }
            }
            let delta = rollout.value_noisy - rollout.value_baseline;
            if !delta.is_finite() {
                return Err(EstimatorError::NonFinite { estimator: "ZoBG", sample: i, coordinate: 0, value: delta });
            }
            if let Some(j) = rollout.noise.iter().position(|w| !w.is_finite()) {
                return Err(EstimatorError::NonFinite { estimator: "ZoBG noise", sample: i, coordinate: j, value: rollout.noise[j] });
            }
            let cotangents: Vec<f64> =
                rollout.noise.iter().enumerate().map(|(j, w)| w * delta * noise_std.precision(j)).collect();
            Ok(policy.policy_vjp(i, &cotangents))
        })
        .collect()
}

/// The ZoBG ∇̄^\[0\]F = (1/N) Σᵢ gᵢ with its variance ([`zobg_samples`], [`BatchedGradient`]).
pub fn zobg<P: PolicyVjp + ?Sized>(
    rollouts: &[ZobgRollout<'_>],
    noise_std: NoiseStd<'_>,
    policy: &P,
) -> Result<BatchedGradient, EstimatorError> {
    BatchedGradient::from_samples("ZoBG", &zobg_samples(rollouts, noise_std, policy)?)
}
