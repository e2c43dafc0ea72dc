//! H = LᵀL for a matrix with branch-induced sparsity, in place, without fill-in.

use super::{check_square, CholeskyError, TreeSparsity};
use crate::scalar::{lane_reals, Lane, Real};

/// Overwrites the lower triangle of the row-major n×n matrix `a` with L such that A = LᵀL,
/// for a matrix with **branch-induced sparsity** (Featherstone 2008, §6.5, Table 6.3): with
/// λ(k) < k the parent of index k in `tree` (None for a root), A_kl may be nonzero
/// only if one of k, l is an ancestor-or-self of the other. Working from the last row up,
///
/// L_kk = √A_kk,  L_ki = A_ki · (1/L_kk) (i ∈ ancestors of k),  A_ij −= L_ki L_kj (i, j ancestors, j ≤ i),
///
/// touches only the structural entries and creates no fill-in: O(n·d²) for depth d instead of
/// O(n³/3). The joint-space mass matrix of a kinematic tree has this structure with λ the dof
/// parent array. Fails with [`CholeskyError::NonPositivePivot`] at the first non-positive pivot
/// (on the real part, so f64 and dual numbers branch alike). No allocation.
pub fn ltl_factor_in_place<T: Real>(a: &mut [T], tree: &TreeSparsity) -> Result<(), CholeskyError> {
    let mut first = None;
    ltl_factor_lanes(a, tree, |_, e| {
        first.get_or_insert(e);
    })?;
    first.map_or(Ok(()), Err)
}

/// [`ltl_factor_in_place`] on any lane type, lane by lane: every non-positive or non-finite
/// pivot of lane i is reported as `fail(i, NonPositivePivot)` (the first report of a lane is the
/// error its scalar factorisation returns), and that lane goes on with meaningless values while
/// the others are unaffected. Errs only for a structural mismatch.
pub fn ltl_factor_lanes<T: Lane>(a: &mut [T], tree: &TreeSparsity, mut fail: impl FnMut(usize, CholeskyError)) -> Result<(), CholeskyError> {
    let n = tree.len();
    check_square(a.len(), n)?;
    for k in (0..n).rev() {
        let d = a[k * n + k];
        for (lane, v) in lane_reals(d).enumerate() {
            if !(v > 0.0 && v.is_finite()) {
                fail(lane, CholeskyError::NonPositivePivot { index: k, value: v });
            }
        }
        let lkk = d.simd_sqrt();
        a[k * n + k] = lkk;
        let inv = T::one() / lkk;
        // The ancestors of k, nearest first: the ancestors-or-self of anc[p] are anc[p..].
        let anc = tree.ancestors(k);
        let depth = anc.len();
        for &ii in anc {
            a[k * n + ii] *= inv;
        }
        // anc[p0..] is a run of consecutive indices (chains and multi-dof joints make long
        // runs), so there the update is a contiguous, vectorisable axpy.
        let mut p0 = depth.saturating_sub(1);
        while p0 > 0 && anc[p0 - 1] == anc[p0] + 1 {
            p0 -= 1;
        }
        let (head, tail) = a.split_at_mut(k * n);
        let row_k = &tail[..n];
        for (p, &ii) in anc.iter().enumerate() {
            let lki = row_k[ii];
            let row_i = &mut head[ii * n..ii * n + ii + 1];
            if p >= p0 {
                let lo = anc[depth - 1];
                for (x, y) in row_i[lo..=ii].iter_mut().zip(&row_k[lo..=ii]) {
                    *x -= lki * *y;
                }
            } else {
                for &jj in &anc[p..] {
                    row_i[jj] -= lki * row_k[jj];
                }
            }
        }
    }
    Ok(())
}
