//! H = LᵀL for a matrix with branch-induced sparsity, in place, without fill-in.

use super::{check_square, CholeskyError};
use crate::scalar::{re, Real};

/// Overwrites the lower triangle of the row-major n×n matrix `a` with L such that A = LᵀL,
/// for a matrix with **branch-induced sparsity** (Featherstone 2008, §6.5, Table 6.3): with
/// `parent[k]` = λ(k) < k the parent of index k in a tree (None for a root), A_kl may be nonzero
/// only if one of k, l is an ancestor-or-self of the other. Working from the last row up,
///
/// L_kk = √A_kk,  L_ki = A_ki / L_kk (i ∈ ancestors of k),  A_ij −= L_ki L_kj (i, j ancestors, j ≤ i),
///
/// touches only the structural entries and creates no fill-in: O(n·d²) for depth d instead of
/// O(n³/3). The joint-space mass matrix of a kinematic tree has this structure with λ the dof
/// parent array. Fails with [`CholeskyError::NonPositivePivot`] at the first non-positive pivot
/// (on the real part, so f64 and dual numbers branch alike).
pub fn ltl_factor_in_place<T: Real>(a: &mut [T], n: usize, parent: &[Option<usize>]) -> Result<(), CholeskyError> {
    check_square(a.len(), n)?;
    super::check_parents(parent, n)?;
    for k in (0..n).rev() {
        let d = a[k * n + k];
        let v = re(d);
        if !(v > 0.0 && v.is_finite()) {
            return Err(CholeskyError::NonPositivePivot { index: k, value: v });
        }
        let lkk = d.sqrt();
        a[k * n + k] = lkk;
        let mut i = parent[k];
        while let Some(ii) = i {
            a[k * n + ii] /= lkk;
            i = parent[ii];
        }
        let mut i = parent[k];
        while let Some(ii) = i {
            let lki = a[k * n + ii];
            let mut j = Some(ii);
            while let Some(jj) = j {
                a[ii * n + jj] -= lki * a[k * n + jj];
                j = parent[jj];
            }
            i = parent[ii];
        }
    }
    Ok(())
}
