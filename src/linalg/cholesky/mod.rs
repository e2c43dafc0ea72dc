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
//! L·Lᵀ = A up to rounding.

mod factor;
mod solve;

pub use factor::{factor_in_place, factor_vjp, factor_vjp_scratch_len};
pub use solve::{solve_in_place, solve_vjp, solve_vjp_factor};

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
    /// A slice had the wrong length for an n×n matrix or an n-vector.
    #[error("Cholesky: expected {expected} entries, found {found}")]
    DimensionMismatch {
        /// n² or n.
        expected: usize,
        /// The slice's length.
        found: usize,
    },
}

/// Checks that `a` holds an n×n matrix.
fn check_square(a_len: usize, n: usize) -> Result<(), CholeskyError> {
    if a_len == n * n {
        Ok(())
    } else {
        Err(CholeskyError::DimensionMismatch { expected: n * n, found: a_len })
    }
}
