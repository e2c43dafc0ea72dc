//! Layer normalisation over the features of each sample, with a learnable gain and bias, and
//! its adjoint. Follows PyTorch `nn.LayerNorm(width)` (eps = 1e-5, biased variance).
//!
//! Per row x ∈ ℝⁿ:
//! - μ = (1/n) Σ xᵢ, σ² = (1/n) Σ (xᵢ − μ)², r = 1/√(σ² + ε),
//! - x̂ = (x − μ)·r,
//! - y = g ⊙ x̂ + β.
//!
//! Adjoint, for ȳ (one row shown; summed over rows for the parameters):
//! - β̄ += ȳ, ḡ += ȳ ⊙ x̂,
//! - with d = ȳ ⊙ g: x̄ = r·(d − mean(d) − x̂·mean(d ⊙ x̂)).

use crate::scalar::{c, Real};

/// ε in √(σ² + ε), PyTorch's default.
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// The forward pass on a batch of rows of `width` entries: writes y, and the tape's x̂ and
/// r = 1/√(σ² + ε) per row (`rstd`, one entry per row).
pub fn layer_norm_forward<T: Real>(
    x: &[T],
    gain: &[T],
    bias: &[T],
    y: &mut [T],
    x_hat: &mut [T],
    rstd: &mut [T],
) {
    let width = gain.len();
    assert!(width > 0 && bias.len() == width, "layer_norm: gain and bias must have the width");
    assert!(x.len() % width == 0 && y.len() == x.len() && x_hat.len() == x.len());
    assert_eq!(rstd.len(), x.len() / width, "layer_norm: rstd needs one entry per row");
    let inv_n = c::<T>(1.0 / width as f64);
    let rows = x.chunks_exact(width).zip(y.chunks_exact_mut(width));
    for ((x_row, y_row), (xh_row, r)) in rows.zip(x_hat.chunks_exact_mut(width).zip(rstd)) {
        let mut mean = T::zero();
        for v in x_row {
            mean += *v;
        }
        mean *= inv_n;
        let mut var = T::zero();
        for v in x_row {
            let d = *v - mean;
            var += d * d;
        }
        var *= inv_n;
        *r = T::one() / (var + c::<T>(LAYER_NORM_EPS)).sqrt();
        for i in 0..width {
            xh_row[i] = (x_row[i] - mean) * *r;
            y_row[i] = gain[i] * xh_row[i] + bias[i];
        }
    }
}

/// The adjoint: from ȳ writes x̄ into `x_bar` and ADDS ḡ and β̄ into `gain_bar`, `bias_bar`.
pub fn layer_norm_vjp(
    x_hat: &[f64],
    rstd: &[f64],
    gain: &[f64],
    y_bar: &[f64],
    x_bar: &mut [f64],
    gain_bar: &mut [f64],
    bias_bar: &mut [f64],
) {
    let width = gain.len();
    assert!(y_bar.len() == x_hat.len() && x_bar.len() == x_hat.len());
    assert!(gain_bar.len() == width && bias_bar.len() == width);
    let inv_n = 1.0 / width as f64;
    let rows = x_hat.chunks_exact(width).zip(y_bar.chunks_exact(width));
    for ((xh, yb), (xb, r)) in rows.zip(x_bar.chunks_exact_mut(width).zip(rstd)) {
        let mut mean_d = 0.0;
        let mut mean_dx = 0.0;
        for i in 0..width {
            gain_bar[i] += yb[i] * xh[i];
            bias_bar[i] += yb[i];
            let d = yb[i] * gain[i];
            mean_d += d;
            mean_dx += d * xh[i];
        }
        mean_d *= inv_n;
        mean_dx *= inv_n;
        for i in 0..width {
            xb[i] = r * (yb[i] * gain[i] - mean_d - xh[i] * mean_dx);
        }
    }
}
