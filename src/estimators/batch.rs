//! A batch of per-sample gradient estimates reduced to its mean and variance.

use super::EstimatorError;

/// A batched gradient estimate ḡ = (1/N) Σ gᵢ and its empirical variance (Suh et al. 2022,
/// §2): σ̂² = Σᵢ ‖gᵢ − ḡ‖² / (N − 1), the trace of the sample covariance, with global
/// (all-parameter) norms. The samples are the unscaled per-sample estimates.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BatchedGradient {
    /// ḡ, the mean of the samples.
    pub mean: Vec<f64>,
    /// σ̂², the trace of the sample covariance (units: those of g, squared).
    pub variance: f64,
    /// N, the number of samples.
    pub n_samples: usize,
}

impl BatchedGradient {
    /// Mean and variance of the per-sample estimates, reduced in sample order (deterministic).
    /// `estimator` names the estimator in errors. Needs N ≥ 2 samples of one dimension d ≥ 1,
    /// all finite.
    pub fn from_samples(estimator: &'static str, samples: &[Vec<f64>]) -> Result<Self, EstimatorError> {
        if samples.len() < 2 {
            return Err(EstimatorError::TooFewSamples { estimator, found: samples.len() });
        }
        let d = samples[0].len();
        for (sample, g) in samples.iter().enumerate() {
            if g.len() != d || d == 0 {
                return Err(EstimatorError::DimensionMismatch { estimator, sample, expected: d, found: g.len() });
            }
            if let Some(coordinate) = g.iter().position(|v| !v.is_finite()) {
                return Err(EstimatorError::NonFinite { estimator, sample, coordinate, value: g[coordinate] });
            }
        }
        let n = samples.len() as f64;
        let mut mean = vec![0.0; d];
        for g in samples {
            mean.iter_mut().zip(g).for_each(|(m, v)| *m += v);
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let sum_sq: f64 = samples.iter().map(|g| squared_distance(g, &mean)).sum();
        Ok(BatchedGradient { mean, variance: sum_sq / (n - 1.0), n_samples: samples.len() })
    }

    /// d, the parameter dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }
}

/// The first-order batched gradient (FoBG) ∇̄^\[1\]F = (1/N) Σᵢ ∇_θ V(s₁ⁱ, wⁱ, θ) (Suh et al.
/// 2022, eq. 5): the mean of per-sample first-order gradients, e.g. one per environment of a
/// SHAC window (the gradient of that environment's share of the loss, times N).
pub fn fobg(per_sample_gradients: &[Vec<f64>]) -> Result<BatchedGradient, EstimatorError> {
    BatchedGradient::from_samples("FoBG", per_sample_gradients)
}

/// ‖v‖₂ over all coordinates (the global norm of a gradient split across layers).
pub fn global_norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// ‖a − b‖₂².
pub(crate) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}
