//! The scalar type every forward computation is generic over.
//!
//! Forward code is written once as `fn f<T: Real>(…)`. On `f64` it is the fast path; on
//! `num_dual::Dual64` the same code yields exact directional derivatives, which is how the
//! dual-number oracle checks the hand-written adjoints. num-dual's types implement nalgebra's
//! `RealField`, so `Real` is simply `RealField + Copy`.

use nalgebra::RealField;

/// A real scalar: `f64`, or a dual number carrying derivatives.
pub trait Real: RealField + Copy {}

impl<T: RealField + Copy> Real for T {}

/// The constant `x` as a `T` (exact for `f64` and for the real part of a dual number).
#[inline(always)]
pub fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// The real part of `x` as an `f64`: the value itself for `f64`, the real part of a dual number.
/// For control flow (contact on/off, limit active) that must branch identically on both types.
#[inline(always)]
pub fn re<T: Real>(x: T) -> f64 {
    nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN)
}
