//! The estimators: the α rule against brute force, unbiasedness and variance on smooth and
//! discontinuous toys, and one test per mistake of the seed code (Strozzi & Kick 2024's repository)
//! that this layer could make.
//!
//! Statistical tests are z-tests from `shac_oracles::montecarlo` on seeded RNGs; each states its
//! false-failure probability p (per assertion, and the Bonferroni total where there are several).

use proptest::prelude::*;
use rand::RngExt;
use shac::estimators::{
    alpha_gamma, aobg, bernstein_epsilon, cgsg, fobg, zobg, zobg_samples, AlphaBranch, AobgParams,
    BatchedGradient, Confidence, EstimatorError, NoiseStd, ZobgRollout,
};
use shac::toys::{
    first_order_samples, zeroth_order_samples, BallWall, Heaviside, LinearQuadratic, Objective, Quadratic,
    Sine, SoftHeaviside,
};
use shac_oracles::check::standard_normal_vec;
use shac_oracles::montecarlo::{mean_vector, one_sample_mean_test, seeded_rng, trace_variance, two_sample_mean_test};
use shac_oracles::strategies::float_in;

/// The α-rule objective α²σ̂₁² + (1−α)²σ̂₀².
fn variance_of_blend(alpha: f64, s0: f64, s1: f64) -> f64 {
    alpha * alpha * s1 + (1.0 - alpha) * (1.0 - alpha) * s0
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The closed form equals brute-force minimisation over α ∈ {0, 10⁻⁴, …, 1} of the
    /// constrained problem min α²σ̂₁² + (1−α)²σ̂₀² s.t. ε + αB ≤ γ; infeasible (ε > γ) gives 0.
    /// The clip is applied (the seed code drops it): the answer always meets the constraint.
    #[test]
    fn alpha_rule_equals_brute_force(
        s0 in float_in(0.0, 4.0), s1 in float_in(0.0, 4.0), b in float_in(0.0, 4.0),
        eps in float_in(0.0, 2.0), gamma in float_in(0.0, 3.0),
    ) {
        let choice = alpha_gamma(s0, s1, b, eps, gamma).unwrap();
        let a = choice.alpha;
        prop_assert!((0.0..=1.0).contains(&a));
        if eps > gamma {
            prop_assert_eq!(a, 0.0);
            prop_assert_eq!(choice.branch, AlphaBranch::TooUncertain);
            return Ok(());
        }
        // Feasible, up to the rounding of (γ−ε)/B·B (a few ulps of γ).
        prop_assert!(eps + a * b <= gamma + 4.0 * f64::EPSILON * gamma.max(1.0), "ε + αB = {} > γ = {gamma}", eps + a * b);
        let grid = 10_000;
        let best = (0..=grid)
            .map(|k| k as f64 / grid as f64)
            .filter(|al| eps + al * b <= gamma)
            .map(|al| variance_of_blend(al, s0, s1))
            .fold(f64::INFINITY, f64::min);
        let at_choice = variance_of_blend(a, s0, s1);
        // The closed form is the exact optimum, so no grid point beats it (beyond rounding,
        // 1e-12 of the O(10) objective); and the grid's best is within one spacing times the
        // slope bound |q′| ≤ 2(σ̂₀² + σ̂₁²) of it.
        prop_assert!(at_choice <= best + 1e-12, "closed form {at_choice} > grid {best}");
        prop_assert!(best - at_choice <= 2.0 * (s0 + s1) / grid as f64 + 1e-12);
    }
}

/// The bias clip the seed code drops, the branch itself: α∞ = 1 (σ̂₁² = 0), B = 1, ε = 0.1, γ = 0.5 must clip to 0.4.
#[test]
fn alpha_clip_is_applied() {
    let c = alpha_gamma(1.0, 0.0, 1.0, 0.1, 0.5).unwrap();
    assert_eq!((c.alpha_inf, c.branch), (1.0, AlphaBranch::BiasClipped));
    assert!((c.alpha - 0.4).abs() < 1e-15);
    let free = alpha_gamma(3.0, 1.0, 1.0, 0.0, f64::INFINITY).unwrap();
    assert_eq!((free.alpha, free.branch), (0.75, AlphaBranch::InverseVariance));
    assert!(alpha_gamma(-1.0, 0.0, 0.0, 0.0, 1.0).is_err());
    assert!(alpha_gamma(1.0, 1.0, 0.0, f64::NAN, 1.0).is_err());
}

/// ε = √(2σ̂₀² ln((d+1)/δ)/N) + (2L/(3N)) ln((d+1)/δ), by hand for σ̂₀² = 2, N = 100, d = 3,
/// L = 1.5, δ = 0.04 (ln 100); δ must be a probability.
#[test]
fn bernstein_epsilon_by_hand() {
    let l = 100f64.ln();
    let expected = (2.0 * 2.0 * l / 100.0).sqrt() + 2.0 * 1.5 / 300.0 * l;
    assert!((bernstein_epsilon(2.0, 100, 3, 1.5, 0.04).unwrap() - expected).abs() < 1e-15);
    assert!(bernstein_epsilon(2.0, 100, 3, 1.5, 0.95).unwrap() < expected);
    for bad in [0.0, 1.0, -0.1, f64::NAN] {
        assert!(bernstein_epsilon(2.0, 100, 3, 1.5, bad).is_err());
    }
}

/// ε covers: for per-sample vectors bounded by L (uniform on the disc of radius L = 1 in d = 2),
/// ‖ḡ − E g‖ > ε happens in at most a fraction δ = 0.1 of 400 trials of N = 30. Bernstein is
/// conservative (the observed rate is ≈ 0), so the false-failure probability, P(Bin(400, 0.1)
/// > 40 + 30) with the true rate ≤ 0.1, is below 10⁻⁴.
#[test]
fn bernstein_epsilon_covers() {
    let mut rng = seeded_rng(11);
    let (trials, n, delta) = (400, 30, 0.1);
    let mut misses = 0;
    for _ in 0..trials {
        let samples: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                let (r, a) = (rng.random::<f64>().sqrt(), rng.random_range(0.0..std::f64::consts::TAU));
                vec![r * a.cos(), r * a.sin()]
            })
            .collect();
        let batch = BatchedGradient::from_samples("test", &samples).unwrap();
        let eps = bernstein_epsilon(batch.variance, n, 2, 1.0, delta).unwrap();
        if shac::estimators::global_norm(&batch.mean) > eps {
            misses += 1;
        }
    }
    assert!(misses <= 70, "{misses} of {trials} trials outside ε");
}

/// Batch statistics: mean and trace variance equal the oracle's independent implementation;
/// bad batches are typed errors (NaN caught).
#[test]
fn batch_statistics_and_errors() {
    let mut rng = seeded_rng(3);
    let samples: Vec<Vec<f64>> = (0..17).map(|_| standard_normal_vec(&mut rng, 4)).collect();
    let b = fobg(&samples).unwrap();
    let (m, v) = (mean_vector(&samples), trace_variance(&samples));
    // Same sums in the same order up to the final division: agreement to a few ulps.
    assert!(b.mean.iter().zip(&m).all(|(a, c)| (a - c).abs() <= 1e-15));
    assert!((b.variance - v).abs() <= 1e-14 * v);
    assert!(matches!(fobg(&samples[..1]), Err(EstimatorError::TooFewSamples { found: 1, .. })));
    let mut ragged = samples.clone();
    ragged[5].pop();
    assert!(matches!(fobg(&ragged), Err(EstimatorError::DimensionMismatch { sample: 5, .. })));
    let mut nan = samples.clone();
    nan[2][3] = f64::NAN;
    let err = fobg(&nan).unwrap_err();
    assert!(matches!(err, EstimatorError::NonFinite { sample: 2, coordinate: 3, .. }), "{err}");
    let other = fobg(&[vec![1.0], vec![2.0]]).unwrap();
    let params = AobgParams { gamma: 1.0, confidence: Confidence::Fixed(0.0) };
    assert!(aobg(&b, &other, &params).is_err());
}

/// The seed code's variance scaling avoided: the ZoBG's σ̂₀² estimates the variance of ONE per-sample estimate. For the
/// linear f(x) = bᵀx the trajectory-form sample g = (bᵀw)w/σ² has E g = b and
/// tr Cov g = (d+1)‖b‖² exactly (Isserlis: E[(bᵀw)² wwᵀ] = σ⁴(‖b‖²I + 2bbᵀ)). The mean of σ̂₀²
/// over 300 batches of N = 50 must match it (z-test, p = 10⁻⁴); the seed's scaling, which makes
/// the "variance" ≈ ‖ḡ₀‖² = ‖b‖², is off by a factor d + 1 = 4 and fails.
#[test]
fn zobg_variance_is_per_sample_variance() {
    let b = vec![0.5, -1.0, 2.0];
    let problem = Quadratic { hessian: vec![0.0; 9], linear: b.clone() };
    let expected = 4.0 * b.iter().map(|x| x * x).sum::<f64>();
    let mut rng = seeded_rng(5);
    let theta = [0.3, 0.1, -0.2];
    let variances: Vec<f64> = (0..300)
        .map(|_| {
            let s = zeroth_order_samples(&problem, &theta, 0.1, 50, &mut rng).unwrap();
            BatchedGradient::from_samples("ZoBG", &s).unwrap().variance
        })
        .collect();
    let t = one_sample_mean_test(&variances, expected, 1e-4);
    assert!(t.passed, "mean σ̂₀² vs (d+1)‖b‖² = {expected}: z = {}", t.z);
}

/// The policy-form ZoBG computes (1/σ²)[V(w) − V(0)]·VJP(w) per sample, unscaled, through the
/// caller's VJP (never a Jacobian): checked against the formula with a VJP that records calls.
#[test]
fn zobg_policy_form_is_the_formula() {
    let noise = [vec![0.1, -0.2, 0.3, 0.05], vec![-0.4, 0.0, 0.2, 0.1]];
    let rollouts: Vec<ZobgRollout> = noise
        .iter()
        .zip([(1.5, 1.0), (0.25, 1.0)])
        .map(|(w, (v, b))| ZobgRollout { value_noisy: v, value_baseline: b, noise: w })
        .collect();
    // A stand-in policy VJP per sample: 4 action cotangents ↦ 3 parameter cotangents, θ̄ = Mᵢc.
    let m = |i: usize| [[1.0, 0.0, 2.0, -1.0], [0.5, 1.0, 0.0, 0.0], [0.0, -1.0, 1.0, i as f64]];
    let vjp = |i: usize, c: &[f64]| m(i).iter().map(|row| row.iter().zip(c).map(|(a, b)| a * b).sum()).collect();
    let sigma = 0.5;
    let samples = zobg_samples(&rollouts, sigma.into(), &vjp).unwrap();
    for (i, r) in rollouts.iter().enumerate() {
        let scale = (r.value_noisy - r.value_baseline) / (sigma * sigma);
        let expect: Vec<f64> = vjp(i, r.noise).into_iter().map(|x: f64| x * scale).collect();
        for (a, e) in samples[i].iter().zip(&expect) {
            assert!((a - e).abs() <= 1e-15 * (1.0 + e.abs()), "sample {i}: {a} vs {e}");
        }
    }
    let batch = zobg(&rollouts, sigma.into(), &vjp).unwrap();
    assert_eq!(batch.mean, mean_vector(&samples));
    assert!(zobg(&rollouts, 0.0.into(), &vjp).is_err());
    // Per-coordinate σ: equal entries reproduce the isotropic estimate; a wrong length is an error.
    let same = zobg_samples(&rollouts, NoiseStd::PerCoordinate(&[sigma; 4]), &vjp).unwrap();
    assert_eq!(same, samples);
    assert!(zobg(&rollouts, NoiseStd::PerCoordinate(&[sigma; 3]), &vjp).is_err());
    let mut bad = noise[0].clone();
    bad[1] = f64::INFINITY;
    let r = [ZobgRollout { noise: &bad, ..rollouts[0] }, rollouts[1]];
    assert!(matches!(zobg(&r, sigma.into(), &vjp), Err(EstimatorError::NonFinite { coordinate: 1, .. })));
}

/// Anisotropic noise w ~ N(0, diag(σⱼ²)), σ = (0.05, 0.1, 0.2), on a quadratic (trajectory form,
/// identity policy): E[(f(θ+w) − f(θ)) Σ⁻¹w] = ∇F = Aθ + b. z-test, p = 10⁻⁶ (Bonferroni).
#[test]
fn zobg_per_coordinate_noise_unbiased() {
    let quad = Quadratic { hessian: vec![2.0, 0.5, 0.0, 0.5, 1.0, -0.3, 0.0, -0.3, 3.0], linear: vec![1.0, -1.0, 0.5] };
    let theta = [0.2, -0.4, 0.1];
    let sigma = [0.05, 0.1, 0.2];
    let mut rng = seeded_rng(31);
    let noise: Vec<Vec<f64>> =
        (0..20_000).map(|_| standard_normal_vec(&mut rng, 3).iter().zip(&sigma).map(|(z, s)| z * s).collect()).collect();
    let base = quad.value(&theta);
    let rollouts: Vec<ZobgRollout> = noise
        .iter()
        .map(|w| {
            let x: Vec<f64> = theta.iter().zip(w).map(|(t, wi)| t + wi).collect();
            ZobgRollout { value_noisy: quad.value(&x), value_baseline: base, noise: w }
        })
        .collect();
    let samples = zobg_samples(&rollouts, NoiseStd::PerCoordinate(&sigma), &|_: usize, c: &[f64]| c.to_vec()).unwrap();
    assert_mean(&samples, &quad.gradient(&theta), 1e-6, "anisotropic ZoBG");
}

/// Per-coordinate z-tests of `samples` against `expected`, with Bonferroni over coordinates.
fn assert_mean(samples: &[Vec<f64>], expected: &[f64], p: f64, what: &str) {
    let p_each = p / expected.len() as f64;
    for (j, mu) in expected.iter().enumerate() {
        let col: Vec<f64> = samples.iter().map(|s| s[j]).collect();
        let t = one_sample_mean_test(&col, *mu, p_each);
        assert!(t.passed, "{what}[{j}]: mean differs from {mu}, z = {} > {}", t.z, t.threshold);
    }
}

/// Smooth problems: E[ZoBG] = E[FoBG] = ∇F (closed form) and σ̂₁² < σ̂₀², for a quadratic in
/// d = 3 and a sine in d = 2. p = 10⁻⁶ per estimator and problem (Bonferroni over coordinates);
/// total ≤ 4·10⁻⁶. The variance ordering holds with a margin of > 10× (ZoBG variance ∝ d/σ²).
#[test]
fn smooth_problems_unbiased_and_fobg_less_variable() {
    let mut rng = seeded_rng(21);
    let sigma = 0.1;
    let quad = Quadratic { hessian: vec![2.0, 0.5, 0.0, 0.5, 1.0, -0.3, 0.0, -0.3, 3.0], linear: vec![1.0, -1.0, 0.5] };
    let theta = [0.2, -0.4, 0.1];
    let sine = Sine { dim: 2, frequency: 3.0 };
    let theta_s = [0.3, -0.2];
    check_smooth(&quad, &theta, sigma, &quad.gradient(&theta), "quadratic", &mut rng);
    check_smooth(&sine, &theta_s, sigma, &sine.smoothed_gradient(&theta_s, sigma), "sine", &mut rng);
}

fn check_smooth<P: Objective>(p: &P, theta: &[f64], sigma: f64, grad: &[f64], name: &str, rng: &mut rand_chacha::ChaCha8Rng) {
    let first = first_order_samples(p, theta, sigma, 4000, rng);
    let zeroth = zeroth_order_samples(p, theta, sigma, 4000, rng).unwrap();
    assert_mean(&first, grad, 1e-6, &format!("{name} FoBG"));
    assert_mean(&zeroth, grad, 1e-6, &format!("{name} ZoBG"));
    let (s1, s0) = (trace_variance(&first), trace_variance(&zeroth));
    assert!(10.0 * s1 < s0, "{name}: σ̂₁² = {s1}, σ̂₀² = {s0}");
}

/// The policy form on a smooth rollout: LQR with a linear policy u = Kx + w, start states
/// x₀ ~ N((1, −0.5), 0.1²I), σ = 0.1. E[ZoBG] = E[FoBG] (Welch z-test per coordinate,
/// p = 10⁻⁶ total), σ̂₁² < σ̂₀², and B is small against ‖∇F‖ — a ZoBG of the negated objective
/// (as in the seed code) would give B ≈ 2‖∇F‖.
#[test]
fn lqr_policy_form_zobg_matches_fobg() {
    let lqr = LinearQuadratic::example();
    let k = [-0.5, -0.8];
    let sigma = 0.1;
    let mut rng = seeded_rng(8);
    let n = 4000;
    let draw = |rng: &mut rand_chacha::ChaCha8Rng| {
        let x0: Vec<f64> = [1.0, -0.5].iter().map(|m| m + 0.1 * standard_normal_vec(rng, 1)[0]).collect();
        let w: Vec<f64> = standard_normal_vec(rng, lqr.horizon * lqr.m).iter().map(|v| sigma * v).collect();
        (x0, w)
    };
    let first: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            let (x0, w) = draw(&mut rng);
            lqr.gradient(&k, &x0, &w).policy
        })
        .collect();
    let draws: Vec<(Vec<f64>, Vec<f64>)> = (0..n).map(|_| draw(&mut rng)).collect();
    let zeros = vec![0.0; lqr.horizon * lqr.m];
    let rollouts: Vec<ZobgRollout> = draws
        .iter()
        .map(|(x0, w)| ZobgRollout { value_noisy: lqr.cost(&k, x0, w), value_baseline: lqr.cost(&k, x0, &zeros), noise: w })
        .collect();
    let vjp = |i: usize, c: &[f64]| lqr.policy_vjp(&k, &draws[i].0, &draws[i].1, c);
    let zeroth = zobg_samples(&rollouts, sigma.into(), &vjp).unwrap();
    for j in 0..k.len() {
        let (a, b): (Vec<f64>, Vec<f64>) = first.iter().zip(&zeroth).map(|(f, z)| (f[j], z[j])).unzip();
        let t = two_sample_mean_test(&a, &b, 0.5e-6);
        assert!(t.passed, "K[{j}]: FoBG vs ZoBG means differ, z = {}", t.z);
    }
    let (g1, g0) = (fobg(&first).unwrap(), BatchedGradient::from_samples("ZoBG", &zeroth).unwrap());
    assert!(g1.variance < g0.variance, "σ̂₁² = {}, σ̂₀² = {}", g1.variance, g0.variance);
    let est = aobg(&g1, &g0, &AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) }).unwrap();
    let norm = shac::estimators::global_norm(&g1.mean);
    // B is the distance of two means with standard errors √(σ̂²/N): a few times
    // √((σ̂₀² + σ̂₁²)/N); with ‖∇F‖ ≈ 4.6 and that ≈ 0.1 here, 0.25‖∇F‖ is > 10 standard errors.
    assert!(est.stats.bias_norm < 0.25 * norm, "B = {} vs ‖∇F‖ = {norm}", est.stats.bias_norm);
    assert_eq!(est.stats.branch, AlphaBranch::InverseVariance);
}

/// Heaviside, σ = 0.2, N = 10 000: the FoBG is exactly 0 (and its variance 0), the ZoBG matches
/// the Gaussian density φ_σ(θ) (z-test, p = 10⁻⁶ per θ, 3 values of θ). With γ = ∞ the AoBG
/// takes α = α∞ = 1 (the FoBG has zero variance: the biased answer); a finite budget clips α to
/// (γ − ε)/B with ε from Bernstein (L = 10, δ = 0.05).
#[test]
fn heaviside_fobg_zero_zobg_density() {
    let h = Heaviside { dim: 1 };
    let sigma = 0.2;
    let mut rng = seeded_rng(2);
    for theta in [-0.3, 0.0, 0.15] {
        let first = first_order_samples(&h, &[theta], sigma, 10_000, &mut rng);
        assert!(first.iter().all(|g| g[0] == 0.0));
        let zeroth = zeroth_order_samples(&h, &[theta], sigma, 10_000, &mut rng).unwrap();
        let density = (-theta * theta / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        assert_mean(&zeroth, &[density], 1e-6, &format!("Heaviside ZoBG at θ = {theta}"));
        let (g1, g0) = (fobg(&first).unwrap(), BatchedGradient::from_samples("ZoBG", &zeroth).unwrap());
        assert_eq!((g1.mean[0], g1.variance), (0.0, 0.0));
        let unconstrained = aobg(&g1, &g0, &AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) }).unwrap();
        assert_eq!((unconstrained.stats.alpha, unconstrained.gradient[0]), (1.0, 0.0));
        let confidence = Confidence::Bernstein { lipschitz_bound: 10.0, delta: 0.05 };
        let eps = bernstein_epsilon(g0.variance, g0.n_samples, 1, 10.0, 0.05).unwrap();
        let gamma = eps + 0.1 * density;
        let clipped = aobg(&g1, &g0, &AobgParams { gamma, confidence }).unwrap();
        assert_eq!(clipped.stats.branch, AlphaBranch::BiasClipped);
        assert!((clipped.stats.epsilon - eps).abs() < 1e-15);
        assert!(eps + clipped.stats.alpha * clipped.stats.bias_norm <= gamma * (1.0 + 1e-12));
    }
}

/// ∫ₐᵇ φ_σ(x − μ) dx by composite Simpson with 2000 panels (error ≤ (b−a)h⁴ max|φ⁗|/180 < 10⁻¹²).
fn gaussian_mass(a: f64, b: f64, mu: f64, sigma: f64) -> f64 {
    let n = 2000;
    let h = (b - a) / n as f64;
    let phi = |x: f64| (-(x - mu) * (x - mu) / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
    let inner: f64 = (1..n).map(|i| phi(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 }).sum();
    (phi(a) + phi(b) + inner) * h / 3.0
}

/// Soft Heaviside of width δ = 0.005, σ = 0.1, θ = 0.05: ∇F = (2/δ)·P(|θ + w| < δ/2) ≈ 7.0.
/// With N = 10 a sample lands on the ramp with probability q ≈ 0.0176, so the FoBG is exactly 0 in
/// (1−q)¹⁰ ≈ 84 % of 300 batches: "empirical bias" (its median is 0, not ∇F). We require ≥ 70 %
/// zero batches; P(Bin(300, 0.84) < 210) < 10⁻⁸. At N = 20 000 the FoBG is unbiased: z-test
/// against ∇F, p = 10⁻⁶; the ZoBG at N = 20 000 too (p = 10⁻⁶).
#[test]
fn soft_heaviside_fobg_empirical_bias() {
    let p = SoftHeaviside { width: 0.005 };
    let (sigma, theta) = (0.1, 0.05);
    let grad = 2.0 / p.width * gaussian_mass(-p.width / 2.0, p.width / 2.0, theta, sigma);
    let mut rng = seeded_rng(4);
    let zero_batches = (0..300)
        .filter(|_| fobg(&first_order_samples(&p, &[theta], sigma, 10, &mut rng)).unwrap().mean[0] == 0.0)
        .count();
    assert!(zero_batches >= 210, "{zero_batches} of 300 small batches are exactly 0");
    assert_mean(&first_order_samples(&p, &[theta], sigma, 20_000, &mut rng), &[grad], 1e-6, "soft Heaviside FoBG");
    assert_mean(&zeroth_order_samples(&p, &[theta], sigma, 20_000, &mut rng).unwrap(), &[grad], 1e-6, "soft Heaviside ZoBG");
}

/// ∇F(θ) = (1/σ²) E[f(θ + w) w] by the tensor midpoint rule with cell width `cell`, whose cell
/// boundaries on axis k include the jump location `jumps[k]` of f (so every cell sees a smooth
/// integrand and the rule's error is O(cell²)), over at least [−8σ, 8σ]ᵈ (the tails beyond carry
/// < 10⁻¹⁴ of the mass).
fn midpoint_smoothed_gradient<P: Objective>(p: &P, theta: &[f64], sigma: f64, cell: f64, jumps: &[f64]) -> Vec<f64> {
    let d = theta.len();
    let axes: Vec<(Vec<f64>, Vec<f64>)> = (0..d)
        .map(|k| {
            let offset = jumps[k] - theta[k];
            let first = offset - ((offset + 8.0 * sigma) / cell).ceil() * cell;
            let count = (16.0 * sigma / cell).ceil() as usize + 2;
            let nodes: Vec<f64> = (0..count).map(|i| first + (i as f64 + 0.5) * cell).collect();
            let weights = nodes
                .iter()
                .map(|w| cell * (-w * w / (2.0 * sigma * sigma)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt()))
                .collect();
            (nodes, weights)
        })
        .collect();
    let mut grad = vec![0.0; d];
    let mut idx = vec![0usize; d];
    let mut x = vec![0.0; d];
    loop {
        let mut weight = 1.0;
        for k in 0..d {
            x[k] = theta[k] + axes[k].0[idx[k]];
            weight *= axes[k].1[idx[k]];
        }
        let f = p.value(&x);
        for k in 0..d {
            grad[k] += weight * f * axes[k].0[idx[k]] / (sigma * sigma);
        }
        let mut k = 0;
        while k < d {
            idx[k] += 1;
            if idx[k] < axes[k].0.len() {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
        if k == d {
            break;
        }
    }
    grad
}

/// The quadrature with its error estimate: for an O(h²) rule, |Q(h) − Q(2h)|/3 estimates the
/// error of Q(h) (Richardson); 10× that is the margin (the customary FD safety factor).
fn smoothed_gradient_by_quadrature<P: Objective>(p: &P, theta: &[f64], sigma: f64, cell: f64, jumps: &[f64]) -> (Vec<f64>, f64) {
    let fine = midpoint_smoothed_gradient(p, theta, sigma, cell, jumps);
    let coarse = midpoint_smoothed_gradient(p, theta, sigma, 2.0 * cell, jumps);
    let err = fine.iter().zip(&coarse).map(|(a, b)| (a - b).abs() / 3.0).fold(0.0, f64::max);
    (fine, 10.0 * err)
}

/// Per-coordinate test of a batched estimate against `expected` ± `quad_error`, using the trace
/// variance as a bound on each coordinate's variance (conservative): |ḡⱼ − ∇Fⱼ| ≤ z·√(σ̂²/N) + err.
fn assert_batch_near(batch: &BatchedGradient, expected: &[f64], quad_error: f64, p: f64, what: &str) {
    let z = shac_oracles::montecarlo::normal_quantile(1.0 - p / (2.0 * expected.len() as f64));
    let se = (batch.variance / batch.n_samples as f64).sqrt();
    for (j, e) in expected.iter().enumerate() {
        let diff = (batch.mean[j] - e).abs();
        assert!(diff <= z * se + quad_error, "{what}[{j}]: {} vs {e} (tolerance {})", batch.mean[j], z * se + quad_error);
    }
}

/// Unbiasedness for the Gaussian-smoothed objective, against its gradient by quadrature: the
/// ZoBG and the cGSG on the ball and wall at θ = 0.65 (just below the jump) and on the 2-D
/// Heaviside at (0.1, −0.05); σ = 0.1 resp. 0.2, N = 20 000. p = 10⁻⁶ per estimator and
/// problem (total 4·10⁻⁶).
#[test]
fn zobg_and_cgsg_unbiased_for_smoothed_objective() {
    let mut rng = seeded_rng(9);
    let ball = BallWall::default();
    // The clearing angle, where the ball's cost jumps, by bisection on `is_blocked` (to 1e-15).
    let (mut lo, mut hi) = (0.5, 0.8);
    while hi - lo > 1e-15 {
        let mid = 0.5 * (lo + hi);
        if ball.is_blocked(mid) { lo = mid } else { hi = mid }
    }
    let (ball_grad, ball_err) = smoothed_gradient_by_quadrature(&ball, &[0.65], 0.1, 1e-5, &[hi]);
    let heavi = Heaviside { dim: 2 };
    let (h_grad, h_err) = smoothed_gradient_by_quadrature(&heavi, &[0.1, -0.05], 0.2, 2e-3, &[0.0, 0.0]);
    // The quadrature itself, against the separable closed form ∂ₖF = φ_σ(θₖ)·P(θⱼ + wⱼ ≥ 0).
    let density = |t: f64| (-t * t / 0.08).exp() / (0.2 * (2.0 * std::f64::consts::PI).sqrt());
    let closed = [density(0.1) * gaussian_mass(0.05, 1.6, 0.0, 0.2), density(-0.05) * gaussian_mass(-0.1, 1.6, 0.0, 0.2)];
    for k in 0..2 {
        assert!((h_grad[k] - closed[k]).abs() <= h_err, "quadrature {} vs closed form {}", h_grad[k], closed[k]);
    }
    check_unbiased(&ball, &[0.65], 0.1, &ball_grad, ball_err, "ball and wall", &mut rng);
    check_unbiased(&heavi, &[0.1, -0.05], 0.2, &h_grad, h_err, "2-D Heaviside", &mut rng);
}

fn check_unbiased<P: Objective>(
    p: &P,
    theta: &[f64],
    sigma: f64,
    grad: &[f64],
    err: f64,
    name: &str,
    rng: &mut rand_chacha::ChaCha8Rng,
) {
    let c = cgsg(theta, sigma, 20_000, |_, x| p.value(x), rng).unwrap();
    assert_batch_near(&c, grad, err, 1e-6, &format!("{name} cGSG"));
    let z = BatchedGradient::from_samples("ZoBG", &zeroth_order_samples(p, theta, sigma, 20_000, rng).unwrap()).unwrap();
    assert_batch_near(&z, grad, err, 1e-6, &format!("{name} ZoBG"));
}

/// Gradient descent on the ball and wall from θ = 0.1 (σ = 0.1, N = 1000 per step, step 2,
/// 50 steps). The FoBG stalls on the blocked plateau, where its expected gradient is below
/// 0.0016 against the smoothed gradient's 0.026, and ends near 0.50 (Suh: 0.4952); the ZoBG and
/// the AoBG (γ = 0.005, Bernstein ε with L = 1, δ = 0.05) reach the smoothed optimum, which
/// quadrature puts at ≈ 0.86 (Suh's plot: 0.8331, 0.8346). Run without noise on the expected
/// gradients the same schedule ends at 0.496 and 0.857; the per-step noise (standard error
/// ≈ 0.003 for the ZoBG, 0.0002 for the FoBG) moves the end point by ≈ 0.01 (standard
/// deviation), so the windows [0.45, 0.55] and [0.78, 0.92] are > 4 standard deviations wide
/// (p < 10⁻⁴ each).
#[test]
fn ball_wall_descent_end_points() {
    let ball = BallWall::default();
    let (sigma, n, step, iters) = (0.1, 1000, 2.0, 50);
    let params = AobgParams { gamma: 0.005, confidence: Confidence::Bernstein { lipschitz_bound: 1.0, delta: 0.05 } };
    let mut rng = seeded_rng(6);
    let mut descend = |which: &str| {
        let mut theta = 0.1;
        for _ in 0..iters {
            let g = match which {
                "FoBG" => fobg(&first_order_samples(&ball, &[theta], sigma, n, &mut rng)).unwrap().mean[0],
                "ZoBG" => BatchedGradient::from_samples("ZoBG", &zeroth_order_samples(&ball, &[theta], sigma, n, &mut rng).unwrap())
                    .unwrap()
                    .mean[0],
                _ => {
                    let g1 = fobg(&first_order_samples(&ball, &[theta], sigma, n, &mut rng)).unwrap();
                    let g0 = BatchedGradient::from_samples("ZoBG", &zeroth_order_samples(&ball, &[theta], sigma, n, &mut rng).unwrap()).unwrap();
                    aobg(&g1, &g0, &params).unwrap().gradient[0]
                }
            };
            theta -= step * g;
        }
        theta
    };
    let (fo, zo, ao) = (descend("FoBG"), descend("ZoBG"), descend("AoBG"));
    assert!((0.45..=0.55).contains(&fo), "FoBG ended at {fo}");
    assert!((0.78..=0.92).contains(&zo), "ZoBG ended at {zo}");
    assert!((0.78..=0.92).contains(&ao), "AoBG ended at {ao}");
}

/// Pushing (Suh's "curling"), open-loop controls uₜ = 0.1, σ = 0.1, N = 100 of each estimator:
/// with soft contact (k = 10) the FoBG's variance is far below the ZoBG's and the inverse-variance
/// weight α∞ picks the FoBG; with stiff contact (k = 1000) it is far above and α∞ picks the ZoBG.
/// In 300 seeded repetitions σ̂₁²/σ̂₀² ranged over [5·10⁻⁶, 1.5·10⁻⁵] (soft) and [64, 4·10⁴]
/// (stiff), so the thresholds α∞ > 0.999 (ratio < 10⁻³) and α∞ < 0.1 (ratio > 9) have an
/// estimated false-failure probability below 1/300 (an empirical estimate, not a bound).
#[test]
fn pushing_stiffness_decides_the_estimator() {
    let mut rng = seeded_rng(13);
    let params = AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) };
    for (p, soft) in [(shac::toys::Pushing::soft(), true), (shac::toys::Pushing::stiff(), false)] {
        let u = p.initial_controls();
        let g1 = fobg(&first_order_samples(&p, &u, 0.1, 100, &mut rng)).unwrap();
        let g0 = BatchedGradient::from_samples("ZoBG", &zeroth_order_samples(&p, &u, 0.1, 100, &mut rng).unwrap()).unwrap();
        let a = aobg(&g1, &g0, &params).unwrap().stats.alpha_inf;
        if soft {
            assert!(a > 0.999, "k = 10: α∞ = {a}");
        } else {
            assert!(a < 0.1, "k = 1000: α∞ = {a}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// With a covariance c = ρ√(v₀v₁) between the two means, the closed form equals brute-force
    /// minimisation over α ∈ {0, 10⁻⁴, …, 1} of q(α) = α²v₁ + (1−α)²v₀ + 2α(1−α)c subject to
    /// ε + αB ≤ γ (the rule the α of two correlated estimates must solve).
    #[test]
    fn correlated_alpha_rule_equals_brute_force(
        v0 in float_in(0.0, 4.0), v1 in float_in(0.0, 4.0), rho in float_in(-1.0, 1.0), b in float_in(0.0, 4.0),
        eps in float_in(0.0, 2.0), gamma in float_in(0.0, 3.0),
    ) {
        let c = rho * (v0 * v1).sqrt();
        let q = |a: f64| a * a * v1 + (1.0 - a) * (1.0 - a) * v0 + 2.0 * a * (1.0 - a) * c;
        let choice = shac::estimators::alpha_gamma_correlated(v0, v1, c, b, eps, gamma).unwrap();
        let a = choice.alpha;
        prop_assert!((0.0..=1.0).contains(&a));
        if eps > gamma {
            prop_assert_eq!(a, 0.0);
            return Ok(());
        }
        prop_assert!(eps + a * b <= gamma + 4.0 * f64::EPSILON * gamma.max(1.0));
        let grid = 10_000;
        let best = (0..=grid).map(|k| k as f64 / grid as f64).filter(|al| eps + al * b <= gamma).map(q).fold(f64::INFINITY, f64::min);
        // |q′| ≤ 2(v₀ + v₁ + 2|c|) ≤ 4(v₀ + v₁) bounds the grid's gap to the optimum.
        prop_assert!(q(a) <= best + 1e-12, "closed form {} > grid {best}", q(a));
        prop_assert!(best - q(a) <= 4.0 * (v0 + v1) / grid as f64 + 1e-12);
    }
}

/// The α rule weighs the variances of the two **means**, σ̂²/N, each with its own N: a FoBG of
/// 64 samples against a cGSG of 5 (the training loop's counts) with the same per-sample
/// variance must lean on the FoBG, α∞ = (σ̂₀²/5)/(σ̂₀²/5 + σ̂₁²/64) = 64/69, not ½ as the
/// per-sample variances alone would give.
#[test]
fn alpha_rule_weighs_the_variances_of_the_means() {
    let mut rng = seeded_rng(21);
    let first: Vec<Vec<f64>> = (0..64).map(|_| standard_normal_vec(&mut rng, 3)).collect();
    let zeroth: Vec<Vec<f64>> = (0..5).map(|_| standard_normal_vec(&mut rng, 3)).collect();
    let (g1, g0) = (fobg(&first).unwrap(), BatchedGradient::from_samples("cGSG", &zeroth).unwrap());
    let est = aobg(&g1, &g0, &AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) }).unwrap();
    let (v0, v1) = (g0.variance / 5.0, g1.variance / 64.0);
    assert!((est.stats.alpha_inf - v0 / (v0 + v1)).abs() < 1e-15, "α∞ = {}", est.stats.alpha_inf);
    // With equal per-sample variances it is 64/69.
    let scaled: Vec<Vec<f64>> = zeroth.iter().map(|g| g.iter().map(|x| x * (g1.variance / g0.variance).sqrt()).collect()).collect();
    let g0_equal = BatchedGradient::from_samples("cGSG", &scaled).unwrap();
    let equal = aobg(&g1, &g0_equal, &AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) }).unwrap();
    assert!((equal.stats.alpha_inf - 64.0 / 69.0).abs() < 1e-12, "α∞ = {}", equal.stats.alpha_inf);
}

/// Paired samples (the FoBG and ZoBG of one trajectory share it): with the covariance of the
/// means, α∞ minimises the variance of the blended mean exactly. The blend's samples
/// α·g₁ᵢ + (1−α)·g₀ᵢ have variance-of-mean q(α) = α²v₁ + (1−α)²v₀ + 2α(1−α)c identically in α,
/// so α∞ must beat every α on a fine grid, while the rule that ignores c (independent sets) does
/// not: here g₀ᵢ = g₁ᵢ + noise, strongly correlated.
#[test]
fn paired_alpha_minimises_the_blends_variance() {
    let mut rng = seeded_rng(22);
    let g1s: Vec<Vec<f64>> = (0..64).map(|_| standard_normal_vec(&mut rng, 4)).collect();
    let g0s: Vec<Vec<f64>> =
        g1s.iter().map(|g| g.iter().zip(standard_normal_vec(&mut rng, 4)).map(|(x, w)| x + w).collect()).collect();
    let (g1, g0) = (fobg(&g1s).unwrap(), BatchedGradient::from_samples("ZoBG", &g0s).unwrap());
    let c = shac::estimators::mean_covariance(&g1s, &g0s).unwrap();
    let params = AobgParams { gamma: f64::INFINITY, confidence: Confidence::Fixed(0.0) };
    let paired = shac::estimators::aobg_correlated(&g1, &g0, c, &params).unwrap().stats.alpha_inf;
    let independent = aobg(&g1, &g0, &params).unwrap().stats.alpha_inf;
    let blend_variance = |a: f64| {
        let s: Vec<Vec<f64>> = g1s.iter().zip(&g0s).map(|(x, y)| x.iter().zip(y).map(|(p, q)| a * p + (1.0 - a) * q).collect()).collect();
        BatchedGradient::from_samples("blend", &s).unwrap().variance_of_mean()
    };
    let at = blend_variance(paired);
    let grid_best = (0..=1000).map(|k| blend_variance(k as f64 / 1000.0)).fold(f64::INFINITY, f64::min);
    assert!(at <= grid_best * (1.0 + 1e-12), "paired α∞ = {paired}: {at} > grid {grid_best}");
    assert!(blend_variance(independent) > at * 1.05, "ignoring c should cost variance: α = {independent} vs {paired}");
    // g₀ = g₁ + w: in the population α∞ = 1 (the FoBG alone); the sample's is
    // 1 + tr ĉov(g₁, w)/tr v̂ar(w), whose second term has standard deviation ≈ √(d/N)/d = 1/16
    // here (d = 4, N = 64), so α∞ > 0.8 fails with probability ≈ 10⁻³ (seeded: it does not).
    assert!(paired > 0.8, "g₀ = g₁ + noise: the FoBG alone is best, α∞ = {paired}");
}

/// `BernsteinSampleMax` is the Bernstein radius with L = the largest per-sample norm of the
/// zeroth-order samples.
#[test]
fn bernstein_sample_max_uses_the_largest_sample_norm() {
    let zeroth = vec![vec![3.0, 4.0], vec![0.0, 1.0], vec![-1.0, 0.0]];
    let g0 = BatchedGradient::from_samples("ZoBG", &zeroth).unwrap();
    assert_eq!(g0.max_norm, 5.0);
    let g1 = fobg(&[vec![1.0, 0.0], vec![0.0, 1.0]]).unwrap();
    let est = aobg(&g1, &g0, &AobgParams { gamma: 10.0, confidence: Confidence::BernsteinSampleMax { delta: 0.05 } }).unwrap();
    assert_eq!(est.stats.epsilon, bernstein_epsilon(g0.variance, 3, 2, 5.0, 0.05).unwrap());
}
