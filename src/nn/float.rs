//! The two floating-point types the networks' fast path runs on: `f64`, the default, and `f32`,
//! the precision DiffRL trains its networks in (PyTorch's default dtype), which SHAC's critic
//! fit can use (`critic_precision = "f32"`): a faer GEMM on f32 does twice the multiply–adds
//! per AVX2 instruction that one on f64 does.
//!
//! The generic forward passes (`forward_generic::<T: Real>`) stay the reference; the fast path
//! on f32 is held to them by the bounds of `proptests/nn.rs`.

use faer::traits::ComplexField as FaerField;

use super::elu::{expm1_nonpositive, expm1f_nonpositive};
use crate::scalar::Real;

/// A scalar of the networks' fast path: [`Real`] arithmetic, faer's GEMM, and a vectorisable
/// eᶻ − 1 for ELU ([`expm1_nonpositive`], [`expm1f_nonpositive`]).
pub trait NetFloat: Real + FaerField + Default + Send + Sync + 'static {
    /// eᶻ − 1 for z ≤ 0, branch-free so that a loop over it vectorises (see
    /// [`expm1_nonpositive`]).
    fn expm1_nonpositive(self) -> Self;
    /// The nearest value of this type to `x`.
    fn round_from_f64(x: f64) -> Self;
    /// This value as an `f64` (exact).
    fn widen(self) -> f64;
}

impl NetFloat for f64 {
    #[inline(always)]
    fn expm1_nonpositive(self) -> f64 {
        expm1_nonpositive(self)
    }
    #[inline(always)]
    fn round_from_f64(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn widen(self) -> f64 {
        self
    }
}

impl NetFloat for f32 {
    #[inline(always)]
    fn expm1_nonpositive(self) -> f32 {
        expm1f_nonpositive(self)
    }
    #[inline(always)]
    fn round_from_f64(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn widen(self) -> f64 {
        self as f64
    }
}
