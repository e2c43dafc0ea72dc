//! The learning parts (`shac::nn`): every layer, the MLP, the actor and the critic pass the
//! dot-product test against both oracles (dual numbers and finite differences) on random
//! widths, batch sizes, inputs and parameters; the fast `f64` path equals the generic forward;
//! threads do not change a bit; Adam, Chan's update, the initialisers, clipping and the LR
//! schedule match their references.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rand_chacha::ChaCha8Rng;
use shac::nn::elu::{elu_in_place, elu_in_place_fast, elu_vjp_in_place, expm1_nonpositive};
use shac::nn::layer_norm::{layer_norm_forward, layer_norm_vjp};
use shac::nn::linear::{linear_forward, linear_forward_gemm, linear_vjp};
use shac::nn::check::{
    kink_distance, random_mlp_params, ActorFunction, CriticFunction, MlpFunction,
};
use shac::nn::{
    clip_grad_norm, orthogonal, polyak_update, standard_normal_fill, Actor, ActorTape,
    ActorWorkspace, Adam, AdamConfig, Critic, LinearLrDecay, Mlp, MlpTape, MlpWorkspace, NnError,
    NetFloat, RunningMeanStd, CHUNK_ROWS, CRITIC_INIT_GAIN, LR_FLOOR,
};
use shac_oracles::check::{dot_product_test_random, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::{one_sample_mean_test, seeded_rng};
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;
use shac::train::critic_fit::{minibatch_gradient_at, CriticPrecision};

/// x = [W (n_out×n_in) | b | x (batch×n_in)] ↦ x·Wᵀ + b.
struct LinearFn {
    n_in: usize,
    n_out: usize,
    batch: usize,
}
impl GenericFunction for LinearFn {
    fn input_dim(&self) -> usize {
        self.n_out * self.n_in + self.n_out + self.batch * self.n_in
    }
    fn output_dim(&self) -> usize {
        self.batch * self.n_out
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (w, rest) = x.split_at(self.n_out * self.n_in);
        let (b, input) = rest.split_at(self.n_out);
        let mut y = vec![T::zero(); self.output_dim()];
        linear_forward(w, b, input, &mut y, self.n_in, self.n_out);
        y
    }
}
impl LinearFn {
    fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let (w, rest) = x.split_at(self.n_out * self.n_in);
        let input = &rest[self.n_out..];
        let mut out = vec![0.0; x.len()];
        let (wb, rest) = out.split_at_mut(self.n_out * self.n_in);
        let (bb, xb) = rest.split_at_mut(self.n_out);
        linear_vjp(w, input, y_bar, Some(xb), wb, bb, self.n_in, self.n_out);
        out
    }
}

/// z ↦ elu(z), elementwise.
struct EluFn {
    n: usize,
}
impl GenericFunction for EluFn {
    fn input_dim(&self) -> usize {
        self.n
    }
    fn output_dim(&self) -> usize {
        self.n
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let mut y = x.to_vec();
        elu_in_place(&mut y);
        y
    }
}

/// x = [g | β | x (batch×width)] ↦ LayerNorm(x).
struct LayerNormFn {
    width: usize,
    batch: usize,
}
impl GenericFunction for LayerNormFn {
    fn input_dim(&self) -> usize {
        (2 + self.batch) * self.width
    }
    fn output_dim(&self) -> usize {
        self.batch * self.width
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (g, rest) = x.split_at(self.width);
        let (b, input) = rest.split_at(self.width);
        let (mut y, mut x_hat) = (input.to_vec(), input.to_vec());
        let mut rstd = vec![T::zero(); self.batch];
        layer_norm_forward(input, g, b, &mut y, &mut x_hat, &mut rstd);
        y
    }
}
impl LayerNormFn {
    fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let w = self.width;
        let (g, rest) = x.split_at(w);
        let (b, input) = rest.split_at(w);
        let (mut y, mut x_hat) = (input.to_vec(), input.to_vec());
        let mut rstd = vec![0.0; self.batch];
        layer_norm_forward(input, g, b, &mut y, &mut x_hat, &mut rstd);
        let mut out = vec![0.0; x.len()];
        let (gb, rest) = out.split_at_mut(w);
        let (bb, xb) = rest.split_at_mut(w);
        layer_norm_vjp(&x_hat, &rstd, g, y_bar, xb, gb, bb);
        out
    }
}

/// x (batch×dim) ↦ (x − μ)/√(σ² + ε) at frozen statistics.
struct NormalizeFn {
    rms: RunningMeanStd,
}
impl GenericFunction for NormalizeFn {
    fn input_dim(&self) -> usize {
        3 * self.rms.dim()
    }
    fn output_dim(&self) -> usize {
        3 * self.rms.dim()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        self.rms.normalize_generic(x)
    }
}

/// The policy as the training loop runs it: x = [θ | raw obs] ↦ tanh(μ_θ(norm(obs)) + σ⊙ε),
/// the normaliser frozen. Its adjoint chains Actor::vjp and RunningMeanStd::normalize_vjp.
struct NormalizedPolicyFn {
    actor: Actor,
    rms: RunningMeanStd,
    noise: Vec<f64>,
    batch: usize,
}
impl GenericFunction for NormalizedPolicyFn {
    fn input_dim(&self) -> usize {
        self.actor.num_params() + self.batch * self.actor.obs_dim()
    }
    fn output_dim(&self) -> usize {
        self.batch * self.actor.act_dim()
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (params, obs) = x.split_at(self.actor.num_params());
        let normed = self.rms.normalize_generic(obs);
        self.actor
            .forward_generic(params, &normed, Some(&self.noise))
    }
}
impl NormalizedPolicyFn {
    fn vjp(&self, x: &[f64], y_bar: &[f64]) -> Vec<f64> {
        let n = self.actor.num_params();
        let (params, obs) = x.split_at(n);
        let actor = Actor::from_params(self.actor.mlp().clone(), params.to_vec()).unwrap();
        let mut normed = vec![0.0; obs.len()];
        self.rms.normalize(obs, &mut normed);
        let mut tape = ActorTape::new();
        actor.forward(&normed, Some(&self.noise), &mut tape);
        let mut out = vec![0.0; x.len()];
        let (params_bar, obs_bar) = out.split_at_mut(n);
        let mut normed_bar = vec![0.0; obs.len()];
        actor.vjp(
            &tape,
            y_bar,
            Some(&mut normed_bar),
            params_bar,
            &mut ActorWorkspace::new(),
        );
        self.rms.normalize_vjp(&normed_bar, obs_bar);
        out
    }
}

fn widths() -> impl Strategy<Value = (usize, Vec<usize>, usize)> {
    (
        1usize..=6,
        proptest::collection::vec(1usize..=8, 0..=3),
        1usize..=4,
    )
}

fn rng_from(s: u64) -> ChaCha8Rng {
    seeded_rng(s)
}

/// Points whose pass comes within this distance of ELU's kink at 0 are skipped by the network
/// dot-product tests: the FD step there is ~1e-5·max|x|/‖u‖∞ and moves a pre-activation by
/// ≲ 1e-4, so 1e-3 keeps every FD evaluation on one side of the kink with a margin of 10
/// (without it, ~2 cases in 10⁵ failed FD-vs-dual with the adjoint exact). It rejects ~1–8% of
/// the points, hence the raised reject limit.
const KINK_MARGIN: f64 = 1e-3;

proptest! {
    #![proptest_config(ProptestConfig { max_global_rejects: 1_000_000, ..ProptestConfig::with_cases(256) })]

    /// Linear: adjoint = dual = FD, w.r.t. weight, bias and input.
    #[test]
    fn linear_dot_product(n_in in 1usize..=8, n_out in 1usize..=8, batch in 1usize..=5, s in seed()) {
        let f = LinearFn { n_in, n_out, batch };
        let mut rng = rng_from(s);
        let x = standard_normal_vec(&mut rng, f.input_dim());
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// The faer GEMM path equals the loop to rounding, on `f64` and on `f32`: each output is a
    /// dot product of n_in + 1 terms, so both lie within γ_{n+1}·Σ|terms| of the exact value
    /// (Higham, Accuracy and Stability, §3.1), hence within 2γ_{n+1}·Σ|terms| of each other,
    /// γ_k = ku/(1 − ku) with u the type's unit roundoff (bounded here by its ε).
    #[test]
    fn linear_gemm_equals_generic(n_in in 1usize..=40, n_out in 1usize..=40, batch in 1usize..=9, s in seed()) {
        gemm_within_bound::<f64>(n_in, n_out, batch, s, f64::EPSILON)?;
        gemm_within_bound::<f32>(n_in, n_out, batch, s, f32::EPSILON as f64)?;
    }

    /// ELU: adjoint = dual = FD. Inputs are Gaussian draws (never exactly at the C¹ kink z = 0,
    /// where a central difference has an O(h) error its estimate does not model).
    #[test]
    fn elu_dot_product(n in 1usize..=16, s in seed()) {
        let f = EluFn { n };
        let mut rng = rng_from(s);
        let x: Vec<f64> = standard_normal_vec(&mut rng, n).iter().map(|v| 2.0 * v).collect();
        let vjp = |x: &[f64], yb: &[f64]| {
            let mut h = x.to_vec();
            elu_in_place(&mut h);
            let mut g = yb.to_vec();
            elu_vjp_in_place(&h, &mut g);
            g
        };
        dot_product_test_random(&f, vjp, &x, &mut rng, &DotOptions::default())?;
    }

    /// The vectorisable expm1 of the fast path agrees with the C library's `expm1` to 4 ulp of
    /// the result (~2 ulp by the analysis in `expm1_nonpositive`'s comment, plus libm's ≤ 1),
    /// on tiny, moderate and saturating inputs; so the fast ELU equals the generic one.
    #[test]
    fn fast_expm1_matches_libm(k in 0u32..=1_000_000, s in seed()) {
        let mut rng = rng_from(s);
        let zs = [-(k as f64) * 5e-5, -(k as f64) * 1e-12, standard_normal_vec(&mut rng, 1)[0].abs() * -3.0];
        for z in zs {
            let (fast, libm) = (expm1_nonpositive(z), z.exp_m1());
            prop_assert!((fast - libm).abs() <= 4.0 * f64::EPSILON * libm.abs(), "z = {z:e}: {fast:e} vs {libm:e}");
        }
        let mut v = standard_normal_vec(&mut rng, 9);
        let mut g = v.clone();
        elu_in_place(&mut g);
        elu_in_place_fast(&mut v);
        for (a, b) in v.iter().zip(&g) {
            prop_assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs());
        }
    }

    /// The fast ELU on `f32` agrees with the generic one on `f32` (the C library's `expm1f`,
    /// within 1 ulp) to 2ε relative: `expm1f_nonpositive` was measured within 0.77ε of the
    /// exact eᶻ − 1 (computed in `f64`) on every `f32` in [−25, 0).
    #[test]
    fn fast_elu_f32_matches_libm(s in seed()) {
        let mut rng = rng_from(s);
        let mut v: Vec<f32> = standard_normal_vec(&mut rng, 64).iter().map(|x| (4.0 * x) as f32).collect();
        let mut g = v.clone();
        elu_in_place(&mut g);
        elu_in_place_fast(&mut v);
        for (a, b) in v.iter().zip(&g) {
            prop_assert!((a - b).abs() <= 2.0 * f32::EPSILON * b.abs(), "{a:e} vs {b:e}");
        }
    }

    /// LayerNorm: adjoint = dual = FD, w.r.t. gain, bias and input (widths ≥ 2: a width-1 row
    /// normalises to the constant β, whose input derivative is exactly zero).
    #[test]
    fn layer_norm_dot_product(width in 2usize..=10, batch in 1usize..=4, s in seed()) {
        let f = LayerNormFn { width, batch };
        let mut rng = rng_from(s);
        let x = standard_normal_vec(&mut rng, f.input_dim());
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// The whole MLP (any number of hidden blocks, including none), w.r.t. inputs and all
    /// parameters.
    #[test]
    fn mlp_dot_product((n_in, hidden, n_out) in widths(), batch in 1usize..=4, s in seed()) {
        let f = MlpFunction::new(Mlp::new(n_in, &hidden, n_out).unwrap(), batch);
        let mut rng = rng_from(s);
        let x = f.random_point(&mut rng);
        prop_assume!(f.kink_distance(&x) > KINK_MARGIN);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// The actor through tanh (stochastic and deterministic) and before tanh (the estimators'
    /// policy VJP), w.r.t. observations, μ-network parameters and logstd.
    #[test]
    fn actor_dot_product((n_in, hidden, n_out) in widths(), batch in 1usize..=4, mode in 0usize..3, s in seed()) {
        let mut rng = rng_from(s);
        let mlp = Mlp::new(n_in, &hidden, n_out).unwrap();
        let f = match mode {
            0 => ActorFunction::new(mlp, batch, true, &mut rng),
            1 => ActorFunction::new(mlp, batch, false, &mut rng),
            _ => ActorFunction::with_noise(mlp, batch, true, None),
        };
        let x = f.random_point(&mut rng);
        prop_assume!(f.kink_distance(&x) > KINK_MARGIN);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// Normaliser and actor composed as in the rollout: gradients reach the raw observations.
    #[test]
    fn normalized_policy_dot_product((n_in, hidden, n_out) in widths(), batch in 1usize..=4, s in seed()) {
        let mut rng = rng_from(s);
        let actor = Actor::new(n_in, &hidden, n_out, &mut rng).unwrap();
        let mut rms = RunningMeanStd::new(n_in);
        let data: Vec<f64> = standard_normal_vec(&mut rng, 6 * n_in).iter().map(|v| 4.0 * v - 1.0).collect();
        rms.update(&data);
        let noise = standard_normal_vec(&mut rng, batch * n_out);
        let f = NormalizedPolicyFn { actor, rms, noise, batch };
        let mut x = random_mlp_params(f.actor.mlp(), &mut rng);
        x.extend(f.actor.logstd());
        x.extend(data.iter().take(batch * n_in).copied().chain(std::iter::repeat(0.5)).take(batch * n_in));
        let n = f.actor.num_params();
        let at_x = Actor::from_params(f.actor.mlp().clone(), x[..n].to_vec()).unwrap();
        let mut normed = vec![0.0; batch * n_in];
        f.rms.normalize(&x[n..], &mut normed);
        let mut tape = ActorTape::new();
        at_x.forward(&normed, None, &mut tape);
        prop_assume!(kink_distance(tape.mlp_tape()) > KINK_MARGIN);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// The critic, w.r.t. observations and parameters.
    #[test]
    fn critic_dot_product((n_in, hidden, _) in widths(), batch in 1usize..=4, s in seed()) {
        let f = CriticFunction::new(Mlp::new(n_in, &hidden, 1).unwrap(), batch);
        let mut rng = rng_from(s);
        let x = f.random_point(&mut rng);
        prop_assume!(f.kink_distance(&x) > KINK_MARGIN);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// The frozen normaliser's adjoint.
    #[test]
    fn normalizer_dot_product(dim in 1usize..=6, s in seed()) {
        let mut rng = rng_from(s);
        let mut rms = RunningMeanStd::new(dim);
        rms.update(&standard_normal_vec(&mut rng, 5 * dim).iter().map(|v| 3.0 * v + 1.0).collect::<Vec<_>>());
        let f = NormalizeFn { rms };
        let x = standard_normal_vec(&mut rng, f.input_dim());
        let vjp = |_: &[f64], yb: &[f64]| {
            let mut xb = vec![0.0; yb.len()];
            f.rms.normalize_vjp(yb, &mut xb);
            xb
        };
        dot_product_test_random(&f, vjp, &x, &mut rng, &DotOptions::default())?;
    }

    /// Chan's parallel update: merging A then B gives the statistics of A ∪ B merged at once.
    /// Both are the same exact quantities computed in different orders; the tolerance 1e-12
    /// relative to σ² + μ² (the scale of the second moment the variance is formed from) leaves
    /// a margin of ~10³ over the few-ulp rounding of O(10) operations per feature.
    #[test]
    fn chan_update_equals_concatenation(dim in 1usize..=5, m1 in 1usize..=20, m2 in 1usize..=20, s in seed()) {
        let mut rng = rng_from(s);
        let a: Vec<f64> = standard_normal_vec(&mut rng, m1 * dim).iter().map(|v| 2.0 * v + 0.5).collect();
        let b: Vec<f64> = standard_normal_vec(&mut rng, m2 * dim).iter().map(|v| 0.5 * v - 1.0).collect();
        let mut two = RunningMeanStd::new(dim);
        two.update(&a);
        two.update(&b);
        let mut one = RunningMeanStd::new(dim);
        one.update(&[a.clone(), b.clone()].concat());
        prop_assert!((two.count() - one.count()).abs() <= 4.0 * f64::EPSILON * one.count());
        for j in 0..dim {
            let scale = one.var()[j] + one.mean()[j].powi(2);
            prop_assert!((two.mean()[j] - one.mean()[j]).abs() <= 1e-12 * scale.sqrt());
            prop_assert!((two.var()[j] - one.var()[j]).abs() <= 1e-12 * scale);
        }
        // And both equal the pooled moments of the data plus the prior pseudo-sample
        // (count 1e-4 at mean 0, variance 1): mean = Σx/N, var = (1e-4 + Σx²)/N − mean².
        for j in 0..dim {
            let col: Vec<f64> = a.iter().chain(&b).skip(j).step_by(dim).copied().collect();
            let n = 1e-4 + col.len() as f64;
            let mean = col.iter().sum::<f64>() / n;
            let second = (1e-4 + col.iter().map(|x| x * x).sum::<f64>()) / n;
            let scale = one.var()[j] + one.mean()[j].powi(2);
            prop_assert!((one.mean()[j] - mean).abs() <= 1e-12 * scale.sqrt());
            prop_assert!((one.var()[j] - (second - mean * mean)).abs() <= 1e-12 * scale);
        }
    }

    /// Orthogonal init: WᵀW = gain²·I when tall, WWᵀ = gain²·I when wide. Householder QR is
    /// backward stable: the computed Q is orthogonal to O(n·ε) ≈ 1e-14 for n ≤ 40; 1e-12·gain²
    /// leaves a margin of 100.
    #[test]
    fn orthogonal_init_is_orthogonal(rows in 1usize..=40, cols in 1usize..=40, gain_k in 1u32..=8, s in seed()) {
        let gain = gain_k as f64 * 0.5;
        let mut rng = rng_from(s);
        let w = orthogonal(rows, cols, gain, &mut rng);
        let short = rows.min(cols);
        for i in 0..short {
            for j in 0..short {
                let g: f64 = if rows >= cols {
                    (0..rows).map(|k| w[k * cols + i] * w[k * cols + j]).sum()
                } else {
                    (0..cols).map(|k| w[i * cols + k] * w[j * cols + k]).sum()
                };
                let expect = if i == j { gain * gain } else { 0.0 };
                prop_assert!((g - expect).abs() <= 1e-12 * gain * gain, "({i},{j}): {g} vs {expect}");
            }
        }
    }

    /// Global-norm clipping returns the pre-clip norm; the clipped vector has norm
    /// max·n/(n + 1e-6) when n > max and is untouched otherwise.
    #[test]
    fn clipping(n in 1usize..=20, scale_k in 1u32..=64, max_k in 1u32..=8, s in seed()) {
        let mut rng = rng_from(s);
        let g0: Vec<f64> = standard_normal_vec(&mut rng, n).iter().map(|v| v * scale_k as f64 / 8.0).collect();
        let norm0 = g0.iter().map(|v| v * v).sum::<f64>().sqrt();
        let max = max_k as f64 / 4.0;
        let mut g = g0.clone();
        let reported = clip_grad_norm(&mut g, max).unwrap();
        prop_assert_eq!(reported, norm0);
        let norm1 = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm0 > max {
            // a few roundings per entry: relative error ≤ 4ε, with a margin of 10
            prop_assert!((norm1 - max * norm0 / (norm0 + 1e-6)).abs() <= 40.0 * f64::EPSILON * max);
        } else {
            prop_assert_eq!(g, g0);
        }
    }
}

proptest! {
    // Batches of several chunks: each case runs ~600 rows through the dual oracle.
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The chunked fast path is correct across chunk boundaries (B up to 2.3 chunks): the
    /// adjoint against the dual oracle, ⟨Jᵀȳ, u⟩ = ⟨ȳ, J·u⟩ to the harness's exact tolerance.
    /// Finite differences are left out here ON PURPOSE: with ~2000 ELU pre-activations per case
    /// some fall within the FD step of ELU's C¹ kink at 0, where a central difference has an
    /// O(h) error that its estimate does not model (seen with PROPTEST_CASES=5000: seed 675223,
    /// a row with z = −1.6e-4). The small-batch properties above run all three comparisons.
    #[test]
    fn mlp_adjoint_many_chunks(n_in in 1usize..=3, hidden in proptest::collection::vec(1usize..=4, 1..=2), batch in (CHUNK_ROWS - 3)..=(2 * CHUNK_ROWS + 70), s in seed()) {
        let f = MlpFunction::new(Mlp::new(n_in, &hidden, 2).unwrap(), batch);
        let mut rng = rng_from(s);
        let x = f.random_point(&mut rng);
        let u = standard_normal_vec(&mut rng, f.input_dim());
        let y_bar = standard_normal_vec(&mut rng, f.output_dim());
        let (_, ju) = shac_oracles::dual::jvp(&f, &x, &u);
        let x_bar = f.vjp(&x, &y_bar);
        let (dual, adjoint) = (shac_oracles::dot(&y_bar, &ju), shac_oracles::dot(&x_bar, &u));
        let magnitude = shac_oracles::abs_dot(&y_bar, &ju) + shac_oracles::abs_dot(&x_bar, &u);
        let tol = DotOptions::default().exact_rel * magnitude;
        prop_assert!((dual - adjoint).abs() <= tol, "dual {dual:e} vs adjoint {adjoint:e} (tol {tol:e})");
    }

    /// The fused sweep `Mlp::forward_vjp` is bitwise `forward`, the cotangent of every row, then
    /// `vjp` (several chunks, a last partial one, a per-row cotangent that reads the row index).
    #[test]
    fn mlp_forward_vjp_is_forward_then_vjp((n_in, hidden, n_out) in widths(), batch in 1usize..=(2 * CHUNK_ROWS + 9), s in seed()) {
        let mlp = Mlp::new(n_in, &hidden, n_out).unwrap();
        let mut rng = rng_from(s);
        let params = random_mlp_params(&mlp, &mut rng);
        let x = standard_normal_vec(&mut rng, batch * n_in);
        let weight = standard_normal_vec(&mut rng, batch * n_out);
        let cotangent = |first: usize, y: &[f64], y_bar: &mut [f64]| {
            for ((yb, y), w) in y_bar.iter_mut().zip(y).zip(&weight[first * n_out..]) {
                *yb = w * y;
            }
        };
        let (mut tape, mut ws) = (MlpTape::new(), MlpWorkspace::new());
        let y = mlp.forward(&params, &x, &mut tape).to_vec();
        let mut y_bar = vec![0.0; y.len()];
        cotangent(0, &y, &mut y_bar);
        let mut separate = vec![0.0; mlp.num_params()];
        mlp.vjp(&params, &tape, &y_bar, None, &mut separate, &mut ws);
        let mut fused = vec![0.0; mlp.num_params()];
        let mut fused_tape = MlpTape::new();
        let y_fused = mlp.forward_vjp(&params, &x, &mut fused_tape, cotangent, &mut fused, &mut MlpWorkspace::new());
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(y_fused), bits(&y));
        prop_assert_eq!(bits(&fused), bits(&separate));
    }

    /// The fast forward (faer GEMM, chunked) equals the generic forward on f64 to rounding.
    /// Per block the GEMM and the loop differ by ≤ 2γ_{n+1}·Σ|w||x| ≈ 1e-14 of the output
    /// scale (see `linear_gemm_equals_generic`); LayerNorm multiplies a perturbation by at most
    /// |g|·r·(1 + ‖x̂‖²/n) = O(10) for these parameters, so three blocks stay within ~1e-11 of
    /// the output scale; 1e-10·(1 + |y|) leaves a margin of 10.
    #[test]
    fn mlp_fast_forward_equals_generic((n_in, hidden, n_out) in widths(), batch in 1usize..=(2 * CHUNK_ROWS + 9), s in seed()) {
        let mlp = Mlp::new(n_in, &hidden, n_out).unwrap();
        let mut rng = rng_from(s);
        let params = random_mlp_params(&mlp, &mut rng);
        let x = standard_normal_vec(&mut rng, batch * n_in);
        let generic = mlp.forward_generic(&params, &x);
        let mut tape = MlpTape::new();
        let fast = mlp.forward(&params, &x, &mut tape);
        prop_assert_eq!(fast.len(), generic.len());
        for (i, (a, b)) in fast.iter().zip(&generic).enumerate() {
            prop_assert!((a - b).abs() <= 1e-10 * (1.0 + b.abs()), "entry {i}: {a} vs {b}");
        }
    }
}

fn run_actor_and_critic(threads: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut rng = seeded_rng(7);
        let batch = 3 * CHUNK_ROWS + 17;
        let actor = Actor::new(9, &[16, 8], 3, &mut rng).unwrap();
        let critic = Critic::new(9, &[12, 12], &mut rng).unwrap();
        let obs = standard_normal_vec(&mut rng, batch * 9);
        let mut eps = vec![0.0; batch * 3];
        standard_normal_fill(&mut rng, &mut eps);
        let mut tape = ActorTape::new();
        let action = actor.forward(&obs, Some(&eps), &mut tape).to_vec();
        let a_bar = standard_normal_vec(&mut rng, batch * 3);
        let mut obs_bar = vec![0.0; batch * 9];
        let mut theta_bar = vec![0.0; actor.num_params()];
        actor.vjp(
            &tape,
            &a_bar,
            Some(&mut obs_bar),
            &mut theta_bar,
            &mut ActorWorkspace::new(),
        );
        let mut ctape = MlpTape::new();
        let mut out = critic.forward(&obs, &mut ctape).to_vec();
        let mut phi_bar = vec![0.0; critic.num_params()];
        let v_bar = standard_normal_vec(&mut rng, batch);
        critic.vjp(&ctape, &v_bar, None, &mut phi_bar, &mut MlpWorkspace::new());
        // The critic fit's minibatch gradient in f32 (targets: v̄), after the f64 one.
        phi_bar.extend(minibatch_gradient_at(&critic, &obs, &v_bar, CriticPrecision::F32));
        out.extend(action);
        (out, obs_bar, theta_bar, phi_bar)
    })
}

/// 1 and 2 threads give bitwise-identical forward values and gradients (fixed chunks, partial
/// gradients reduced in chunk order), in f64 and in the f32 critic fit.
#[test]
fn thread_count_does_not_change_a_bit() {
    let one = run_actor_and_critic(1);
    let two = run_actor_and_critic(2);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.0), bits(&two.0), "forward values differ");
    assert_eq!(bits(&one.1), bits(&two.1), "observation gradients differ");
    assert_eq!(
        bits(&one.2),
        bits(&two.2),
        "actor parameter gradients differ"
    );
    assert_eq!(
        bits(&one.3),
        bits(&two.3),
        "critic parameter gradients differ"
    );
}

/// Adam against torch.optim.Adam (float64), two steps from θ = (0.5, −1, 2) with gradients
/// (0.1, −0.2, 3) then (−0.05, 0.4, 1), lr 0.01, eps 1e-8. Reference printed by:
/// ```text
/// p = torch.tensor([0.5,-1.0,2.0], dtype=torch.float64, requires_grad=True)
/// opt = torch.optim.Adam([p], lr=0.01, betas=betas, eps=1e-8)
/// for g in ([0.1,-0.2,3.0],[-0.05,0.4,1.0]): p.grad = torch.tensor(g, dtype=torch.float64); opt.step()
/// ```
/// PyTorch forms m with `lerp` rather than β₁m + (1−β₁)g, a rounding difference of a few ulp
/// in m; 1e-15 absolute on parameters of size ≤ 2 (≈ 4 ulp) bounds it.
#[test]
fn adam_matches_pytorch_two_steps() {
    let cases = [
        (
            AdamConfig {
                lr: 0.01,
                ..AdamConfig::default()
            },
            [0.4873366309403391, -0.9936610356546037, 1.981289360565053],
        ),
        (
            AdamConfig::shac(0.01),
            [0.4885002895695314, -0.994799645577606, 1.981759977669742],
        ),
    ];
    for (config, expected) in cases {
        let mut p = vec![0.5, -1.0, 2.0];
        let mut adam = Adam::new(3, config);
        adam.step(&mut p, &[0.1, -0.2, 3.0]);
        // By hand, step 1: m̂ = g and v̂ = g², so θ₁ = θ₀ − lr·g/(|g| + ε).
        for (i, (p1, g)) in p.iter().zip([0.1f64, -0.2, 3.0]).enumerate() {
            let by_hand = [0.5, -1.0, 2.0][i] - 0.01 * g / (g.abs() + 1e-8);
            assert!(
                (p1 - by_hand).abs() <= 1e-15,
                "step 1, entry {i}: {p1} vs {by_hand}"
            );
        }
        adam.step(&mut p, &[-0.05, 0.4, 1.0]);
        for i in 0..3 {
            assert!(
                (p[i] - expected[i]).abs() <= 1e-15,
                "step 2, entry {i}: {} vs {}",
                p[i],
                expected[i]
            );
        }
        assert_eq!(adam.steps(), 2);
    }
}

/// The MLP forward against PyTorch (float64) on a fixed network, widths [3, 4, 2], batch 2:
/// parameter k (in `named_parameters()` order, our layout) = sin(1 + k)·(1.5 for weights and
/// LayerNorm gains, 0.7 for biases); inputs x[0][i] = 2cos(0.3i), x[1][i] = 2cos(0.3i + 1) − 1.
/// Printed by `nn.Sequential(Linear(3,4), ELU(), LayerNorm(4), Linear(4,2))`. Agreement to
/// 1e-14 (a few ulp of O(1) outputs after ~30 operations) confirms ELU, LayerNorm's ε and
/// biased variance, and the layout.
#[test]
fn mlp_matches_pytorch() {
    let mlp = Mlp::new(3, &[4], 2).unwrap();
    let weight_like = |k: usize| {
        let b = &mlp.blocks()[0];
        let out = &mlp.blocks()[1];
        (k < b.bias)
            || (b.norm.is_some_and(|g| k >= g && k < g + 4))
            || (k >= out.weight && k < out.bias)
    };
    let params: Vec<f64> = (0..mlp.num_params())
        .map(|k| (1.0 + k as f64).sin() * if weight_like(k) { 1.5 } else { 0.7 })
        .collect();
    let x: Vec<f64> = (0..3)
        .map(|i| 2.0 * (0.3 * i as f64).cos())
        .chain((0..3).map(|i| 2.0 * (0.3 * i as f64 + 1.0).cos() - 1.0))
        .collect();
    let expected = [
        0.8098235458634425,
        -1.9829652835826237,
        -2.2571730319615733,
        1.375692840902591,
    ];
    let mut tape = MlpTape::new();
    let fast = mlp.forward(&params, &x, &mut tape).to_vec();
    let generic = mlp.forward_generic(&params, &x);
    for i in 0..4 {
        assert!(
            (fast[i] - expected[i]).abs() <= 1e-14,
            "fast {i}: {} vs {}",
            fast[i],
            expected[i]
        );
        assert!(
            (generic[i] - expected[i]).abs() <= 1e-14,
            "generic {i}: {} vs {}",
            generic[i],
            expected[i]
        );
    }
}

/// Actor init: PyTorch's default bounds, LayerNorm 1/0, logstd −1; deterministic per seed.
#[test]
fn actor_init_follows_pytorch() {
    let a = Actor::new(37, &[128, 64, 32], 8, &mut seeded_rng(3)).unwrap();
    let b = Actor::new(37, &[128, 64, 32], 8, &mut seeded_rng(3)).unwrap();
    assert_eq!(a, b, "same seed, same parameters");
    assert!(a.logstd().iter().all(|&l| l == -1.0));
    let p = a.params();
    for blk in a.mlp().blocks() {
        let bound = 1.0 / (blk.n_in as f64).sqrt();
        assert!(p[blk.weight..blk.bias + blk.n_out]
            .iter()
            .all(|v| v.abs() <= bound));
        if let Some(g) = blk.norm {
            assert!(p[g..g + blk.n_out].iter().all(|&v| v == 1.0));
            assert!(p[g + blk.n_out..g + 2 * blk.n_out]
                .iter()
                .all(|&v| v == 0.0));
        }
    }
    // U(−b, b) has E[(w/b)²] = 1/3. z-test on the 37·128 first-layer weights, false-failure
    // probability 1e-6 (seeded, so in fact deterministic).
    let blk = a.mlp().blocks()[0];
    let bound = 1.0 / (blk.n_in as f64).sqrt();
    let sq: Vec<f64> = p[blk.weight..blk.bias]
        .iter()
        .map(|w| (w / bound).powi(2))
        .collect();
    let t = one_sample_mean_test(&sq, 1.0 / 3.0, 1e-6);
    assert!(t.passed, "E[(w/b)²] ≠ 1/3: z = {}", t.z);
}

/// Critic init: every Linear orthogonal with gain √2 (rows or columns), zero bias.
#[test]
fn critic_init_is_orthogonal_gain_sqrt2() {
    let c = Critic::new(37, &[64, 64], &mut seeded_rng(5)).unwrap();
    let p = c.params();
    for blk in c.mlp().blocks() {
        assert!(p[blk.bias..blk.bias + blk.n_out].iter().all(|&v| v == 0.0));
        let w = &p[blk.weight..blk.bias];
        // the larger side's Gram matrix diagonal: ‖row‖² (wide) or ‖column‖² (tall) = gain²
        let (rows, cols) = (blk.n_out, blk.n_in);
        for i in 0..rows.min(cols) {
            let d: f64 = if rows >= cols {
                (0..rows).map(|k| w[k * cols + i].powi(2)).sum()
            } else {
                (0..cols).map(|k| w[i * cols + k].powi(2)).sum()
            };
            assert!(
                (d - CRITIC_INIT_GAIN.powi(2)).abs() <= 1e-12,
                "block {blk:?}, {i}: {d}"
            );
        }
    }
}

/// A NaN or infinite gradient norm is an error and leaves the gradient as it was.
#[test]
fn clipping_rejects_non_finite() {
    for bad in [f64::NAN, f64::INFINITY, 1e200] {
        let mut g = vec![1.0, bad, -2.0];
        let before = g.clone();
        let err = clip_grad_norm(&mut g, 1.0).unwrap_err();
        assert!(matches!(err, NnError::NonFiniteGradient { .. }));
        assert_eq!(format!("{g:?}"), format!("{before:?}"));
    }
}

/// lr(e) = lr₀ + (1e-5 − lr₀)·e/max_epochs: lr₀ at 0, the floor at max_epochs, linear between.
#[test]
fn linear_lr_decay() {
    let s = LinearLrDecay::new(2e-3, LR_FLOOR, 2000).unwrap();
    assert_eq!(s.at(0), 2e-3);
    assert!((s.at(2000) - 1e-5).abs() <= 1e-18);
    assert!((s.at(1000) - (2e-3 + 1e-5) / 2.0).abs() <= 1e-18);
    assert_eq!(
        LinearLrDecay::new(1e-3, LR_FLOOR, 0),
        Err(NnError::ZeroEpochs)
    );
}

/// Polyak averaging: α = 1 keeps the target, α = 0 copies the source, α = 0.2 mixes.
#[test]
fn polyak_averaging() {
    let source = [1.0, -2.0, 4.0];
    let mut t = [0.0, 1.0, 2.0];
    polyak_update(&mut t, &source, 1.0);
    assert_eq!(t, [0.0, 1.0, 2.0]);
    polyak_update(&mut t, &source, 0.2);
    let expect = [0.8, 0.2 - 1.6, 0.4 + 3.2];
    for i in 0..3 {
        // two products and a sum: ≤ 2 ulp of the O(4) result
        assert!(
            (t[i] - expect[i]).abs() <= 2e-15,
            "{i}: {} vs {}",
            t[i],
            expect[i]
        );
    }
    polyak_update(&mut t, &source, 0.0);
    assert_eq!(t, source);
}

/// Checkpoints: actor and critic survive a JSON round trip bit for bit; a parameter vector of
/// the wrong length is rejected with a clear error.
#[test]
fn serde_round_trip_and_validation() {
    let mut rng = seeded_rng(11);
    let actor = Actor::new(5, &[7, 3], 2, &mut rng).unwrap();
    let critic = Critic::new(5, &[4], &mut rng).unwrap();
    let a2: Actor = serde_json::from_str(&serde_json::to_string(&actor).unwrap()).unwrap();
    let c2: Critic = serde_json::from_str(&serde_json::to_string(&critic).unwrap()).unwrap();
    assert_eq!(a2, actor);
    assert_eq!(c2, critic);
    let bad = r#"{"mlp":{"widths":[2,3,1]},"params":[1.0,2.0]}"#;
    let err = serde_json::from_str::<Critic>(bad).unwrap_err().to_string();
    assert!(err.contains("parameter vector has 2 entries"), "{err}");
    let zero = r#"{"mlp":{"widths":[2,0,1]},"params":[]}"#;
    assert!(serde_json::from_str::<Critic>(zero)
        .unwrap_err()
        .to_string()
        .contains("width 1 is zero"));
    assert_eq!(Mlp::new(3, &[0], 1), Err(NnError::ZeroWidth { index: 1 }));

    // The training state round-trips too, and inconsistent state is an error, not a panic later.
    let mut adam = Adam::new(3, AdamConfig::shac(2e-3));
    adam.step(&mut [0.1, 0.2, 0.3], &[1.0, -1.0, 0.5]);
    let adam2: Adam = serde_json::from_str(&serde_json::to_string(&adam).unwrap()).unwrap();
    assert_eq!(adam2, adam);
    let mut rms = RunningMeanStd::new(2);
    rms.update(&[1.0, 2.0, 3.0, 5.0]);
    let rms2: RunningMeanStd = serde_json::from_str(&serde_json::to_string(&rms).unwrap()).unwrap();
    assert_eq!(rms2, rms);
    let bad_adam =
        r#"{"config":{"lr":1e-3,"beta1":0.9,"beta2":0.999,"eps":1e-8},"step":1,"m":[0.0],"v":[]}"#;
    assert!(serde_json::from_str::<Adam>(bad_adam)
        .unwrap_err()
        .to_string()
        .contains("m has 1 entries, v has 0"));
    let bad_rms = r#"{"mean":[0.0],"var":[-1.0],"count":1.0}"#;
    assert!(serde_json::from_str::<RunningMeanStd>(bad_rms)
        .unwrap_err()
        .to_string()
        .contains("var[0]"));
    let bad_lr = r#"{"initial":1e-3,"floor":1e-5,"max_epochs":0}"#;
    assert!(serde_json::from_str::<LinearLrDecay>(bad_lr).is_err());
}

/// Tape and workspace reuse: a second pass with another batch size gives the result of a fresh
/// tape, bit for bit (no stale state).
#[test]
fn tape_reuse_is_clean() {
    let mut rng = seeded_rng(13);
    let actor = Actor::new(6, &[10, 5], 3, &mut rng).unwrap();
    let mut tape = ActorTape::new();
    let mut ws = ActorWorkspace::new();
    for batch in [CHUNK_ROWS + 40, 7, 2 * CHUNK_ROWS] {
        let obs = standard_normal_vec(&mut rng, batch * 6);
        let eps = standard_normal_vec(&mut rng, batch * 3);
        let yb = standard_normal_vec(&mut rng, batch * 3);
        let run = |tape: &mut ActorTape, ws: &mut ActorWorkspace| {
            let y = actor.forward(&obs, Some(&eps), tape).to_vec();
            let mut pb = vec![0.0; actor.num_params()];
            let mut ob = vec![0.0; obs.len()];
            actor.vjp(tape, &yb, Some(&mut ob), &mut pb, ws);
            (y, pb, ob)
        };
        let reused = run(&mut tape, &mut ws);
        let fresh = run(&mut ActorTape::new(), &mut ActorWorkspace::new());
        assert_eq!(reused, fresh, "batch {batch}");
    }
}

/// [`linear_forward_gemm`] against [`linear_forward`] on `E`, with the bound of
/// `linear_gemm_equals_generic` for unit roundoff `eps`.
fn gemm_within_bound<E: NetFloat>(n_in: usize, n_out: usize, batch: usize, s: u64, eps: f64) -> Result<(), TestCaseError> {
    let mut rng = rng_from(s);
    let draw = |rng: &mut ChaCha8Rng, n| standard_normal_vec(rng, n).iter().map(|v| E::round_from_f64(*v)).collect::<Vec<E>>();
    let (w, b, x) = (draw(&mut rng, n_in * n_out), draw(&mut rng, n_out), draw(&mut rng, batch * n_in));
    let (mut y0, mut y1) = (vec![E::zero(); batch * n_out], vec![E::zero(); batch * n_out]);
    linear_forward(&w, &b, &x, &mut y0, n_in, n_out);
    linear_forward_gemm(&w, &b, &x, &mut y1, n_in, n_out);
    let k = (n_in + 1) as f64 * eps;
    let gamma = k / (1.0 - k);
    for r in 0..batch {
        for o in 0..n_out {
            let abs_sum: f64 = b[o].widen().abs() + (0..n_in).map(|i| (w[o * n_in + i].widen() * x[r * n_in + i].widen()).abs()).sum::<f64>();
            let d = (y0[r * n_out + o].widen() - y1[r * n_out + o].widen()).abs();
            prop_assert!(d <= 2.0 * gamma * abs_sum, "row {r} out {o}: |Δ| = {d:e} > {:e}", 2.0 * gamma * abs_sum);
        }
    }
    Ok(())
}
