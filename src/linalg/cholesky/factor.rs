//! A = L·Lᵀ, in place, and its adjoint.

use super::{check_square, CholeskyError};
use crate::scalar::{re, Real};

/// Overwrites the lower triangle of the row-major n×n matrix `a` (holding A's lower triangle)
/// with its Cholesky factor L (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 4.2.1,
/// row-oriented):
///
/// L_jj = √(A_jj − Σ_{k<j} L_jk²),  L_ij = (A_ij − Σ_{k<j} L_ik L_jk) / L_jj  (i > j).
///
/// Fails with [`CholeskyError::NonPositivePivot`] at the first pivot that is not positive, on
/// the real part, so that f64 and dual numbers branch alike. O(n³/3) flops, no allocation.
pub fn factor_in_place<T: Real>(a: &mut [T], n: usize) -> Result<(), CholeskyError> {
    check_square(a.len(), n)?;
    for i in 0..n {
        let (head, tail) = a.split_at_mut(i * n);
        let row_i = &mut tail[..n];
        for j in 0..i {
            let s = row_i[j] - dot(&row_i[..j], &head[j * n..j * n + j]);
            row_i[j] = s / head[j * n + j];
        }
        let s = row_i[i] - dot(&row_i[..i], &row_i[..i]);
        let v = re(s);
        if !(v > 0.0 && v.is_finite()) {
            return Err(CholeskyError::NonPositivePivot { index: i, value: v });
        }
        row_i[i] = s.sqrt();
    }
    Ok(())
}

/// Σ xₖyₖ with four independent partial sums (summed in a fixed order, so the result is
/// deterministic), which hides the add latency of a single running sum.
#[inline(always)]
fn dot<T: Real>(x: &[T], y: &[T]) -> T {
    let mut acc = [T::zero(); 4];
    let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        acc[0] += a[0] * b[0];
        acc[1] += a[1] * b[1];
        acc[2] += a[2] * b[2];
        acc[3] += a[3] * b[3];
    }
    for (a, b) in xr.iter().zip(yr) {
        acc[0] += *a * *b;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Scratch (number of f64) that [`factor_vjp`] needs for an n×n factor: n².
pub fn factor_vjp_scratch_len(n: usize) -> usize {
    n * n
}

/// Adjoint of [`factor_in_place`]: given L and the cotangent L̄ (lower triangle of `bar`),
/// overwrites the lower triangle of `bar` with Ā (the cotangent of A's lower triangle, see the
/// module doc). With Φ(X) = the lower triangle of X with its diagonal halved (Murray 2016, eq. 10):
///
/// S = L⁻ᵀ Φ(Lᵀ L̄) L⁻¹,  Ā_ij = S_ij + S_ji (i > j),  Ā_ii = S_ii.
///
/// Derivation: dA = dL Lᵀ + L dLᵀ gives L⁻¹dL = Φ(L⁻¹ dA L⁻ᵀ), so ⟨L̄, dL⟩ = ⟨Φ(LᵀL̄), L⁻¹dA L⁻ᵀ⟩
/// = ⟨S, dA⟩. O(n³) flops; `scratch` must hold [`factor_vjp_scratch_len`]`(n)` numbers.
pub fn factor_vjp(l: &[f64], bar: &mut [f64], n: usize, scratch: &mut [f64]) -> Result<(), CholeskyError> {
    check_square(l.len(), n)?;
    check_square(bar.len(), n)?;
    check_square(scratch.len(), n)?;
    let p = scratch;
    // P = Φ(Lᵀ L̄): P_ij = Σ_{k ≥ i} L_ki L̄_kj for i ≥ j (both factors lower triangular).
    for i in 0..n {
        for j in 0..n {
            p[i * n + j] = if j > i {
                0.0
            } else {
                let mut s = 0.0;
                for k in i..n {
                    s += l[k * n + i] * bar[k * n + j];
                }
                if i == j {
                    0.5 * s
                } else {
                    s
                }
            };
        }
    }
    // Y = L⁻ᵀ P, column by column (back substitution with Lᵀ), in place.
    for j in 0..n {
        for i in (0..n).rev() {
            let mut s = p[i * n + j];
            for k in i + 1..n {
                s -= l[k * n + i] * p[k * n + j];
            }
            p[i * n + j] = s / l[i * n + i];
        }
    }
    // S = Y L⁻¹, row by row: each row r solves Lᵀ zᵀ = Y_rᵀ, in place.
    for r in 0..n {
        for i in (0..n).rev() {
            let mut s = p[r * n + i];
            for k in i + 1..n {
                s -= l[k * n + i] * p[r * n + k];
            }
            p[r * n + i] = s / l[i * n + i];
        }
    }
    for i in 0..n {
        for j in 0..i {
            bar[i * n + j] = p[i * n + j] + p[j * n + i];
        }
        bar[i * n + i] = p[i * n + i];
    }
    Ok(())
}
