//! Up to four values of a spatial type side by side in [`F64x4`] lanes: the packing between the
//! per-environment (f64) data and a lane-batched stage that runs four environments at once.
//! Packing and unpacking only move numbers, so lane i of a packed result is bitwise the value it
//! came from.

use nalgebra::{Matrix3, SimdValue, Vector3};

use super::{Force, Motion, SpatialInertia, Transform};
use crate::scalar::{from_lanes, F64x4};

/// A value with a four-lane form.
pub trait Lanes: Copy {
    /// The four-lane form.
    type Packed: Copy;
    /// The value whose lane i is `xs[i]`; with fewer than four values the last one fills the
    /// remaining lanes (their results are not read back).
    fn pack(xs: &[&Self]) -> Self::Packed;
    /// Lane i of `p`.
    fn lane(p: &Self::Packed, i: usize) -> Self;
    /// Sets lane i of `p` to `x`.
    fn set_lane(p: &mut Self::Packed, i: usize, x: &Self);
}

/// The four lanes of component `get` of `xs` (the last value repeated to fill).
#[inline(always)]
fn gather<S>(xs: &[&S], get: impl Fn(&S) -> f64) -> F64x4 {
    let at = |i: usize| get(xs[i.min(xs.len() - 1)]);
    from_lanes([at(0), at(1), at(2), at(3)])
}

impl Lanes for f64 {
    type Packed = F64x4;
    fn pack(xs: &[&f64]) -> F64x4 {
        gather(xs, |x| *x)
    }
    fn lane(p: &F64x4, i: usize) -> f64 {
        p.extract(i)
    }
    fn set_lane(p: &mut F64x4, i: usize, x: &f64) {
        p.replace(i, *x);
    }
}

impl Lanes for Vector3<f64> {
    type Packed = Vector3<F64x4>;
    fn pack(xs: &[&Self]) -> Self::Packed {
        Vector3::from_fn(|r, _| gather(xs, |x| x[r]))
    }
    fn lane(p: &Self::Packed, i: usize) -> Self {
        p.map(|x| x.extract(i))
    }
    fn set_lane(p: &mut Self::Packed, i: usize, x: &Self) {
        p.iter_mut().zip(x.iter()).for_each(|(p, x)| p.replace(i, *x));
    }
}

impl Lanes for Transform<f64> {
    type Packed = Transform<F64x4>;
    fn pack(xs: &[&Self]) -> Self::Packed {
        Transform {
            rot: Matrix3::from_fn(|r, c| gather(xs, |x| x.rot[(r, c)])),
            pos: Vector3::from_fn(|r, _| gather(xs, |x| x.pos[r])),
        }
    }
    fn lane(p: &Self::Packed, i: usize) -> Self {
        Transform { rot: p.rot.map(|x| x.extract(i)), pos: Lanes::lane(&p.pos, i) }
    }
    fn set_lane(p: &mut Self::Packed, i: usize, x: &Self) {
        p.rot.iter_mut().zip(x.rot.iter()).for_each(|(p, x)| p.replace(i, *x));
        Lanes::set_lane(&mut p.pos, i, &x.pos);
    }
}

impl Lanes for SpatialInertia<f64> {
    type Packed = SpatialInertia<F64x4>;
    fn pack(xs: &[&Self]) -> Self::Packed {
        SpatialInertia {
            mass: gather(xs, |x| x.mass),
            h: Vector3::from_fn(|r, _| gather(xs, |x| x.h[r])),
            rot_inertia: Matrix3::from_fn(|r, c| gather(xs, |x| x.rot_inertia[(r, c)])),
        }
    }
    fn lane(p: &Self::Packed, i: usize) -> Self {
        SpatialInertia { mass: p.mass.extract(i), h: Lanes::lane(&p.h, i), rot_inertia: p.rot_inertia.map(|x| x.extract(i)) }
    }
    fn set_lane(p: &mut Self::Packed, i: usize, x: &Self) {
        p.mass.replace(i, x.mass);
        Lanes::set_lane(&mut p.h, i, &x.h);
        p.rot_inertia.iter_mut().zip(x.rot_inertia.iter()).for_each(|(p, x)| p.replace(i, *x));
    }
}

impl Lanes for (f64, f64) {
    type Packed = (F64x4, F64x4);
    fn pack(xs: &[&Self]) -> Self::Packed {
        (gather(xs, |x| x.0), gather(xs, |x| x.1))
    }
    fn lane(p: &Self::Packed, i: usize) -> Self {
        (p.0.extract(i), p.1.extract(i))
    }
    fn set_lane(p: &mut Self::Packed, i: usize, x: &Self) {
        p.0.replace(i, x.0);
        p.1.replace(i, x.1);
    }
}

macro_rules! six_vector_lanes {
    ($t:ident) => {
        impl Lanes for $t<f64> {
            type Packed = $t<F64x4>;
            fn pack(xs: &[&Self]) -> Self::Packed {
                $t {
                    ang: Vector3::from_fn(|r, _| gather(xs, |x| x.ang[r])),
                    lin: Vector3::from_fn(|r, _| gather(xs, |x| x.lin[r])),
                }
            }
            fn lane(p: &Self::Packed, i: usize) -> Self {
                $t { ang: Lanes::lane(&p.ang, i), lin: Lanes::lane(&p.lin, i) }
            }
            fn set_lane(p: &mut Self::Packed, i: usize, x: &Self) {
                Lanes::set_lane(&mut p.ang, i, &x.ang);
                Lanes::set_lane(&mut p.lin, i, &x.lin);
            }
        }
    };
}

six_vector_lanes!(Motion);
six_vector_lanes!(Force);

/// Packs element k of the slice `xs(i)` of each environment i < n (all of one length) into
/// `out[k]` (refilled, its capacity reused).
pub fn pack_slices<'a, S: Lanes + 'a>(n: usize, xs: impl Fn(usize) -> &'a [S], out: &mut Vec<S::Packed>) {
    let slices: [&[S]; 4] = std::array::from_fn(|i| xs(i.min(n - 1)));
    out.clear();
    out.extend((0..slices[0].len()).map(|k| S::pack(&slices.map(|s| &s[k]))));
}

/// Writes lane i of `packed[k]` into `out[k]`.
pub fn unpack_lane<S: Lanes>(packed: &[S::Packed], i: usize, out: &mut [S]) {
    for (dst, p) in out.iter_mut().zip(packed) {
        *dst = S::lane(p, i);
    }
}

/// Appends lane i of each of `packed` to `out`.
pub fn extend_lane<S: Lanes>(packed: &[S::Packed], i: usize, out: &mut Vec<S>) {
    out.extend(packed.iter().map(|p| S::lane(p, i)));
}
