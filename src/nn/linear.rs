//! The affine layer y = x·Wᵀ + b on a batch, and its adjoint.
//!
//! Shapes (row-major throughout, as PyTorch's `nn.Linear`): the batch `x` is B×n_in (row b is
//! one sample), `weight` is n_out×n_in, `bias` has n_out entries, `y` is B×n_out.
//!
//! Adjoint, for a cotangent ȳ (B×n_out):
//! - x̄ = ȳ·W (B×n_in),
//! - W̄ += ȳᵀ·x (n_out×n_in),
//! - b̄ += Σ_b ȳ_b.

use faer::{Accum, MatMut, MatRef, Par};

use super::float::NetFloat;
use crate::scalar::{c, Real};

/// y_bo = bias_o + Σᵢ weight_oi·x_bi, generic over the scalar (the oracle's path).
///
/// The batch size is `x.len() / n_in`. Source: the definition of `torch.nn.Linear`.
#[track_caller]
pub fn linear_forward<T: Real>(
    weight: &[T],
    bias: &[T],
    x: &[T],
    y: &mut [T],
    n_in: usize,
    n_out: usize,
) {
    check_shapes(weight.len(), bias.len(), x.len(), y.len(), n_in, n_out);
    for (x_row, y_row) in x.chunks_exact(n_in).zip(y.chunks_exact_mut(n_out)) {
        for ((y_o, w_row), b_o) in y_row.iter_mut().zip(weight.chunks_exact(n_in)).zip(bias) {
            let mut acc = *b_o;
            for (w, xi) in w_row.iter().zip(x_row) {
                acc += *w * *xi;
            }
            *y_o = acc;
        }
    }
}

/// The same y = x·Wᵀ + b with a faer GEMM (the fast path, on `f64` or `f32`). Equal to
/// [`linear_forward`] up to the rounding of a reordered sum (tested in `proptests/nn.rs`).
#[track_caller]
pub fn linear_forward_gemm<E: NetFloat>(
    weight: &[E],
    bias: &[E],
    x: &[E],
    y: &mut [E],
    n_in: usize,
    n_out: usize,
) {
    check_shapes(weight.len(), bias.len(), x.len(), y.len(), n_in, n_out);
    let batch = x.len() / n_in;
    for y_row in y.chunks_exact_mut(n_out) {
        y_row.copy_from_slice(bias);
    }
    let x_m = MatRef::from_row_major_slice(x, batch, n_in);
    let w_m = MatRef::from_row_major_slice(weight, n_out, n_in);
    let y_m = MatMut::from_row_major_slice_mut(y, batch, n_out);
    faer::linalg::matmul::matmul(y_m, Accum::Add, x_m, w_m.transpose(), c::<E>(1.0), Par::Seq);
}

/// The adjoint of the affine layer at input `x` for the cotangent `y_bar` (B×n_out):
/// writes x̄ = ȳ·W into `x_bar` when given, and ADDS W̄ = ȳᵀ·x to `weight_bar` and
/// b̄ = Σ_b ȳ_b to `bias_bar`.
#[allow(clippy::too_many_arguments)]
#[track_caller]
pub fn linear_vjp<E: NetFloat>(
    weight: &[E],
    x: &[E],
    y_bar: &[E],
    x_bar: Option<&mut [E]>,
    weight_bar: &mut [E],
    bias_bar: &mut [E],
    n_in: usize,
    n_out: usize,
) {
    check_shapes(
        weight.len(),
        bias_bar.len(),
        x.len(),
        y_bar.len(),
        n_in,
        n_out,
    );
    assert_eq!(
        weight_bar.len(),
        weight.len(),
        "linear_vjp: weight_bar has the wrong length"
    );
    if let Some(x_bar) = &x_bar {
        assert_eq!(
            x_bar.len(),
            x.len(),
            "linear_vjp: x_bar has the wrong length"
        );
    }
    let batch = x.len() / n_in;
    let x_m = MatRef::from_row_major_slice(x, batch, n_in);
    let yb_m = MatRef::from_row_major_slice(y_bar, batch, n_out);
    let w_m = MatRef::from_row_major_slice(weight, n_out, n_in);
    let input_bar = || {
        if let Some(x_bar) = x_bar {
            let xb_m = MatMut::from_row_major_slice_mut(x_bar, batch, n_in);
            faer::linalg::matmul::matmul(xb_m, Accum::Replace, yb_m, w_m, c::<E>(1.0), Par::Seq);
        }
    };
    let mut weights_bar = || {
        let wb_m = MatMut::from_row_major_slice_mut(weight_bar, n_out, n_in);
        faer::linalg::matmul::matmul(wb_m, Accum::Add, yb_m.transpose(), x_m, c::<E>(1.0), Par::Seq);
        for yb_row in y_bar.chunks_exact(n_out) {
            for (bb, yb) in bias_bar.iter_mut().zip(yb_row) {
                *bb += *yb;
            }
        }
    };
    // The two products are independent: on a large layer they run as two rayon tasks, so a
    // single chunk (the actor's batch of N ≤ 256 rows) keeps both cores busy. Each is the same
    // sequential GEMM either way, so results do not depend on whether the join runs in parallel.
    if batch * n_in * n_out >= PARALLEL_MIN_MACS {
        rayon::join(input_bar, weights_bar);
    } else {
        input_bar();
        weights_bar();
    }
}

/// The multiply–adds of one of [`linear_vjp`]'s two products from which it runs them as two
/// rayon tasks: 2¹⁶ take about 4 µs at the GEMMs' rate here (about 31 GFLOP/s), several times
/// a join's cost, while the critic's output layer (B×64×1) stays below it. A rough bound, not a
/// tuned one.
const PARALLEL_MIN_MACS: usize = 1 << 16;

#[track_caller]
fn check_shapes(w: usize, b: usize, x: usize, y: usize, n_in: usize, n_out: usize) {
    assert!(
        n_in > 0 && n_out > 0,
        "linear layer: widths must be positive"
    );
    assert_eq!(w, n_in * n_out, "linear layer: weight must be n_out×n_in");
    assert_eq!(b, n_out, "linear layer: bias must have n_out entries");
    assert_eq!(x % n_in, 0, "linear layer: x is not a whole number of rows");
    assert_eq!(y, (x / n_in) * n_out, "linear layer: y must be B×n_out");
}
