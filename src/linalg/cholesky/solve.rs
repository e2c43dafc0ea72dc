//! x = A⁻¹b = L⁻ᵀL⁻¹b, in place, and its adjoints (with respect to b and A, or to b and L).

use super::{check_square, check_vector, CholeskyError};
use crate::scalar::Real;

/// Overwrites b with x = (L·Lᵀ)⁻¹ b: forward substitution L y = b, then back substitution
/// Lᵀ x = y (Golub & Van Loan §4.2). Reads only L's lower triangle. O(2n²) flops, no allocation.
pub fn solve_in_place<T: Real>(l: &[T], n: usize, b: &mut [T]) -> Result<(), CholeskyError> {
    check_square(l.len(), n)?;
    check_vector(b.len(), n)?;
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    Ok(())
}

/// Adjoint of x = A⁻¹b with respect to b and A (Giles 2008, §2.3.1): writes b̄ = A⁻¹x̄ into
/// `b_bar` and **adds** the cotangent of A's lower triangle, from the full Ā = −b̄xᵀ made
/// symmetric (A is symmetric, so only the symmetric part of a perturbation is admissible):
///
/// Ā_ij += −(b̄_i x_j + b̄_j x_i) for i > j,  Ā_ii += −b̄_i x_i,
///
/// into the lower triangle of `a_bar`, so that the cotangents of several solves with one cached
/// factor accumulate. This equals [`solve_vjp_factor`] followed by
/// [`factor_vjp`](super::factor_vjp), and costs O(n²).
pub fn solve_vjp(
    l: &[f64],
    n: usize,
    x: &[f64],
    x_bar: &[f64],
    b_bar: &mut [f64],
    a_bar: &mut [f64],
) -> Result<(), CholeskyError> {
    check_vector(x.len(), n)?;
    check_vector(x_bar.len(), n)?;
    check_square(a_bar.len(), n)?;
    b_bar.copy_from_slice(x_bar);
    solve_in_place(l, n, b_bar)?;
    for i in 0..n {
        for j in 0..i {
            a_bar[i * n + j] -= b_bar[i] * x[j] + b_bar[j] * x[i];
        }
        a_bar[i * n + i] -= b_bar[i] * x[i];
    }
    Ok(())
}

/// Scratch (number of f64) that [`solve_vjp_factor`] needs: 2n.
pub fn solve_vjp_factor_work_len(n: usize) -> usize {
    2 * n
}

/// Adjoint of x = (L Lᵀ)⁻¹b with respect to L, given b̄ = A⁻¹x̄ (from [`solve_vjp`]): **adds**
///
/// L̄ += −tril(b̄ (Lᵀx)ᵀ + x (Lᵀb̄)ᵀ)
///
/// to the lower triangle of `l_bar`. Derivation: dx = −A⁻¹(dL Lᵀ + L dLᵀ)x, so
/// ⟨x̄, dx⟩ = −⟨b̄ (Lᵀx)ᵀ + x (Lᵀb̄)ᵀ, dL⟩ over the lower triangle. O(n²); `work` holds
/// [`solve_vjp_factor_work_len`]`(n)` numbers.
pub fn solve_vjp_factor(
    l: &[f64],
    n: usize,
    x: &[f64],
    b_bar: &[f64],
    l_bar: &mut [f64],
    work: &mut [f64],
) -> Result<(), CholeskyError> {
    check_square(l.len(), n)?;
    check_square(l_bar.len(), n)?;
    check_vector(x.len(), n)?;
    check_vector(b_bar.len(), n)?;
    check_vector(work.len(), 2 * n)?;
    let (y, z) = work.split_at_mut(n);
    for j in 0..n {
        let (mut sy, mut sz) = (0.0, 0.0);
        for k in j..n {
            sy += l[k * n + j] * x[k];
            sz += l[k * n + j] * b_bar[k];
        }
        y[j] = sy;
        z[j] = sz;
    }
    for i in 0..n {
        for j in 0..=i {
            l_bar[i * n + j] -= b_bar[i] * y[j] + x[i] * z[j];
        }
    }
    Ok(())
}
