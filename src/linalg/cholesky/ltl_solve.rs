//! x = (LᵀL)⁻¹b for a tree-sparse factor, in place, and its adjoint.

use super::{check_square, check_vector, CholeskyError, TreeSparsity};
use crate::scalar::Lane;

/// Overwrites b with x = (LᵀL)⁻¹b for L from [`ltl_factor_in_place`](super::ltl_factor_in_place)
/// over the same `tree` (Featherstone 2008, Table 6.4): Lᵀy = b from the last row up
/// (y_k = b_k/L_kk, then b_i −= L_ki y_k for the ancestors i of k), then L x = y from the first
/// row down (x_k = (y_k − Σ_{i ∈ anc(k)} L_ki x_i)/L_kk). O(n·d), no allocation.
pub fn ltl_solve_in_place<T: Lane>(l: &[T], tree: &TreeSparsity, b: &mut [T]) -> Result<(), CholeskyError> {
    let n = tree.len();
    check_square(l.len(), n)?;
    check_vector(b.len(), n)?;
    for k in (0..n).rev() {
        let row = &l[k * n..k * n + k + 1];
        let y = b[k] / row[k];
        b[k] = y;
        for &i in tree.ancestors(k) {
            b[i] -= row[i] * y;
        }
    }
    for k in 0..n {
        let row = &l[k * n..k * n + k + 1];
        let mut s = b[k];
        for &i in tree.ancestors(k) {
            s -= row[i] * b[i];
        }
        b[k] = s / row[k];
    }
    Ok(())
}

/// Adjoint of x = A⁻¹b for a tree-sparse A factored by
/// [`ltl_factor_in_place`](super::ltl_factor_in_place), as a function of b and of A's structural
/// lower-triangle entries: writes b̄ = A⁻¹x̄ and **adds** Ā_kk −= b̄_k x_k,
/// Ā_ki −= b̄_k x_i + b̄_i x_k (i an ancestor of k) — the structural entries of −sym(b̄xᵀ) (the
/// same formula as [`solve_vjp`](super::solve_vjp); the others are not inputs). O(n·d).
pub fn ltl_solve_vjp<T: Lane>(
    l: &[T],
    tree: &TreeSparsity,
    x: &[T],
    x_bar: &[T],
    b_bar: &mut [T],
    a_bar: &mut [T],
) -> Result<(), CholeskyError> {
    let n = tree.len();
    check_vector(x.len(), n)?;
    check_vector(x_bar.len(), n)?;
    check_square(a_bar.len(), n)?;
    b_bar.copy_from_slice(x_bar);
    ltl_solve_in_place(l, tree, b_bar)?;
    for k in 0..n {
        a_bar[k * n + k] -= b_bar[k] * x[k];
        for &i in tree.ancestors(k) {
            a_bar[k * n + i] -= b_bar[k] * x[i] + b_bar[i] * x[k];
        }
    }
    Ok(())
}
