//! The Heaviside step and its soft (ramp) version (Suh et al. 2022, §3; alpha_gradient
//! `examples/simple_discontinuous`, `examples/simple_continuous`).

use super::Objective;
use crate::scalar::{c, re, Real};

/// H(x) = 1 if every xᵢ ≥ 0, else 0 (the "all" version), on ℝᵈ. Its pointwise gradient is 0
/// everywhere it exists, so the FoBG is identically 0, while the smoothed objective
/// F(θ) = E H(θ + w) has, in 1-D, the gradient φ_σ(θ) = exp(−θ²/2σ²)/(σ√(2π)). Suh's sweep:
/// θ ∈ [−1.5, 1.5], σ = 0.2, N = 10 000.
#[derive(Debug, Clone, Copy)]
pub struct Heaviside {
    /// d.
    pub dim: usize,
}

impl Objective for Heaviside {
    fn dim(&self) -> usize {
        self.dim
    }
    fn value<T: Real>(&self, x: &[T]) -> T {
        if x.iter().all(|v| re(*v) >= 0.0) { T::one() } else { T::zero() }
    }
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        vec![0.0; x.len()]
    }
}

/// H̄(x) = −1 for x ≤ −δ/2, 2x/δ for |x| < δ/2, +1 for x ≥ δ/2, on ℝ: continuous and
/// Lipschitz (slope 2/δ), so the FoBG is unbiased, but for narrow δ few samples land on the ramp
/// and the FoBG shows "empirical bias" at small N. Suh: δ = 0.4, σ = 0.1, N = 100; AHAC:
/// δ = 0.005, σ = 0.1.
#[derive(Debug, Clone, Copy)]
pub struct SoftHeaviside {
    /// δ, the width of the ramp.
    pub width: f64,
}

impl Objective for SoftHeaviside {
    fn dim(&self) -> usize {
        1
    }
    fn value<T: Real>(&self, x: &[T]) -> T {
        let half = 0.5 * self.width;
        match re(x[0]) {
            v if v <= -half => -T::one(),
            v if v >= half => T::one(),
            _ => x[0] * c::<T>(2.0 / self.width),
        }
    }
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let inside = x[0].abs() < 0.5 * self.width;
        vec![if inside { 2.0 / self.width } else { 0.0 }]
    }
}
