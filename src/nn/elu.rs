//! The exponential linear unit with α = 1, elementwise, and its adjoint.
//!
//! elu(z) = z for z > 0, eᶻ − 1 otherwise (PyTorch `nn.ELU()`, α = 1). With α = 1 the function
//! is C¹: both one-sided derivatives are 1 at z = 0.
//!
//! Adjoint, written in terms of the OUTPUT h = elu(z) so the tape need not keep z:
//! elu′(z) = 1 for h > 0, and eᶻ = h + 1 otherwise.
//!
//! The fast path [`elu_in_place_fast`] (on `f64` or `f32`) evaluates eᶻ − 1 with
//! [`expm1_nonpositive`], a branch-free expm1 that the compiler vectorises: the C library's
//! `expm1`, a scalar call, took 30% of a critic forward + VJP (perf, Ant critic, batch 2048). It
//! agrees with `f64::exp_m1` to a few ulp (tested), so the fast path equals the generic one to
//! rounding.

use super::float::NetFloat;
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

/// The same with the vectorisable [`NetFloat::expm1_nonpositive`] (the fast path). On x86-64
/// with AVX2 it runs the same code compiled for 256-bit vectors; there is no FMA contraction in
/// either, so both give bitwise-identical results.
pub fn elu_in_place_fast<E: NetFloat>(z: &mut [E]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected on this CPU just above.
        unsafe { elu_in_place_avx2(z) };
        return;
    }
    elu_in_place_portable(z);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn elu_in_place_avx2<E: NetFloat>(z: &mut [E]) {
    elu_in_place_portable(z);
}

#[inline(always)]
fn elu_in_place_portable<E: NetFloat>(z: &mut [E]) {
    let zero = E::zero();
    for v in z.iter_mut() {
        let x = *v;
        let e = (if x > zero { zero } else { x }).expm1_nonpositive();
        *v = if x > zero { x } else { e };
    }
}

/// eᶻ − 1 for z ≤ 0, branch-free. Cody–Waite reduction z = k·ln2 + r, |r| ≤ ln2/2 (k by the
/// 1.5·2⁵² rounding trick, 2ᵏ assembled from the exponent bits), expm1(r) by its Taylor series
/// to r¹³ (remainder |r|¹⁴/14! < 5·10⁻¹⁸·|r|), and eᶻ − 1 = 2ᵏ·expm1(r) + (2ᵏ − 1), which is
/// exact for k = 0 and free of cancellation for k < 0 (both terms are ≤ 0 when r ≤ 0, and
/// 2ᵏ·expm1(r) ≤ 0.42·2ᵏ < 1 − 2ᵏ when r > 0). Inputs below −40 give −1 to rounding
/// (e⁻⁴⁰ < ε/2). Constants: fdlibm's ln2 split (`s_expm1.c`).
#[inline(always)]
pub fn expm1_nonpositive(z: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5·2⁵²: adding it rounds to an integer
    let z = if z < -40.0 { -40.0 } else { z };
    let t = z * std::f64::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (z - k * LN2_HI) - k * LN2_LO;
    // 2ᵏ from the integer k held in the low mantissa bits of t (−58 ≤ k ≤ 0).
    let k_int = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(k_int.wrapping_add(1023) << 52);
    // expm1(r) = r + r²·q(r), q(r) = Σ_{n=0}^{11} rⁿ/(n+2)!, by Estrin's scheme (pairs, then
    // pairs of pairs): a dependency chain of depth 4 instead of Horner's 11, which let the
    // vector units overlap work (Horner left this loop latency-bound).
    const C: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = C[0] + C[1] * r;
    let p23 = C[2] + C[3] * r;
    let p45 = C[4] + C[5] * r;
    let p67 = C[6] + C[7] * r;
    let p89 = C[8] + C[9] * r;
    let pab = C[10] + C[11] * r;
    let q = (p01 + p23 * r2) + (p45 + p67 * r2) * r4 + (p89 + pab * r2) * r8;
    let p = r + r2 * q;
    scale * p + (scale - 1.0)
}

/// eᶻ − 1 for z ≤ 0 on `f32`, branch-free: [`expm1_nonpositive`]'s method with single
/// precision's constants. Reduction z = k·ln2 + r with fdlibm's `f32` ln2 split
/// (`s_expm1f.c`; ln2_hi has 8 trailing zero bits, so k·ln2_hi is exact for |k| ≤ 2⁸), k by
/// the 1.5·2²³ rounding trick, expm1(r) = r + r²·q(r) with q the Taylor series to r⁶
/// (remainder |r|⁹/9! < 6·10⁻¹⁰·|r| for |r| ≤ ln2/2, below u = 2⁻²⁴), and the same
/// cancellation-free assembly 2ᵏ·expm1(r) + (2ᵏ − 1). Inputs below −20 give −1 to rounding
/// (e⁻²⁰ < u/2). Over every `f32` in [−25, 0) its relative error against eᶻ − 1 in `f64` is at
/// most 0.77ε (ε = 2⁻²³).
#[inline(always)]
pub fn expm1f_nonpositive(z: f32) -> f32 {
    const LN2_HI: f32 = f32::from_bits(0x3f31_7180); // 6.9313812256e-1
    const LN2_LO: f32 = f32::from_bits(0x3717_f7d1); // 9.0580006145e-6
    const SHIFT: f32 = 12_582_912.0; // 1.5·2²³: adding it rounds to an integer
    let z = if z < -20.0 { -20.0 } else { z };
    let t = z * std::f32::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (z - k * LN2_HI) - k * LN2_LO;
    // 2ᵏ from the integer k held in the low mantissa bits of t (−29 ≤ k ≤ 0).
    let k_int = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f32::from_bits(k_int.wrapping_add(127) << 23);
    const C: [f32; 7] = [1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5_040.0, 1.0 / 40_320.0];
    let r2 = r * r;
    let r4 = r2 * r2;
    let q = (C[0] + C[1] * r) + (C[2] + C[3] * r) * r2 + ((C[4] + C[5] * r) + C[6] * r2) * r4;
    let p = r + r2 * q;
    scale * p + (scale - 1.0)
}

/// The derivative elu′(z) from the output h = elu(z): 1 for h > 0, h + 1 = eᶻ otherwise.
#[inline]
pub fn elu_derivative_from_output<E: NetFloat>(h: E) -> E {
    if h > E::zero() {
        E::one()
    } else {
        h + E::one()
    }
}

/// The adjoint in place: turns h̄ (the cotangent of the outputs `h`) into z̄ = h̄ ⊙ elu′(z).
#[track_caller]
pub fn elu_vjp_in_place<E: NetFloat>(h: &[E], grad: &mut [E]) {
    assert_eq!(h.len(), grad.len(), "elu_vjp: length mismatch");
    for (g, hv) in grad.iter_mut().zip(h) {
        *g *= elu_derivative_from_output(*hv);
    }
}
