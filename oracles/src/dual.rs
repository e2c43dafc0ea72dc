//! The dual-number oracle: exact forward-mode derivatives of a [`GenericFunction`].
//!
//! With x = x₀ + ε·u and ε² = 0, f(x) = f(x₀) + ε·J(x₀)·u, so one evaluation on
//! `num_dual::Dual64` gives the Jacobian–vector product exactly, up to the rounding of the
//! forward code itself (Griewank & Walther, *Evaluating Derivatives*, 2nd ed., §3.1).

use nalgebra::DMatrix;
use num_dual::Dual64;

use crate::GenericFunction;

/// The value f(x) and the directional derivative J(x)·u, from one dual evaluation.
pub fn jvp<F: GenericFunction + ?Sized>(f: &F, x: &[f64], u: &[f64]) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(x.len(), f.input_dim(), "jvp: x has the wrong length");
    assert_eq!(u.len(), x.len(), "jvp: u has the wrong length");
    let xd: Vec<Dual64> = x.iter().zip(u).map(|(&xi, &ui)| Dual64::new(xi, ui)).collect();
    let y = f.eval::<Dual64>(&xd);
    assert_eq!(y.len(), f.output_dim(), "jvp: f returned the wrong number of outputs");
    (y.iter().map(|d| d.re).collect(), y.iter().map(|d| d.eps).collect())
}

/// The full Jacobian J(x) ∈ ℝ^{m×n}, column j being J·eⱼ: n dual evaluations.
pub fn jacobian<F: GenericFunction + ?Sized>(f: &F, x: &[f64]) -> DMatrix<f64> {
    let (n, m) = (f.input_dim(), f.output_dim());
    let mut jac = DMatrix::zeros(m, n);
    let mut e = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        let (_, col) = jvp(f, x, &e);
        jac.column_mut(j).copy_from_slice(&col);
        e[j] = 0.0;
    }
    jac
}

/// Jᵀȳ computed column by column from dual JVPs: (Jᵀȳ)ⱼ = ⟨ȳ, J·eⱼ⟩. Returns it with the
/// per-coordinate magnitude Σᵢ |ȳᵢ|·|Jᵢⱼ|, which scales the tolerance for that coordinate.
pub fn transposed_product<F: GenericFunction + ?Sized>(
    f: &F,
    x: &[f64],
    ybar: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = f.input_dim();
    let mut value = vec![0.0; n];
    let mut magnitude = vec![0.0; n];
    let mut e = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        let (_, col) = jvp(f, x, &e);
        value[j] = crate::dot(ybar, &col);
        magnitude[j] = crate::abs_dot(ybar, &col);
        e[j] = 0.0;
    }
    (value, magnitude)
}
