//! Proptest strategies for well-conditioned random inputs.
//!
//! Floats are built from integers, k·step with k in a bounded range, so every value is finite,
//! bounded and exactly representable, and a failing case shrinks toward small integers rather
//! than toward ugly binary fractions.

use proptest::collection::vec;
use proptest::prelude::*;

/// The grid step: 1/256, so values carry at most eight fractional bits.
pub const STEP: f64 = 1.0 / 256.0;

/// A float in [lo, hi] on the grid of [`STEP`].
pub fn float_in(lo: f64, hi: f64) -> impl Strategy<Value = f64> + Clone {
    assert!(lo <= hi, "float_in: empty range");
    let (a, b) = ((lo / STEP).ceil() as i64, (hi / STEP).floor() as i64);
    (a..=b).prop_map(|k| k as f64 * STEP)
}

/// A vector of n floats in [lo, hi].
pub fn vec_in(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> + Clone {
    vec(float_in(lo, hi), n)
}

/// A vector of n floats in [−bound, bound].
pub fn symmetric_vec(n: usize, bound: f64) -> impl Strategy<Value = Vec<f64>> + Clone {
    vec_in(n, -bound, bound)
}

/// A vector of n floats in [lo, hi] with lo > 0: masses, lengths, stiffnesses.
pub fn positive_vec(n: usize, lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> + Clone {
    assert!(lo > 0.0, "positive_vec: lo must be positive");
    vec_in(n, lo, hi)
}

/// A unit 3-vector, from a nonzero integer vector normalised.
pub fn unit_vector3() -> impl Strategy<Value = [f64; 3]> + Clone {
    (-8i32..=8, -8i32..=8, -8i32..=8)
        .prop_filter("nonzero", |(a, b, c)| *a != 0 || *b != 0 || *c != 0)
        .prop_map(|(a, b, c)| {
            let (a, b, c) = (a as f64, b as f64, c as f64);
            let n = (a * a + b * b + c * c).sqrt();
            [a / n, b / n, c / n]
        })
}

/// A unit quaternion (w, x, y, z), from a nonzero integer 4-vector normalised.
pub fn unit_quaternion() -> impl Strategy<Value = [f64; 4]> + Clone {
    (-8i32..=8, -8i32..=8, -8i32..=8, -8i32..=8)
        .prop_filter("nonzero", |(a, b, c, d)| (*a, *b, *c, *d) != (0, 0, 0, 0))
        .prop_map(|(a, b, c, d)| {
            let v = [a as f64, b as f64, c as f64, d as f64];
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            [v[0] / n, v[1] / n, v[2] / n, v[3] / n]
        })
}

/// A seed for a deterministic RNG inside a property (to draw probes u, ȳ).
pub fn seed() -> impl Strategy<Value = u64> + Clone {
    0u64..1_000_000
}
