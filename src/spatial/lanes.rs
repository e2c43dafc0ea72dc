//! Values side by side in [`F64x4`] lanes: the packing between the per-environment (f64) states,
//! inputs and tapes and the lane-batched substep that runs four environments at once. Packing
//! and unpacking only move numbers, so lane i of a packed result is bitwise the value it came
//! from.

use nalgebra::SimdValue;

use crate::scalar::{from_lanes, F64x4};

/// A value with a four-lane form.
pub trait Lanes: Copy {
    /// The four-lane form.
    type Packed: Copy;
    /// The value whose lane i is `xs[i]`.
    fn pack(xs: [&Self; 4]) -> Self::Packed;
    /// Lane i of `p`.
    fn lane(p: &Self::Packed, i: usize) -> Self;
}

/// The four lanes of component `get` of `xs`.
#[inline(always)]
fn gather<S>(xs: [&S; 4], get: impl Fn(&S) -> f64) -> F64x4 {
    from_lanes(xs.map(get))
}

impl Lanes for f64 {
    type Packed = F64x4;
    #[inline(always)]
    fn pack(xs: [&f64; 4]) -> F64x4 {
        gather(xs, |x| *x)
    }
    fn lane(p: &F64x4, i: usize) -> f64 {
        p.extract(i)
    }
}

/// A joint's (sin θ, cos θ).
impl Lanes for (f64, f64) {
    type Packed = (F64x4, F64x4);
    #[inline(always)]
    fn pack(xs: [&Self; 4]) -> Self::Packed {
        (gather(xs, |x| x.0), gather(xs, |x| x.1))
    }
    fn lane(p: &Self::Packed, i: usize) -> Self {
        (p.0.extract(i), p.1.extract(i))
    }
}

/// Packs element k of the slice `xs(i)` of each environment i < n (all of one length) into
/// `out[k]` (refilled, its capacity reused).
pub fn pack_slices<'a, S: Lanes + 'a>(n: usize, xs: impl Fn(usize) -> &'a [S], out: &mut Vec<S::Packed>) {
    let [a, b, c, d]: [&[S]; 4] = std::array::from_fn(|i| xs(i.min(n - 1)));
    assert!([b.len(), c.len(), d.len()].iter().all(|&l| l == a.len()), "pack_slices: the slices differ in length");
    out.clear();
    out.extend(a.iter().zip(b).zip(c).zip(d).map(|(((a, b), c), d)| S::pack([a, b, c, d])));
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
