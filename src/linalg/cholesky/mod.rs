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

pub use factor::{factor_in_place, factor_vjp, factor_vjp_scratch_len};
pub use ltl_factor::{ltl_factor_in_place, ltl_factor_work_len};
pub use ltl_solve::{ltl_solve_in_place, ltl_solve_vjp};
pub use solve::{solve_in_place, solve_vjp, solve_vjp_factor, solve_vjp_factor_work_len};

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

/// Checks a tree parent array: n entries, each parent smaller than its child.
fn check_parents(parent: &[Option<usize>], n: usize) -> Result<(), CholeskyError> {
    check_vector(parent.len(), n)?;
    for (k, p) in parent.iter().enumerate() {
        if let Some(p) = *p {
            if p >= k {
                return Err(CholeskyError::BadParent { index: k, parent: p });
            }
        }
    }
    Ok(())
}

/// Checks that `a` holds an n×n matrix.
fn check_square(a_len: usize, n: usize) -> Result<(), CholeskyError> {
    if a_len == n * n {
        Ok(())
    } else {
        Err(CholeskyError::DimensionMismatch { expected: n * n, found: a_len })
    }
}

/// The Cholesky layer's check for `shac check`: x = A⁻¹b through the factorisation, adjoint
/// with respect to (A's lower triangle, b), on a random 8×8 SPD matrix.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use nalgebra::RealField;
    use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
    use shac_oracles::GenericFunction;

    const N: usize = 8;
    /// (A lower triangle, row-major n², b) ↦ A⁻¹b; the strict upper triangle is ignored.
    struct Solve;
    impl GenericFunction for Solve {
        fn input_dim(&self) -> usize {
            N * N + N
        }
        fn output_dim(&self) -> usize {
            N
        }
        fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            let mut l = x[..N * N].to_vec();
            factor_in_place(&mut l, N).expect("the check draws SPD matrices");
            let mut b = x[N * N..].to_vec();
            solve_in_place(&l, N, &mut b).expect("sizes match");
            b
        }
    }
    vec![shac_oracles::NamedCheck {
        name: "linalg: Cholesky solve x = A⁻¹b, adjoint w.r.t. (A, b)",
        run: |rng, opts| {
            // A = M Mᵀ/n + ½·1: SPD with O(1) condition number.
            let m = standard_normal_vec(rng, N * N);
            let mut x = vec![0.0; N * N + N];
            for i in 0..N {
                for j in 0..N {
                    let s: f64 = (0..N).map(|k| m[i * N + k] * m[j * N + k]).sum();
                    x[i * N + j] = s / N as f64 + if i == j { 0.5 } else { 0.0 };
                }
            }
            x[N * N..].copy_from_slice(&standard_normal_vec(rng, N));
            let vjp = |x: &[f64], yb: &[f64]| {
                let mut l = x[..N * N].to_vec();
                factor_in_place(&mut l, N).expect("SPD");
                let mut sol = x[N * N..].to_vec();
                solve_in_place(&l, N, &mut sol).expect("sizes match");
                let mut out = vec![0.0; N * N + N];
                let (ab, bb) = out.split_at_mut(N * N);
                solve_vjp(&l, N, &sol, yb, bb, ab).expect("sizes match");
                out
            };
            dot_product_test_random(&Solve, vjp, &x, rng, opts)
        },
    }]
}
