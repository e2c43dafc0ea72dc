//! The harness catches planted wrong adjoints and names the wrong coordinate.
//!
//! Three mutations of correct adjoints: a dropped term, a transposed Jacobian and a sign error.
//! For each, the dot-product test must fail with `FailureKind::AdjointVsDual`, and the report
//! must name exactly the input coordinates the mutation corrupts. The correct adjoints must
//! pass on the same inputs, so the failures come from the mutations alone.

use nalgebra::RealField;
use proptest::prelude::*;
use shac_oracles::check::{
    compare_jacobians, dot_product_test, dot_product_test_random, DotOptions, FailureKind,
};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{seed, symmetric_vec};
use shac_oracles::GenericFunction;

/// f(x) = (x₀x₁ + sin x₂, x₁² − x₀x₂, exp(x₂)/4).
struct Smooth;
impl GenericFunction for Smooth {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        3
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let q: T = nalgebra::convert(0.25);
        vec![x[0] * x[1] + x[2].sin(), x[1] * x[1] - x[0] * x[2], x[2].exp() * q]
    }
}

/// The correct adjoint Jᵀȳ.
fn smooth_vjp(x: &[f64], y: &[f64]) -> Vec<f64> {
    vec![
        y[0] * x[1] - y[1] * x[2],
        y[0] * x[0] + y[1] * 2.0 * x[1],
        y[0] * x[2].cos() - y[1] * x[0] + y[2] * 0.25 * x[2].exp(),
    ]
}

/// Mutation 1, a dropped term: ∂f₁/∂x₂ = −x₀ is missing from x̄₂.
fn dropped_term_vjp(x: &[f64], y: &[f64]) -> Vec<f64> {
    let mut g = smooth_vjp(x, y);
    g[2] += y[1] * x[0];
    g
}

/// Mutation 3, a sign error in x̄₁.
fn sign_error_vjp(x: &[f64], y: &[f64]) -> Vec<f64> {
    let mut g = smooth_vjp(x, y);
    g[1] = -g[1];
    g
}

/// f(x) = A·x with a non-symmetric A (A₀₁ = 2, A₁₀ = 0): only coordinates 0 and 1 differ
/// between Aᵀȳ and Aȳ.
struct Linear;
const A: [[f64; 3]; 3] = [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 3.0]];
impl GenericFunction for Linear {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        3
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        (0..3)
            .map(|i| (0..3).fold(T::zero(), |s, j| s + x[j] * nalgebra::convert::<f64, T>(A[i][j])))
            .collect()
    }
}
fn linear_vjp(_: &[f64], y: &[f64]) -> Vec<f64> {
    (0..3).map(|j| (0..3).map(|i| A[i][j] * y[i]).sum()).collect()
}
/// Mutation 2, the transposed Jacobian: A·ȳ instead of Aᵀ·ȳ.
fn transposed_vjp(_: &[f64], y: &[f64]) -> Vec<f64> {
    (0..3).map(|i| (0..3).map(|j| A[i][j] * y[j]).sum()).collect()
}

/// Inputs bounded away from the points where a mutation happens to vanish: x₀ ≠ 0 for the
/// dropped term, nonzero ȳ components for the others.
fn away_from_zero(n: usize) -> impl Strategy<Value = Vec<f64>> {
    symmetric_vec(n, 2.0).prop_map(|v| v.into_iter().map(|a| if a.abs() < 0.25 { a + 0.5 } else { a }).collect())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn correct_adjoints_pass(x in symmetric_vec(3, 2.0), s in seed()) {
        let mut rng = seeded_rng(s);
        dot_product_test_random(&Smooth, smooth_vjp, &x, &mut rng, &DotOptions::default())?;
        dot_product_test_random(&Linear, linear_vjp, &x, &mut rng, &DotOptions::default())?;
    }

    #[test]
    fn dropped_term_is_caught(x in away_from_zero(3), u in away_from_zero(3), y in away_from_zero(3)) {
        let err = dot_product_test(&Smooth, dropped_term_vjp, &x, &u, &y, &DotOptions::default()).unwrap_err();
        prop_assert_eq!(err.kind, FailureKind::AdjointVsDual);
        prop_assert_eq!(err.inputs(), vec![2]);
        prop_assert!(err.to_string().contains("the adjoint disagrees"));
    }

    #[test]
    fn sign_error_is_caught(x in away_from_zero(3), u in away_from_zero(3), y in away_from_zero(3)) {
        // x̄₁ = ȳ₀x₀ + 2ȳ₁x₁ can vanish; then the sign error is invisible and the test would be
        // asserting nothing about it.
        prop_assume!(smooth_vjp(&x, &y)[1].abs() > 1e-3);
        let err = dot_product_test(&Smooth, sign_error_vjp, &x, &u, &y, &DotOptions::default()).unwrap_err();
        prop_assert_eq!(err.kind, FailureKind::AdjointVsDual);
        prop_assert_eq!(err.inputs(), vec![1]);
    }

    #[test]
    fn transposed_jacobian_is_caught(x in away_from_zero(3), u in away_from_zero(3), y in away_from_zero(3)) {
        // Aᵀȳ − Aȳ = (−2ȳ₁, 2ȳ₀, 0): wrong in coordinates 0 and 1 only.
        let err = dot_product_test(&Linear, transposed_vjp, &x, &u, &y, &DotOptions::default());
        // The scalar ⟨Aȳ − Aᵀȳ, u⟩ = 2(ȳ₁u₀ − ȳ₀u₁) may vanish by accident; then the drill-down
        // is not reached, and that case is covered by the Jacobian comparison below.
        prop_assume!((y[1] * u[0] - y[0] * u[1]).abs() > 1e-3);
        let err = err.unwrap_err();
        prop_assert_eq!(err.kind, FailureKind::AdjointVsDual);
        let mut inputs = err.inputs();
        inputs.sort();
        prop_assert_eq!(inputs, vec![0, 1]);
    }
}

/// The full-Jacobian comparison names the exact entries (output, input) of a transposed
/// Jacobian: (0, 1) and (1, 0).
#[test]
fn jacobian_compare_names_entries() {
    let x = [0.5, -1.0, 2.0];
    assert_eq!(compare_jacobians(&Linear, linear_vjp, &x, &DotOptions::default()).unwrap(), 9);
    let err = compare_jacobians(&Linear, transposed_vjp, &x, &DotOptions::default()).unwrap_err();
    assert_eq!(err.kind, FailureKind::AdjointVsDual);
    let mut named: Vec<(Option<usize>, usize)> = err.entries.iter().map(|e| (e.output, e.input)).collect();
    named.sort();
    assert_eq!(named, vec![(Some(0), 1), (Some(1), 0)]);
    let text = err.to_string();
    assert!(text.contains("output") && text.contains("rel. err"), "report:\n{text}");
}

/// A function whose derivative is zero everywhere makes any dot-product test vacuous; the
/// harness refuses to pass it.
#[test]
fn vacuous_test_is_refused() {
    struct Constant;
    impl GenericFunction for Constant {
        fn input_dim(&self) -> usize {
            2
        }
        fn output_dim(&self) -> usize {
            1
        }
        fn eval<T: RealField + Copy>(&self, _: &[T]) -> Vec<T> {
            vec![T::one()]
        }
    }
    let err = dot_product_test(&Constant, |_, _| vec![0.0, 0.0], &[1.0, 2.0], &[1.0, 1.0], &[1.0], &DotOptions::default())
        .unwrap_err();
    assert_eq!(err.kind, FailureKind::Vacuous);
}

/// A forward function that computes something different on duals than on f64 (here: it drops
/// a term on f64 by branching on the type) is reported as a dual/finite-difference mismatch,
/// even when the adjoint matches the dual.
#[test]
fn dual_fd_mismatch_is_reported() {
    struct TypeDependent;
    impl GenericFunction for TypeDependent {
        fn input_dim(&self) -> usize {
            2
        }
        fn output_dim(&self) -> usize {
            1
        }
        fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
            let on_f64 = std::any::type_name::<T>() == "f64";
            vec![if on_f64 { x[0] * x[0] } else { x[0] * x[0] + x[1] }]
        }
    }
    let vjp = |x: &[f64], y: &[f64]| vec![2.0 * x[0] * y[0], y[0]];
    let err = dot_product_test(&TypeDependent, vjp, &[1.0, 1.0], &[0.5, 1.0], &[1.0], &DotOptions::default())
        .unwrap_err();
    assert_eq!(err.kind, FailureKind::DualVsFiniteDifference);
    assert_eq!(err.inputs(), vec![1]);
}
