//! # shac-oracles: judges for hand-written gradients
//!
//! Every differentiable piece of `shac` is written as a pair: a forward function generic over
//! the scalar type, and a hand-written adjoint (vector–Jacobian product, VJP) on `f64`. This
//! crate judges such pairs. It knows nothing of `shac`.
//!
//! Two independent oracles give the derivative of the forward function:
//! - [`dual`]: forward-mode dual numbers (`num_dual::Dual64`) run the very same generic code and
//!   return the exact Jacobian–vector product J·u, up to rounding.
//! - [`fd`]: central finite differences, optionally Richardson-extrapolated, each returned with an
//!   estimate of its own error.
//!
//! The [`check`] harness compares them with the adjoint through the dot-product test
//! ⟨ȳ, J·u⟩ = ⟨Jᵀȳ, u⟩ on random u and ȳ. When the numbers disagree it drills down to the
//! single input coordinate (and, for small functions, the Jacobian entry) that is wrong, and
//! prints all three numbers beside the relative error.
//!
//! [`montecarlo`] holds the seeded RNG and the statistics used by the estimator property tests,
//! and `strategies` the proptest strategies for well-conditioned inputs. The statistical tests
//! and the strategies are test code: they, and their crates `statrs` and `proptest`, are built
//! only with the feature `testing`, which the test suites turn on as a dev-dependency, so a
//! release binary links neither. `external` (also test code) finds the original authors' files
//! that some comparison tests read when they are present.
//!
//! ## A first check
//! ```
//! use nalgebra::RealField;
//! use shac_oracles::{check::{dot_product_test, DotOptions}, GenericFunction};
//!
//! /// y = (x0·x1, sin x0)
//! struct F;
//! impl GenericFunction for F {
//!     fn input_dim(&self) -> usize { 2 }
//!     fn output_dim(&self) -> usize { 2 }
//!     fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> { vec![x[0] * x[1], x[0].sin()] }
//! }
//! // Its adjoint: x̄ = Jᵀȳ.
//! let vjp = |x: &[f64], yb: &[f64]| vec![yb[0] * x[1] + yb[1] * x[0].cos(), yb[0] * x[0]];
//! let report = dot_product_test(&F, vjp, &[0.3, -1.2], &[0.5, 0.25], &[1.0, -2.0], &DotOptions::default());
//! assert!(report.is_ok(), "{}", report.unwrap_err());
//! ```

pub mod check;
pub mod dual;
#[cfg(feature = "testing")]
pub mod external;
pub mod fd;
pub mod montecarlo;
#[cfg(feature = "testing")]
pub mod strategies;

pub use check::NamedCheck;

use nalgebra::RealField;

/// A vector function ℝⁿ → ℝᵐ written once, generic over the scalar, so that the dual-number
/// oracle runs exactly the code that `f64` runs.
pub trait GenericFunction {
    /// n, the number of inputs.
    fn input_dim(&self) -> usize;
    /// m, the number of outputs.
    fn output_dim(&self) -> usize;
    /// y = f(x). `x.len()` equals [`input_dim`](Self::input_dim); the result has
    /// [`output_dim`](Self::output_dim) entries.
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T>;

    /// f on `f64`, as the finite-difference oracle sees it.
    fn eval_f64(&self, x: &[f64]) -> Vec<f64> {
        self.eval::<f64>(x)
    }
}

/// ⟨a, b⟩ = Σ aᵢ bᵢ. Panics if the lengths differ (a harness bug, never user input).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: length mismatch");
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Σ |aᵢ|·|bᵢ|: the magnitude of the summands of ⟨a, b⟩, which bounds its rounding error
/// (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1).
pub fn abs_dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "abs_dot: length mismatch");
    a.iter().zip(b).map(|(x, y)| (x * y).abs()).sum()
}
