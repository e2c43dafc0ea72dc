//! The exponential linear unit with α = 1, elementwise, and its adjoint.
//!
//! elu(z) = z for z > 0, eᶻ − 1 otherwise (PyTorch `nn.ELU()`, α = 1). With α = 1 the function
//! is C¹: both one-sided derivatives are 1 at z = 0.
//!
//! Adjoint, written in terms of the OUTPUT h = elu(z) so the tape need not keep z:
//! elu′(z) = 1 for h > 0, and eᶻ = h + 1 otherwise.

use crate::scalar::{re, Real};

/// elu(z) = z (z > 0) or expm1(z) (z ≤ 0). Branches on the real part, identically on f64 and
/// dual numbers.
#[inline]
pub fn elu<T: Real>(z: T) -> T {
    if re(z) > 0.0 {
        z
    } else {
        z.exp_m1()
    }
}

/// Applies [`elu`] in place to every entry.
pub fn elu_in_place<T: Real>(z: &mut [T]) {
    for v in z.iter_mut() {
        *v = elu(*v);
    }
}

/// The derivative elu′(z) from the output h = elu(z): 1 for h > 0, h + 1 = eᶻ otherwise.
#[inline]
pub fn elu_derivative_from_output(h: f64) -> f64 {
    if h > 0.0 {
        1.0
    } else {
        h + 1.0
    }
}

/// The adjoint in place: turns h̄ (the cotangent of the outputs `h`) into z̄ = h̄ ⊙ elu′(z).
pub fn elu_vjp_in_place(h: &[f64], grad: &mut [f64]) {
    assert_eq!(h.len(), grad.len(), "elu_vjp: length mismatch");
    for (g, hv) in grad.iter_mut().zip(h) {
        *g *= elu_derivative_from_output(*hv);
    }
}
