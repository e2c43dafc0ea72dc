//! Self-tests of the Monte-Carlo helpers.

use rand_distr::{Distribution, Normal};
use shac_oracles::montecarlo::*;

#[test]
fn trace_variance_of_known_samples() {
    // Samples (0,0), (2,0), (0,2), (2,2): mean (1,1), each ‖g−ḡ‖² = 2, Σ = 8, /(N−1) = 8/3.
    let s = vec![vec![0.0, 0.0], vec![2.0, 0.0], vec![0.0, 2.0], vec![2.0, 2.0]];
    assert_eq!(mean_vector(&s), vec![1.0, 1.0]);
    assert!((trace_variance(&s) - 8.0 / 3.0).abs() < 1e-15);
}

#[test]
fn normal_quantile_values() {
    // Φ⁻¹(0.975) = 1.959963984540054 (Abramowitz & Stegun, Table 26.5).
    assert!((normal_quantile(0.975) - 1.959963984540054).abs() < 1e-9);
    assert!(normal_quantile(0.5).abs() < 1e-12);
}

/// Under the null hypothesis the two-sample test fails at rate ≈ p. We run R = 2000 tests at
/// p = 0.05 on equal-mean Gaussian samples (n = 200 each) and count failures K ~ Bin(2000, 0.05):
/// mean 100, sd √(2000·0.05·0.95) = 9.75. The acceptance band [60, 140] is ±4.1 sd, so this
/// test itself fails falsely with probability < 1e-4 (normal approximation); with the fixed
/// seed it is deterministic.
#[test]
fn two_sample_test_false_failure_rate() {
    let mut rng = seeded_rng(7);
    let d = Normal::new(3.0, 2.0).unwrap();
    let mut failures = 0;
    for _ in 0..2000 {
        let a: Vec<f64> = (0..200).map(|_| d.sample(&mut rng)).collect();
        let b: Vec<f64> = (0..200).map(|_| d.sample(&mut rng)).collect();
        if !two_sample_mean_test(&a, &b, 0.05).passed {
            failures += 1;
        }
    }
    assert!((60..=140).contains(&failures), "{failures} failures in 2000");
}

/// The test has power: a shift of 0.5 sd with n = 400 per sample gives z ≈ 0.5/√(2/400) ≈ 7.1,
/// so it is rejected at p = 1e-3 except with probability ≈ Φ(3.29 − 7.1) < 1e-4.
#[test]
fn two_sample_test_detects_a_shift() {
    let mut rng = seeded_rng(11);
    let a: Vec<f64> = (0..400).map(|_| Normal::new(0.0, 1.0).unwrap().sample(&mut rng)).collect();
    let b: Vec<f64> = (0..400).map(|_| Normal::new(0.5, 1.0).unwrap().sample(&mut rng)).collect();
    assert!(!two_sample_mean_test(&a, &b, 1e-3).passed);
}

/// 95% intervals cover the true mean in ≈ 95% of repetitions: 1000 repetitions, coverage count
/// C ~ Bin(1000, 0.95), sd 6.9; the band [920, 980] is ±4.3 sd (false failure < 1e-4).
#[test]
fn confidence_interval_coverage() {
    let mut rng = seeded_rng(5);
    let d = Normal::new(-1.0, 0.5).unwrap();
    let covered = (0..1000)
        .filter(|_| {
            let s: Vec<f64> = (0..100).map(|_| d.sample(&mut rng)).collect();
            let (lo, hi) = confidence_interval(&s, 0.95);
            lo <= -1.0 && -1.0 <= hi
        })
        .count();
    assert!((920..=980).contains(&covered), "coverage {covered}/1000");
}
