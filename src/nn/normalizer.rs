//! The running mean/std observation normaliser (`utils/running_mean_std.py` in DiffRL).
//!
//! State per feature: mean μ, variance σ², and one shared count n, initially μ = 0, σ² = 1,
//! n = 1e-4. A batch with mean μ_B, biased variance σ²_B and size m is merged with Chan et al.'s
//! parallel update (1979): δ = μ_B − μ, N = n + m,
//! μ ← μ + δ·m/N, σ² ← (σ²·n + σ²_B·m + δ²·n·m/N)/N, n ← N.
//!
//! normalize(x) = (x − μ)/√(σ² + 1e-5), no clipping. SHAC freezes a copy (`clone`) for each
//! rollout window and differentiates through it: the adjoint is x̄ = ȳ/√(σ² + 1e-5).

use serde::{Deserialize, Serialize};

use super::optim::check_entries;
use super::NnError;
use crate::scalar::{c, Real};

/// The initial count (a pseudo-count that keeps the first update well defined).
pub const INITIAL_COUNT: f64 = 1e-4;
/// ε in √(σ² + ε).
pub const NORMALIZER_EPS: f64 = 1e-5;

/// Running per-feature statistics of observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RunningMeanStdState")]
pub struct RunningMeanStd {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
}

/// The serialised form of [`RunningMeanStd`], checked on load.
#[derive(Deserialize)]
struct RunningMeanStdState {
    mean: Vec<f64>,
    var: Vec<f64>,
    count: f64,
}

impl TryFrom<RunningMeanStdState> for RunningMeanStd {
    type Error = NnError;
    fn try_from(s: RunningMeanStdState) -> Result<Self, NnError> {
        let fail = |reason: String| {
            Err(NnError::InconsistentState {
                what: "observation statistics",
                reason,
            })
        };
        if s.mean.len() != s.var.len() {
            return fail(format!(
                "mean has {} entries, var has {}",
                s.mean.len(),
                s.var.len()
            ));
        }
        if !(s.count.is_finite() && s.count > 0.0) {
            return fail(format!(
                "count must be positive and finite, got {}",
                s.count
            ));
        }
        if let Some(j) = s.var.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return fail(format!(
                "var[{j}] = {} is not a finite non-negative number",
                s.var[j]
            ));
        }
        Ok(RunningMeanStd {
            mean: s.mean,
            var: s.var,
            count: s.count,
        })
    }
}

impl RunningMeanStd {
    /// Fresh statistics for `dim` features: mean 0, variance 1, count 1e-4.
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: INITIAL_COUNT,
        }
    }
    /// The feature width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }
    /// The running mean.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }
    /// The running (biased) variance.
    pub fn var(&self) -> &[f64] {
        &self.var
    }
    /// The count n.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// Checks loaded statistics against the observation width `dim`: mean and var of length
    /// `dim`, the mean finite, the variance finite and ≥ 0 (the count is checked on load). A
    /// typed error instead of the shape assertions of [`RunningMeanStd::normalize`].
    pub fn check(&self, dim: usize) -> Result<(), NnError> {
        for (what, x) in [("mean", &self.mean), ("var", &self.var)] {
            if x.len() != dim {
                return Err(NnError::StateLength { what, expected: dim, found: x.len() });
            }
        }
        check_entries("mean", &self.mean, false)?;
        check_entries("var", &self.var, true)
    }

    /// Merges a batch (B×dim, row-major, B ≥ 1) with Chan's parallel update.
    #[track_caller]
    pub fn update(&mut self, batch: &[f64]) {
        let dim = self.dim();
        assert!(
            dim > 0 && batch.len().is_multiple_of(dim) && !batch.is_empty(),
            "RunningMeanStd: bad batch"
        );
        let m = (batch.len() / dim) as f64;
        let total = self.count + m;
        for j in 0..dim {
            let batch_mean = batch.iter().skip(j).step_by(dim).sum::<f64>() / m;
            let batch_var = batch
                .iter()
                .skip(j)
                .step_by(dim)
                .map(|x| (x - batch_mean).powi(2))
                .sum::<f64>()
                / m;
            let delta = batch_mean - self.mean[j];
            let m2 =
                self.var[j] * self.count + batch_var * m + delta * delta * self.count * m / total;
            self.mean[j] += delta * m / total;
            self.var[j] = m2 / total;
        }
        self.count = total;
    }

    /// 1/√(σⱼ² + 1e-5), the normaliser's scale for feature j (and its derivative).
    fn inv_std(&self, j: usize) -> f64 {
        1.0 / (self.var[j] + NORMALIZER_EPS).sqrt()
    }

    /// yⱼ = (xⱼ − μⱼ)/√(σⱼ² + 1e-5) for one entry of feature j, generic over the scalar.
    fn normalize_entry<T: Real>(&self, x: T, j: usize) -> T {
        (x - c::<T>(self.mean[j])) * c::<T>(self.inv_std(j))
    }

    /// y = (x − μ)/√(σ² + 1e-5) for a batch (B×dim), generic over the scalar (oracles' path).
    #[track_caller]
    pub fn normalize_generic<T: Real>(&self, x: &[T]) -> Vec<T> {
        let dim = self.dim();
        assert_eq!(
            x.len() % dim,
            0,
            "RunningMeanStd: input is not a whole number of rows"
        );
        x.iter()
            .enumerate()
            .map(|(i, v)| self.normalize_entry(*v, i % dim))
            .collect()
    }

    /// The same on `f64`, into `out` (B×dim) without allocating.
    #[track_caller]
    pub fn normalize(&self, x: &[f64], out: &mut [f64]) {
        let dim = self.dim();
        assert!(
            x.len().is_multiple_of(dim) && out.len() == x.len(),
            "RunningMeanStd: bad shapes"
        );
        for (i, (y, v)) in out.iter_mut().zip(x).enumerate() {
            *y = self.normalize_entry(*v, i % dim);
        }
    }

    /// The adjoint of [`RunningMeanStd::normalize`] at frozen statistics: x̄ = ȳ/√(σ² + 1e-5).
    #[track_caller]
    pub fn normalize_vjp(&self, y_bar: &[f64], x_bar: &mut [f64]) {
        let dim = self.dim();
        assert!(
            y_bar.len().is_multiple_of(dim) && x_bar.len() == y_bar.len(),
            "RunningMeanStd: bad shapes"
        );
        for (i, (xb, yb)) in x_bar.iter_mut().zip(y_bar).enumerate() {
            *xb = yb * self.inv_std(i % dim);
        }
    }
}
