//! The environment layer: CartPole's step (dynamics, observation, reward) and its reverse pass
//! the dot-product test against both oracles, over several chained steps; the batch's reset,
//! time-out and determinism semantics.

use proptest::prelude::*;
use shac::envs::check::StepChain;
use shac::envs::{BatchedEnv, CartPole, Task};
use shac_oracles::check::{dot_product_test, smooth_direction, standard_normal_vec, DotOptions};
use shac_oracles::GenericFunction;
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{float_in, seed, STEP};

/// A grid float in [lo, hi] shifted by half a grid step, so that it never sits exactly on a
/// kink of the dynamics (the action clip at ±1, the cart limit at ±4 m), where the derivative
/// does not exist and finite differences straddle it; kinks stay within reach (1/512 away).
fn off_kink(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    float_in(lo, hi).prop_map(|v| v + 0.5 * STEP)
}

/// The kink signatures ([`CartPole::kink_signature`]) of every step of a CartPole rollout from
/// x = [s₀, a₀, a₁, …].
fn chain_kinks(f: &StepChain<CartPole>, x: &[f64]) -> Vec<i8> {
    let mut s = x[..4].to_vec();
    let mut sig = Vec::new();
    for a in x[4..].chunks(1).take(f.steps) {
        sig.extend(CartPole.kink_signature(&s, a));
        s = CartPole.dynamics(&s, a);
    }
    sig
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// K = 3 chained CartPole steps: ⟨ȳ, J u⟩ (dual) = ⟨VJP ȳ, u⟩ (adjoint) ≈ FD. States span
    /// the cart limits (|x| up to 4.5 m, so the limit spring is active in some cases), several
    /// pole turns, fast velocities; actions span ±1.2 so the clip is active in some cases.
    #[test]
    fn cartpole_rollout_dot_product(
        x in off_kink(-4.5, 4.5), th in float_in(-7.0, 7.0),
        xd in float_in(-5.0, 5.0), thd in float_in(-10.0, 10.0),
        a0 in off_kink(-1.2, 1.2), a1 in off_kink(-1.2, 1.2), a2 in off_kink(-1.2, 1.2),
        s in seed(),
    ) {
        let task = CartPole;
        let f = StepChain { task: &task, steps: 3 };
        let input = [x, th, xd, thd, a0, a1, a2];
        let mut rng = seeded_rng(s);
        let opts = DotOptions::default();
        // The cart may cross its limit, or an action its clip, inside the stencil: keep to
        // directions whose stencil stays in one smooth piece of the whole 3-step rollout.
        let dir = smooth_direction(&input, |z| chain_kinks(&f, z), &opts, &mut rng, 8);
        prop_assume!(dir.is_some(), "every direction crosses a limit or clip");
        let yb = standard_normal_vec(&mut rng, f.output_dim());
        dot_product_test(&f, |x: &[f64], yb: &[f64]| f.vjp(x, yb), &input, &dir.unwrap(), &yb, &opts)?;
    }

    /// Start states lie in the reference's box: x ∈ [−π/2, π/2), θ ∈ −π + [−π/2, π/2),
    /// velocities in [−¼, ¼).
    #[test]
    fn cartpole_start_states_in_range(s in seed()) {
        let mut rng = seeded_rng(s);
        let st = CartPole.initial_state(&mut rng, true);
        let h = std::f64::consts::FRAC_PI_2;
        prop_assert!(st[0] >= -h && st[0] < h);
        prop_assert!(st[1] >= -std::f64::consts::PI - h && st[1] < -std::f64::consts::PI + h);
        prop_assert!(st[2].abs() <= 0.25 && st[3].abs() <= 0.25);
    }
}

/// The case that found the stencil straddling the cart limit (the cart crosses x = −4 m during
/// the rollout, not at its start, so a guard on the start state missed it): the kink is so near
/// that no direction keeps the finite-difference stencil in one smooth piece, and the property
/// now rejects the case instead of comparing across the kink.
#[test]
fn cartpole_rollout_across_the_cart_limit_is_rejected() {
    let input = [-4.041015625, -2.9140625, 4.90625, -7.2421875, 0.076171875, 0.001953125, 0.001953125];
    let f = StepChain { task: &CartPole, steps: 3 };
    let sig = chain_kinks(&f, &input);
    assert!(sig.contains(&-1) && sig.contains(&0), "the rollout should cross the limit: {sig:?}");
    let dir = smooth_direction(&input, |z| chain_kinks(&f, z), &DotOptions::default(), &mut seeded_rng(870870), 8);
    assert!(dir.is_none());
}

/// At rest hanging down, the pole stays put and the reward is −π² (θ wrapped to ±π); upright at
/// rest, the reward is 0.
#[test]
fn cartpole_rest_states() {
    let down = [0.0, -std::f64::consts::PI, 0.0, 0.0];
    let next = CartPole.dynamics(&down, &[0.0]);
    for (a, b) in next.iter().zip(&down) {
        // sin(−π) ≈ −1.2e-16 drives a gravity torque of that size: the drift over one step is
        // ~1e-16 · m g l / H₁₁ · dt² ≈ 1e-18, far below 1e-12.
        assert!((a - b).abs() < 1e-12);
    }
    assert!((CartPole.reward(&next, &[0.0]) + std::f64::consts::PI.powi(2)).abs() < 1e-9);
    assert_eq!(CartPole.reward(&[0.0, 0.0, 0.0, 0.0], &[0.0]), 0.0);
}

/// Episodes time out after exactly 240 steps with `truncated` (never `terminated`), are reset
/// inside the step, and `obs_before_reset` holds the pre-reset observation.
#[test]
fn batch_truncates_at_240_and_resets() {
    let mut env = BatchedEnv::new(CartPole, 3, 7, true);
    let actions = [0.3, -0.2, 1.0];
    for t in 1..=240 {
        let out = env.step(&actions);
        let last = t == 240;
        for i in 0..3 {
            assert_eq!(out.truncated[i], last, "step {t}");
            assert!(!out.terminated[i] && !out.invalid[i]);
        }
        if last {
            assert_ne!(out.obs, out.obs_before_reset);
            assert_eq!(out.obs, env.observations());
            assert!(env.progress().iter().all(|&p| p == 0));
        } else {
            assert_eq!(out.obs, out.obs_before_reset);
        }
    }
}

/// An exploding state is flagged invalid, counted as terminated, rewarded 0 and reset.
#[test]
fn batch_flags_explosions() {
    let mut env = BatchedEnv::new(CartPole, 2, 1, false);
    let mut snap = env.snapshot();
    snap.states[4..8].copy_from_slice(&[0.0, 0.0, 2e6, 0.0]);
    env.restore(&snap).unwrap();
    let out = env.step(&[0.0, 0.0]);
    assert_eq!(out.invalid, vec![false, true]);
    assert_eq!(out.terminated, vec![false, true]);
    assert_eq!(out.rewards[1], 0.0);
    assert!(env.states()[4..8].iter().all(|v| v.abs() < 4.0));
}

/// Each environment's stream depends only on the seed and its index: the batch gives bitwise
/// identical results on 1 and 2 rayon threads, and a snapshot resumes it exactly.
#[test]
fn batch_deterministic_across_threads_and_snapshots() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut env = BatchedEnv::new(CartPole, 5, 3, true);
            let mut trace = Vec::new();
            for t in 0..300 {
                let a: Vec<f64> = (0..5).map(|i| ((t * 7 + i * 3) % 11) as f64 / 5.5 - 1.0).collect();
                trace.extend(env.step(&a).obs);
            }
            (trace, env.snapshot())
        })
    };
    let (a, snap) = run(1);
    let (b, _) = run(2);
    assert_eq!(a, b);
    let mut resumed = BatchedEnv::new(CartPole, 5, 99, true);
    resumed.restore(&snap).unwrap();
    assert_eq!(resumed.snapshot(), snap);
}
