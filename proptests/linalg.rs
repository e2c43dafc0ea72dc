//! The linalg layer: Cholesky factor and solve, their adjoints by the dot-product test against
//! both oracles, and the typed errors.

use nalgebra::{DMatrix, RealField};
use proptest::prelude::*;
use rand::Rng;
use shac::linalg::cholesky::{
    factor_in_place, factor_vjp, factor_vjp_scratch_len, ltl_factor_in_place, ltl_solve_in_place, ltl_solve_vjp, TreeSparsity,
    solve_in_place, solve_vjp, solve_vjp_factor, CholeskyError,
};
use shac_oracles::check::{dot_product_test_random, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;

/// The n(n+1)/2 lower-triangle entries, row by row, → a row-major n×n matrix (upper zero).
fn unpack_lower<T: RealField + Copy>(x: &[T], n: usize) -> Vec<T> {
    let mut a = vec![T::zero(); n * n];
    let mut k = 0;
    for i in 0..n {
        for j in 0..=i {
            a[i * n + j] = x[k];
            k += 1;
        }
    }
    a
}
fn pack_lower<T: RealField + Copy>(a: &[T], n: usize) -> Vec<T> {
    (0..n).flat_map(|i| (0..=i).map(move |j| (i, j))).map(|(i, j)| a[i * n + j]).collect()
}
fn tri(n: usize) -> usize {
    n * (n + 1) / 2
}

/// A well-conditioned SPD matrix: M Mᵀ/n + ½·1 (eigenvalues in [½, ½ + O(1)] whp).
fn random_spd(rng: &mut impl Rng, n: usize) -> Vec<f64> {
    let m = DMatrix::from_column_slice(n, n, &standard_normal_vec(rng, n * n));
    let a = &m * m.transpose() / n as f64 + DMatrix::identity(n, n) * 0.5;
    (0..n * n).map(|k| a[(k / n, k % n)]).collect()
}

/// A ↦ L (lower triangles).
struct Factor(usize);
impl GenericFunction for Factor {
    fn input_dim(&self) -> usize {
        tri(self.0)
    }
    fn output_dim(&self) -> usize {
        tri(self.0)
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let mut a = unpack_lower(x, self.0);
        factor_in_place(&mut a, self.0).expect("SPD input");
        pack_lower(&a, self.0)
    }
}

/// (A, b) ↦ A⁻¹b, through the factorisation.
struct SolveA(usize);
impl GenericFunction for SolveA {
    fn input_dim(&self) -> usize {
        tri(self.0) + self.0
    }
    fn output_dim(&self) -> usize {
        self.0
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let n = self.0;
        let mut a = unpack_lower(x, n);
        factor_in_place(&mut a, n).expect("SPD input");
        let mut b = x[tri(n)..].to_vec();
        solve_in_place(&a, n, &mut b).unwrap();
        b
    }
}

/// (L, b) ↦ (L Lᵀ)⁻¹b.
struct SolveL(usize);
impl GenericFunction for SolveL {
    fn input_dim(&self) -> usize {
        tri(self.0) + self.0
    }
    fn output_dim(&self) -> usize {
        self.0
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let n = self.0;
        let l = unpack_lower(x, n);
        let mut b = x[tri(n)..].to_vec();
        solve_in_place(&l, n, &mut b).unwrap();
        b
    }
}

fn factor_adjoint(n: usize, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let mut l = unpack_lower(x, n);
    factor_in_place(&mut l, n).unwrap();
    let mut bar = unpack_lower(yb, n);
    let mut scratch = vec![0.0; factor_vjp_scratch_len(n)];
    factor_vjp(&l, &mut bar, n, &mut scratch).unwrap();
    pack_lower(&bar, n)
}

fn solve_a_adjoint(n: usize, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let mut l = unpack_lower(x, n);
    factor_in_place(&mut l, n).unwrap();
    let mut sol = x[tri(n)..].to_vec();
    solve_in_place(&l, n, &mut sol).unwrap();
    let mut bb = vec![0.0; n];
    let mut ab = vec![0.0; n * n];
    solve_vjp(&l, n, &sol, yb, &mut bb, &mut ab).unwrap();
    let mut out = pack_lower(&ab, n);
    out.extend(bb);
    out
}

fn solve_l_adjoint(n: usize, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let l = unpack_lower(x, n);
    let mut sol = x[tri(n)..].to_vec();
    solve_in_place(&l, n, &mut sol).unwrap();
    let mut bb = vec![0.0; n];
    let mut ab = vec![0.0; n * n];
    solve_vjp(&l, n, &sol, yb, &mut bb, &mut ab).unwrap();
    let mut lb = vec![0.0; n * n];
    let mut work = vec![0.0; 2 * n];
    solve_vjp_factor(&l, n, &sol, &bb, &mut lb, &mut work).unwrap();
    let mut out = pack_lower(&lb, n);
    out.extend(bb);
    out
}

/// A random tree over n indices (parent[k] < k or a root) and a random A = LᵀL with L
/// tree-structured (L_ki ≠ 0 only for i an ancestor-or-self of k), diag L ∈ [0.5, 1.5], so A
/// has branch-induced sparsity and is SPD.
fn random_tree_spd(rng: &mut impl Rng, n: usize) -> (Vec<Option<usize>>, Vec<f64>, Vec<f64>) {
    let parent: Vec<Option<usize>> =
        (0..n).map(|k| if k == 0 || rng.random_range(0.0..1.0) < 0.2 { None } else { Some(rng.random_range(0..k)) }).collect();
    let mut l = vec![0.0; n * n];
    for k in 0..n {
        l[k * n + k] = rng.random_range(0.5..1.5);
        let mut i = parent[k];
        while let Some(ii) = i {
            l[k * n + ii] = rng.random_range(-0.5..0.5);
            i = parent[ii];
        }
    }
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..n).map(|k| l[k * n + i] * l[k * n + j]).sum();
        }
    }
    (parent, l, a)
}

/// The tree 0 ← 1 (two indices, 1's parent 0).
fn tree_of_two() -> TreeSparsity {
    TreeSparsity::new(&[None, Some(0)]).unwrap()
}

/// (A lower, b) ↦ A⁻¹b through the tree factorisation LᵀL.
struct SolveTree(TreeSparsity);
impl GenericFunction for SolveTree {
    fn input_dim(&self) -> usize {
        tri(self.0.len()) + self.0.len()
    }
    fn output_dim(&self) -> usize {
        self.0.len()
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let n = self.0.len();
        let mut a = unpack_lower(x, n);
        ltl_factor_in_place(&mut a, &self.0).expect("SPD input");
        let mut b = x[tri(n)..].to_vec();
        ltl_solve_in_place(&a, &self.0, &mut b).unwrap();
        b
    }
}

fn solve_tree_adjoint(tree: &TreeSparsity, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let n = tree.len();
    let mut l = unpack_lower(x, n);
    ltl_factor_in_place(&mut l, tree).unwrap();
    let mut sol = x[tri(n)..].to_vec();
    ltl_solve_in_place(&l, tree, &mut sol).unwrap();
    let (mut bb, mut ab) = (vec![0.0; n], vec![0.0; n * n]);
    ltl_solve_vjp(&l, tree, &sol, yb, &mut bb, &mut ab).unwrap();
    let mut out = pack_lower(&ab, n);
    out.extend(bb);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The factor, the solve with respect to (A, b) and the solve with respect to (L, b) pass the
    /// dot-product test against both oracles, for n = 1…12.
    #[test]
    fn adjoints_pass_dot_product_test(s in seed(), n in 1usize..=12) {
        let mut rng = seeded_rng(s);
        let opts = DotOptions::default();
        let a = random_spd(&mut rng, n);
        let x = pack_lower(&a, n);
        dot_product_test_random(&Factor(n), |x: &[f64], yb: &[f64]| factor_adjoint(n, x, yb), &x, &mut rng, &opts)?;
        let mut xb = x.clone();
        xb.extend(standard_normal_vec(&mut rng, n));
        dot_product_test_random(&SolveA(n), |x: &[f64], yb: &[f64]| solve_a_adjoint(n, x, yb), &xb, &mut rng, &opts)?;
        let mut l = a.clone();
        factor_in_place(&mut l, n).unwrap();
        let mut xl = pack_lower(&l, n);
        xl.extend_from_slice(&xb[tri(n)..]);
        dot_product_test_random(&SolveL(n), |x: &[f64], yb: &[f64]| solve_l_adjoint(n, x, yb), &xl, &mut rng, &opts)?;
    }

    /// The two routes to Ā agree: solve_vjp's −sym(b̄xᵀ) equals factor_vjp(solve_vjp_factor(·)),
    /// and L Lᵀ reproduces A. Tolerance: both are O(n³) rounding on O(1)-conditioned matrices
    /// (cond ≤ ~10 here), 1e-11 relative to the largest entry.
    #[test]
    fn factor_reproduces_and_routes_agree(s in seed(), n in 1usize..=12) {
        let mut rng = seeded_rng(s);
        let a = random_spd(&mut rng, n);
        let mut l = a.clone();
        factor_in_place(&mut l, n).unwrap();
        let amax = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            for j in 0..=i {
                let llt: f64 = (0..=j).map(|k| l[i * n + k] * l[j * n + k]).sum();
                prop_assert!((llt - a[i * n + j]).abs() <= 1e-13 * amax * n as f64);
            }
        }
        let mut x = standard_normal_vec(&mut rng, n);
        solve_in_place(&l, n, &mut x).unwrap();
        let xbar = standard_normal_vec(&mut rng, n);
        let (mut bb, mut ab) = (vec![0.0; n], vec![0.0; n * n]);
        solve_vjp(&l, n, &x, &xbar, &mut bb, &mut ab).unwrap();
        let mut lb = vec![0.0; n * n];
        solve_vjp_factor(&l, n, &x, &bb, &mut lb, &mut vec![0.0; 2 * n]).unwrap();
        factor_vjp(&l, &mut lb, n, &mut vec![0.0; n * n]).unwrap();
        let scale = ab.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            for j in 0..=i {
                prop_assert!((lb[i * n + j] - ab[i * n + j]).abs() <= 1e-11 * scale, "Ā({i},{j}): {} vs {}", lb[i*n+j], ab[i*n+j]);
            }
        }
    }

    /// A matrix with a non-positive leading minor is rejected at that pivot, never with a panic.
    #[test]
    fn indefinite_matrix_names_its_pivot(s in seed(), n in 2usize..=8, k in 0usize..8) {
        let k = k % n;
        let mut rng = seeded_rng(s);
        // diag(1, …, 1, −1 at k, 1, …): the first non-positive pivot is exactly k.
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = if i == k { -rng.random_range(0.0..1.0) } else { 1.0 };
        }
        match factor_in_place(&mut a, n) {
            Err(CholeskyError::NonPositivePivot { index, .. }) => prop_assert_eq!(index, k),
            other => prop_assert!(false, "expected NonPositivePivot at {k}, got {other:?}"),
        }
        prop_assert_eq!(factor_in_place(&mut vec![1.0; n * n + 1], n), Err(CholeskyError::DimensionMismatch { expected: n * n, found: n * n + 1 }));
    }

    /// The tree factorisation recovers the structured L exactly (it is unique), its solve agrees
    /// with the dense one, its adjoint passes the dot-product test against both oracles, and the
    /// tree's packed ancestor lists are the parent chains.
    /// Tolerances: O(n·d) rounding on O(1) numbers with cond(A) ≤ ~10², 1e-12 and 1e-11 relative.
    #[test]
    fn tree_factorisation(s in seed(), n in 1usize..=16) {
        let mut rng = seeded_rng(s);
        let (parent, l_true, a) = random_tree_spd(&mut rng, n);
        let tree = TreeSparsity::new(&parent).unwrap();
        let mut l = a.clone();
        ltl_factor_in_place(&mut l, &tree).unwrap();
        for k in 0..n {
            prop_assert!((l[k * n + k] - l_true[k * n + k]).abs() <= 1e-12 * n as f64);
            let mut chain = Vec::new();
            let mut i = parent[k];
            while let Some(ii) = i {
                prop_assert!((l[k * n + ii] - l_true[k * n + ii]).abs() <= 1e-12 * n as f64);
                chain.push(ii);
                i = parent[ii];
            }
            // The packed ancestor list is the parent chain, nearest first.
            prop_assert_eq!(tree.ancestors(k), &chain[..]);
        }
        let b = standard_normal_vec(&mut rng, n);
        let (mut x_tree, mut x_dense) = (b.clone(), b.clone());
        ltl_solve_in_place(&l, &tree, &mut x_tree).unwrap();
        let mut ld = a.clone();
        factor_in_place(&mut ld, n).unwrap();
        solve_in_place(&ld, n, &mut x_dense).unwrap();
        let xmax = x_dense.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            prop_assert!((x_tree[k] - x_dense[k]).abs() <= 1e-11 * xmax, "x[{k}]: {} vs {}", x_tree[k], x_dense[k]);
        }
        let mut x = pack_lower(&a, n);
        x.extend(b);
        let f = SolveTree(tree.clone());
        dot_product_test_random(&f, |x: &[f64], yb: &[f64]| solve_tree_adjoint(&tree, x, yb), &x, &mut rng, &DotOptions::default())?;
        prop_assert_eq!(TreeSparsity::new(&[None, Some(1)]), Err(CholeskyError::BadParent { index: 1, parent: 1 }));
        prop_assert_eq!(ltl_factor_in_place(&mut [1.0; 5], &tree_of_two()), Err(CholeskyError::DimensionMismatch { expected: 4, found: 5 }));
    }
}
