//! The scalar type every forward computation is generic over.
//!
//! Forward code is written once as `fn f<T: Real>(…)`. On `f64` it is the fast path; on
//! `num_dual::Dual64` the same code yields exact directional derivatives, which is how the
//! dual-number oracle checks the hand-written adjoints. num-dual's types implement nalgebra's
//! `RealField`, so `Real` is simply `RealField + Copy`.
//!
//! Code without value branches is written once more generally, as `fn f<T: Lane>(…)`: a
//! [`Lane`] is any of those scalars or [`F64x4`], four f64 lanes in SIMD registers (simba's
//! `WideF64x4` on `wide::f64x4`), which run four environments through the same instructions.
//! Each lane sees exactly the IEEE operations the f64 instantiation performs, in the same order
//! (Rust never contracts a·b + c into an FMA), so lane i of an `F64x4` result is bitwise the f64
//! result on lane i's inputs. A value branch becomes a select ([`select_zero`]); a scalar
//! model function with branches runs lane by lane ([`per_lane`]).

use nalgebra::{ComplexField, RealField, SimdRealField};

/// A real scalar: `f64`, or a dual number carrying derivatives.
pub trait Real: RealField + Copy {}

impl<T: RealField + Copy> Real for T {}

/// A scalar of branch-free code: a [`Real`] (one lane) or [`F64x4`] (four f64 lanes). Its
/// lanes are `Real`s.
pub trait Lane: SimdRealField<Element: Real> + Copy {}

impl<T: SimdRealField<Element: Real> + Copy> Lane for T {}

/// Four f64 lanes (four environments at once).
pub type F64x4 = simba::simd::WideF64x4;

/// An [`F64x4`] from four lanes.
#[inline(always)]
pub fn from_lanes(x: [f64; 4]) -> F64x4 {
    simba::simd::WideF64x4(x.into())
}

/// `value` where `zero_if` is false, zero where it is true, lane by lane (for f64 and dual
/// numbers the branch `if zero_if { 0 } else { value }`).
#[inline(always)]
pub fn select_zero<T: Lane>(zero_if: T::SimdBool, value: T) -> T {
    T::zero().select(zero_if, value)
}

/// f applied to each lane of (a, b, c): for a one-lane scalar simply f(a, b, c). For model
/// functions with value branches (a muscle's force law) inside lane code.
#[inline(always)]
pub fn per_lane<T: Lane>(a: T, b: T, c: T, f: impl Fn(T::Element, T::Element, T::Element) -> T::Element) -> T {
    let mut out = a;
    for i in 0..T::LANES {
        out.replace(i, f(a.extract(i), b.extract(i), c.extract(i)));
    }
    out
}

/// f applied to each lane of x: for a one-lane scalar simply f(x). For the functions whose
/// SIMD forms are not IEEE-exact (sin, cos), so that each lane computes what f64 does.
#[inline(always)]
pub fn map_lane<T: Lane>(x: T, f: impl Fn(T::Element) -> T::Element) -> T {
    let mut out = x;
    for i in 0..T::LANES {
        out.replace(i, f(x.extract(i)));
    }
    out
}

/// (sin x, cos x) lane by lane, each lane by f64's (or the dual number's) own sin and cos:
/// SIMD polynomial forms would not be bitwise f64's.
#[inline(always)]
pub fn sin_cos<T: Lane>(x: T) -> (T, T) {
    (map_lane(x, |v| v.sin()), map_lane(x, |v| v.cos()))
}

/// The real parts of x's lanes, lane by lane (for the checks and branches that run per
/// environment: finite, in contact, limit violated).
#[inline(always)]
pub fn lane_reals<T: Lane>(x: T) -> impl Iterator<Item = f64> {
    (0..T::LANES).map(move |i| re(x.extract(i)))
}

/// For each lane with a non-finite entry in `v` (on the real part): (lane, the index of its first
/// such entry, that entry's value). In lane order.
pub fn non_finite_lanes<T: Lane>(v: &[T]) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
    (0..T::LANES).filter_map(move |lane| v.iter().map(|x| re(x.extract(lane))).enumerate().find(|(_, x)| !x.is_finite()).map(|(index, value)| (lane, index, value)))
}

/// The constant `x` as a `T` (exact for `f64` and for the real part of a dual number).
#[inline(always)]
pub fn c<T: Lane>(x: f64) -> T {
    nalgebra::convert(x)
}

/// The real part of `x` as an `f64`: the value itself for `f64`, the real part of a dual number.
/// For control flow (contact on/off, limit active) that must branch identically on both types.
#[inline(always)]
pub fn re<T: Real>(x: T) -> f64 {
    nalgebra::try_convert::<T, f64>(x).unwrap_or(f64::NAN)
}
