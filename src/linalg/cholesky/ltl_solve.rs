//! x = (LᵀL)⁻¹b for a tree-sparse factor, in place, and its adjoint.

use super::{check_square, check_vector, CholeskyError};
use crate::scalar::Real;

/// Overwrites b with x = (LᵀL)⁻¹b for L from [`ltl_factor_in_place`](super::ltl_factor_in_place)
/// (Featherstone 2008, Table 6.4): Lᵀy = b from the last row up (y_k = b_k/L_kk, then
/// b_i −= L_ki y_k for the ancestors i of k), then L x = y from the first row down
/// (x_k = (y_k − Σ_{i ∈ anc(k)} L_ki x_i)/L_kk). O(n·d), no allocation.
pub fn ltl_solve_in_place<T: Real>(l: &[T], n: usize, parent: &[Option<usize>], b: &mut [T]) -> Result<(), CholeskyError> {
    check_square(l.len(), n)?;
    check_vector(b.len(), n)?;
    super::check_parents(parent, n)?;
    for k in (0..n).rev() {
        let y = b[k] / l[k * n + k];
        b[k] = y;
        let mut i = parent[k];
        while let Some(ii) = i {
            b[ii] -= l[k * n + ii] * y;
            i = parent[ii];
        }
    }
    for k in 0..n {
        let mut s = b[k];
        let mut i = parent[k];
        while let Some(ii) = i {
            s -= l[k * n + ii] * b[ii];
            i = parent[ii];
        }
        b[k] = s / l[k * n + k];
    }
    Ok(())
}

/// Adjoint of x = A⁻¹b for a tree-sparse A factored by
/// [`ltl_factor_in_place`](super::ltl_factor_in_place), as a function of b and of A's structural
/// lower-triangle entries: writes b̄ = A⁻¹x̄ and **adds** Ā_kk −= b̄_k x_k,
/// Ā_ki −= b̄_k x_i + b̄_i x_k (i an ancestor of k) — the structural entries of −sym(b̄xᵀ) (the
/// same formula as [`solve_vjp`](super::solve_vjp); the others are not inputs). O(n·d).
pub fn ltl_solve_vjp(
    l: &[f64],
    n: usize,
    parent: &[Option<usize>],
    x: &[f64],
    x_bar: &[f64],
    b_bar: &mut [f64],
    a_bar: &mut [f64],
) -> Result<(), CholeskyError> {
    check_vector(x.len(), n)?;
    check_vector(x_bar.len(), n)?;
    check_square(a_bar.len(), n)?;
    b_bar.copy_from_slice(x_bar);
    ltl_solve_in_place(l, n, parent, b_bar)?;
    for k in 0..n {
        a_bar[k * n + k] -= b_bar[k] * x[k];
        let mut i = parent[k];
        while let Some(ii) = i {
            a_bar[k * n + ii] -= b_bar[k] * x[ii] + b_bar[ii] * x[k];
            i = parent[ii];
        }
    }
    Ok(())
}
