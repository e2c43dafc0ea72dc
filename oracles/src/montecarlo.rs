//! Monte-Carlo helpers for the statistical property tests.
//!
//! Every statistical test in the project draws from a seeded RNG ([`seeded_rng`]) and states its
//! false-failure probability. The tests here are large-sample z-tests: by the central limit
//! theorem the standardised mean difference is approximately N(0, 1), so a test that fails
//! when |z| > Φ⁻¹(1 − p/2) fails with probability ≈ p when the null hypothesis holds. The
//! tests and the normal quantile (from `statrs`) need the feature `testing`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
#[cfg(feature = "testing")]
use statrs::distribution::{ContinuousCDF, Normal};

/// The project's reproducible RNG stream for tests: ChaCha8 from a 64-bit seed.
pub fn seeded_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The sample mean ḡ = (1/N) Σ gᵢ of vector samples. Panics on an empty or ragged sample set.
pub fn mean_vector(samples: &[Vec<f64>]) -> Vec<f64> {
    assert!(!samples.is_empty(), "mean_vector: no samples");
    let d = samples[0].len();
    let mut m = vec![0.0; d];
    for s in samples {
        assert_eq!(s.len(), d, "mean_vector: ragged samples");
        for (mi, si) in m.iter_mut().zip(s) {
            *mi += si;
        }
    }
    let n = samples.len() as f64;
    m.iter_mut().for_each(|v| *v /= n);
    m
}

/// The trace of the sample covariance, σ̂² = Σᵢ ‖gᵢ − ḡ‖² / (N − 1): the "variance" of a
/// vector estimator in Suh et al. (2022), `compute_variance_norm`. Needs N ≥ 2.
pub fn trace_variance(samples: &[Vec<f64>]) -> f64 {
    assert!(samples.len() >= 2, "trace_variance: needs at least two samples");
    let m = mean_vector(samples);
    let ss: f64 = samples
        .iter()
        .map(|s| s.iter().zip(&m).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
        .sum();
    ss / (samples.len() as f64 - 1.0)
}

/// Mean, unbiased variance s² (with N − 1) and standard error s/√N of scalar samples.
#[derive(Clone, Copy, Debug)]
pub struct Summary {
    /// The sample mean.
    pub mean: f64,
    /// The unbiased sample variance.
    pub variance: f64,
    /// The standard error of the mean, √(s²/N).
    pub std_error: f64,
    /// N.
    pub count: usize,
}

/// Summary statistics of scalar samples (N ≥ 2).
pub fn summarize(samples: &[f64]) -> Summary {
    assert!(samples.len() >= 2, "summarize: needs at least two samples");
    let n = samples.len() as f64;
    let mean = samples.iter().sum::<f64>() / n;
    let variance = samples.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    Summary { mean, variance, std_error: (variance / n).sqrt(), count: samples.len() }
}

/// Φ⁻¹(p), the standard normal quantile.
#[cfg(feature = "testing")]
pub fn normal_quantile(p: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0, "normal_quantile: p must lie in (0, 1)");
    Normal::standard().inverse_cdf(p)
}

/// The two-sided normal confidence interval mean ± Φ⁻¹(1 − (1−c)/2)·SE at confidence c.
#[cfg(feature = "testing")]
pub fn confidence_interval(samples: &[f64], confidence: f64) -> (f64, f64) {
    let s = summarize(samples);
    let z = normal_quantile(1.0 - (1.0 - confidence) / 2.0);
    (s.mean - z * s.std_error, s.mean + z * s.std_error)
}

/// The result of a mean test.
#[cfg(feature = "testing")]
#[derive(Clone, Copy, Debug)]
pub struct MeanTest {
    /// The standardised statistic.
    pub z: f64,
    /// The threshold Φ⁻¹(1 − p/2).
    pub threshold: f64,
    /// |z| ≤ threshold: the null hypothesis (equal means) is not rejected.
    pub passed: bool,
}

/// Welch's large-sample z-test that two independent samples have the same mean:
/// z = (x̄_a − x̄_b)/√(s_a²/N_a + s_b²/N_b). With `false_failure_prob` = p it fails with
/// probability ≈ p when the means are equal (asymptotically, by the CLT).
#[cfg(feature = "testing")]
pub fn two_sample_mean_test(a: &[f64], b: &[f64], false_failure_prob: f64) -> MeanTest {
    let (sa, sb) = (summarize(a), summarize(b));
    let se = (sa.std_error.powi(2) + sb.std_error.powi(2)).sqrt();
    z_test((sa.mean - sb.mean) / se.max(f64::MIN_POSITIVE), false_failure_prob)
}

/// The one-sample z-test that the mean of `a` equals `mu0`, failing with probability ≈ p when
/// it does.
#[cfg(feature = "testing")]
pub fn one_sample_mean_test(a: &[f64], mu0: f64, false_failure_prob: f64) -> MeanTest {
    let s = summarize(a);
    z_test((s.mean - mu0) / s.std_error.max(f64::MIN_POSITIVE), false_failure_prob)
}

#[cfg(feature = "testing")]
fn z_test(z: f64, p: f64) -> MeanTest {
    let threshold = normal_quantile(1.0 - p / 2.0);
    MeanTest { z, threshold, passed: z.abs() <= threshold }
}
