//! The Cholesky factorisation A = L·Lᵀ of a symmetric positive-definite matrix, its solve, and
//! the adjoints of both (Murray, "Differentiation of the Cholesky decomposition", 2016;
//! Giles, "An extended collection of matrix derivative results", 2008, §2.3.1).
//!
//! **Storage.** An n×n matrix is a row-major slice of n² numbers, entry (i, j) at `i·n + j`.
//! Only the lower triangle (j ≤ i) of A is read, and only the lower triangle of L is written;
//! the strict upper triangle is left as it was. So A is treated as a function of its lower
//! triangle, and every cotangent Ā below is the cotangent of those n(n+1)/2 numbers, stored in
//! the lower triangle: for a symmetric G = ∂ℓ/∂A (as a full symmetric matrix),
//! Ā_ij = G_ij + G_ji for i > j and Ā_ii = G_ii.
//!
//! **Invariant of a factor.** L is lower triangular with a strictly positive diagonal and
//! L·Lᵀ = A up to rounding ([`factor_in_place`], dense), or LᵀL = A ([`ltl_factor_in_place`],
//! for the branch-induced sparsity of a kinematic tree's mass matrix: no fill-in, O(n·d²)).

mod factor;
mod ltl_factor;
mod ltl_solve;
mod solve;
mod tree;

pub use factor::{factor_in_place, factor_vjp, factor_vjp_scratch_len};
pub use ltl_factor::{ltl_factor_in_place, ltl_factor_lanes};
pub use ltl_solve::{ltl_solve_in_place, ltl_solve_vjp};
pub use solve::{solve_in_place, solve_vjp, solve_vjp_factor, solve_vjp_factor_work_len};
pub use tree::TreeSparsity;

/// Why a factorisation failed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum CholeskyError {
    /// The pivot A_jj − Σₖ L_jk² at `index` was not positive (or not finite): the matrix is not
    /// positive definite to working precision.
    #[error("Cholesky: pivot {index} is {value:e}, not positive: the matrix is not positive definite")]
    NonPositivePivot {
        /// The row/column j of the failing pivot.
        index: usize,
        /// The pivot's value (its real part).
        value: f64,
    },
    /// A tree parent array names an index that is not smaller than its child's.
    #[error("Cholesky: parent {parent} of index {index} does not precede it")]
    BadParent {
        /// The child index.
        index: usize,
        /// Its parent.
        parent: usize,
    },
    /// A slice had the wrong length for an n×n matrix or an n-vector.
    #[error("Cholesky: expected {expected} entries, found {found}")]
    DimensionMismatch {
        /// n² or n.
        expected: usize,
        /// The slice's length.
        found: usize,
    },
}

/// Checks that `len` is n.
fn check_vector(len: usize, n: usize) -> Result<(), CholeskyError> {
    if len == n {
        Ok(())
    } else {
        Err(CholeskyError::DimensionMismatch { expected: n, found: len })
    }
}

/// Checks that `a` holds an n×n matrix.
fn check_square(a_len: usize, n: usize) -> Result<(), CholeskyError> {
    if a_len == n * n {
        Ok(())
    } else {
        Err(CholeskyError::DimensionMismatch { expected: n * n, found: a_len })
    }
}
