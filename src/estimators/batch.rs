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
    /// maxᵢ ‖gᵢ‖, the largest per-sample norm (an empirical stand-in for the bound L of the
    /// Bernstein radius, [`crate::estimators::bernstein_epsilon`]).
    pub max_norm: f64,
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
        let max_norm = samples.iter().map(|g| global_norm(g)).fold(0.0, f64::max);
        Ok(BatchedGradient { mean, variance: sum_sq / (n - 1.0), n_samples: samples.len(), max_norm })
    }

    /// d, the parameter dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// σ̂²/N, the variance (trace of the covariance) of the mean ḡ: what the α rule weighs,
    /// since the blend is of the two means (Suh et al. 2022, §4: each estimate with its own N).
    pub fn variance_of_mean(&self) -> f64 {
        self.variance / self.n_samples as f64
    }
}

/// The trace of the covariance of the means ā and b̄ of *paired* samples (aᵢ, bᵢ) drawn
/// together, e.g. the FoBG and the ZoBG of one environment's trajectory:
///
///   ĉ = Σᵢ (aᵢ − ā)·(bᵢ − b̄) / ((N − 1)·N),
///
/// the sample cross-covariance over N, as σ̂²/N is the variance of a mean. Zero in expectation
/// for independent sample sets; the α rule needs it when the sets share their samples.
///
/// Errors: the two sets differ in length or in dimension, or fail [`BatchedGradient::from_samples`].
pub fn mean_covariance(a: &[Vec<f64>], b: &[Vec<f64>]) -> Result<f64, EstimatorError> {
    if a.len() != b.len() {
        return Err(EstimatorError::DimensionMismatch { estimator: "paired samples (count)", sample: 0, expected: a.len(), found: b.len() });
    }
    let (ga, gb) = (BatchedGradient::from_samples("paired samples", a)?, BatchedGradient::from_samples("paired samples", b)?);
    if ga.dim() != gb.dim() {
        return Err(EstimatorError::DimensionMismatch { estimator: "paired samples", sample: 0, expected: ga.dim(), found: gb.dim() });
    }
    let n = a.len() as f64;
    let cross: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.iter().zip(&ga.mean).zip(y.iter().zip(&gb.mean)).map(|((xi, ma), (yi, mb))| (xi - ma) * (yi - mb)).sum::<f64>())
        .sum();
    Ok(cross / ((n - 1.0) * n))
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
