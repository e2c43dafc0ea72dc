//! Smooth objectives whose smoothed gradient is known in closed form.

use super::Objective;
use crate::scalar::{c, Real};

/// f(x) = ½ xᵀAx + bᵀx with A symmetric (row-major d×d). Gaussian smoothing adds only a
/// constant, so ∇F(θ) = ∇f(θ) = Aθ + b.
#[derive(Debug, Clone)]
pub struct Quadratic {
    /// A, symmetric, row-major.
    pub hessian: Vec<f64>,
    /// b.
    pub linear: Vec<f64>,
}

impl Objective for Quadratic {
    fn dim(&self) -> usize {
        self.linear.len()
    }
    fn value<T: Real>(&self, x: &[T]) -> T {
        let d = self.dim();
        let mut f = T::zero();
        for i in 0..d {
            f += c::<T>(self.linear[i]) * x[i];
            for j in 0..d {
                f += c::<T>(0.5 * self.hessian[i * d + j]) * x[i] * x[j];
            }
        }
        f
    }
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let d = self.dim();
        (0..d)
            .map(|i| self.linear[i] + (0..d).map(|j| 0.5 * (self.hessian[i * d + j] + self.hessian[j * d + i]) * x[j]).sum::<f64>())
            .collect()
    }
}

/// f(x) = Σᵢ sin(ω xᵢ). Smoothed with N(0, σ²I): F(θ) = e^{−ω²σ²/2} Σ sin(ω θᵢ), so
/// ∇F(θ)ᵢ = ω e^{−ω²σ²/2} cos(ω θᵢ) ([`Sine::smoothed_gradient`]).
#[derive(Debug, Clone, Copy)]
pub struct Sine {
    /// d.
    pub dim: usize,
    /// ω, rad per unit of x.
    pub frequency: f64,
}

impl Sine {
    /// ∇F(θ) for noise level σ, in closed form.
    pub fn smoothed_gradient(&self, theta: &[f64], sigma: f64) -> Vec<f64> {
        let w = self.frequency;
        let damp = (-0.5 * w * w * sigma * sigma).exp();
        theta.iter().map(|t| w * damp * (w * t).cos()).collect()
    }
}

impl Objective for Sine {
    fn dim(&self) -> usize {
        self.dim
    }
    fn value<T: Real>(&self, x: &[T]) -> T {
        x.iter().fold(T::zero(), |f, v| f + (c::<T>(self.frequency) * *v).sin())
    }
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        x.iter().map(|v| self.frequency * (self.frequency * v).cos()).collect()
    }
}
