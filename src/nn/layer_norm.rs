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
#[track_caller]
pub fn layer_norm_forward<T: Real>(
    x: &[T],
    gain: &[T],
    bias: &[T],
    y: &mut [T],
    x_hat: &mut [T],
    rstd: &mut [T],
) {
    let width = gain.len();
    assert!(
        width > 0 && bias.len() == width,
        "layer_norm: gain and bias must have the width"
    );
    assert!(x.len().is_multiple_of(width) && y.len() == x.len() && x_hat.len() == x.len());
    assert_eq!(
        rstd.len(),
        x.len() / width,
        "layer_norm: rstd needs one entry per row"
    );
    let inv_n = c::<T>(1.0 / width as f64);
    let rows = x.chunks_exact(width).zip(y.chunks_exact_mut(width));
    for ((x_row, y_row), (xh_row, r)) in rows.zip(x_hat.chunks_exact_mut(width).zip(rstd)) {
        let mean = sum_by(x_row, |v| v) * inv_n;
        let var = sum_by(x_row, |v| (v - mean) * (v - mean)) * inv_n;
        *r = T::one() / (var + c::<T>(LAYER_NORM_EPS)).sqrt();
        for (((xh, y), v), (g, b)) in xh_row
            .iter_mut()
            .zip(y_row)
            .zip(x_row)
            .zip(gain.iter().zip(bias))
        {
            *xh = (*v - mean) * *r;
            *y = *g * *xh + *b;
        }
    }
}

/// Σᵢ f(vᵢ) with four interleaved partial sums (lanes i mod 4), combined pairwise: a
/// reduction the compiler can vectorise, unlike one running sum. Same order on every scalar.
#[inline(always)]
fn sum_by<T: Real>(v: &[T], f: impl Fn(T) -> T) -> T {
    let mut acc = [T::zero(); 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for ch in chunks {
        for (a, x) in acc.iter_mut().zip(ch) {
            *a += f(*x);
        }
    }
    let mut total = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for x in rest {
        total += f(*x);
    }
    total
}

/// The adjoint: from ȳ writes x̄ into `x_bar` and ADDS ḡ and β̄ into `gain_bar`, `bias_bar`.
#[track_caller]
pub fn layer_norm_vjp<T: Real>(
    x_hat: &[T],
    rstd: &[T],
    gain: &[T],
    y_bar: &[T],
    x_bar: &mut [T],
    gain_bar: &mut [T],
    bias_bar: &mut [T],
) {
    let width = gain.len();
    assert!(y_bar.len() == x_hat.len() && x_bar.len() == x_hat.len());
    assert!(gain_bar.len() == width && bias_bar.len() == width);
    let inv_n = c::<T>(1.0 / width as f64);
    let rows = x_hat.chunks_exact(width).zip(y_bar.chunks_exact(width));
    for ((xh, yb), (xb, r)) in rows.zip(x_bar.chunks_exact_mut(width).zip(rstd)) {
        // ḡ, β̄ and d = ȳ ⊙ g in one sweep of the row; d is formed in x̄ (overwritten below).
        let params_bar = gain_bar.iter_mut().zip(bias_bar.iter_mut());
        for ((((gb, bb), d), y), (x, g)) in params_bar.zip(xb.iter_mut()).zip(yb).zip(xh.iter().zip(gain)) {
            *gb += *y * *x;
            *bb += *y;
            *d = *y * *g;
        }
        let mean_d = sum_by(xb, |d| d) * inv_n;
        let mean_dx = sum_by_pair(xb, xh) * inv_n;
        for (d, x) in xb.iter_mut().zip(xh) {
            *d = *r * (*d - mean_d - *x * mean_dx);
        }
    }
}

/// Σᵢ aᵢbᵢ with four interleaved partial sums, as [`sum_by`].
#[inline(always)]
fn sum_by_pair<T: Real>(a: &[T], b: &[T]) -> T {
    let mut acc = [T::zero(); 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut total = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        total += *x * *y;
    }
    total
}
