//! The linear-algebra layer's oracle adaptors and its entries in `shac check`.

use nalgebra::RealField;
use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
use shac_oracles::{GenericFunction, NamedCheck};

use super::cholesky::{factor_in_place, solve_in_place, solve_vjp};

/// The linear-algebra layer's check for `shac check`: x = A⁻¹b through the factorisation, adjoint
/// with respect to (A's lower triangle, b), on a random 8×8 SPD matrix.
pub fn selfchecks() -> Vec<NamedCheck> {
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
    vec![NamedCheck {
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
