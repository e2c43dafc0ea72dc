//! The loss layer: L₀, L_λ, the blend and the TD(λ) critic targets.
//!
//! - the adjoint passes the dot-product test against both oracles;
//! - the λ-returns and L₀ equal brute-force sums of k-step returns per segment, and the
//!   targets equal the reference's A/B/Λ recursion;
//! - λ = 0 and λ = 1 give the one-step and the bootstrapped Monte-Carlo returns;
//! - a small gradient step on each loss increases the return it measures (the sign test, which
//!   would fail with the seed code's sign, defect (a));
//! - termination wins over truncation, and bad inputs are typed errors.

use proptest::collection::vec;
use proptest::prelude::*;
use shac::loss::{
    actor_loss, actor_loss_vjp, td_lambda_targets, ActorLossFunction, LossError, LossParams,
    LossWeights, Window,
};
use shac::scalar::{c, Real};
use shac_oracles::check::{dot_product_test_random, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{float_in, seed, vec_in};
use shac_oracles::GenericFunction;

/// One random window: N ∈ 1..=4, h ∈ 1..=8, rewards and values in [−2, 2], each mask set with
/// probability ¼, γ and λ on the grid of [0, 1].
#[derive(Debug, Clone)]
struct Case {
    n: usize,
    h: usize,
    rewards: Vec<f64>,
    next_values: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    gamma: f64,
    lambda: f64,
}

impl Case {
    fn window(&self) -> Window<'_, f64> {
        Window::new(self.n, self.h, &self.rewards, &self.next_values, &self.terminated, &self.truncated)
            .unwrap()
    }
    fn function(&self) -> ActorLossFunction {
        ActorLossFunction {
            n_envs: self.n,
            horizon: self.h,
            terminated: self.terminated.clone(),
            truncated: self.truncated.clone(),
            gamma: self.gamma,
            lambda: self.lambda,
        }
    }
    fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..=4, 1usize..=8).prop_flat_map(|(n, h)| {
        let s = n * h;
        (
            vec_in(s, -2.0, 2.0),
            vec_in(s, -2.0, 2.0),
            vec(proptest::bool::weighted(0.25), s),
            vec(proptest::bool::weighted(0.25), s),
            float_in(0.0, 1.0),
            float_in(0.0, 1.0),
        )
            .prop_map(move |(rewards, next_values, terminated, truncated, gamma, lambda)| Case {
                n,
                h,
                rewards,
                next_values,
                terminated,
                truncated,
                gamma,
                lambda,
            })
    })
}

/// Brute force, straight from the definitions: for step t of a segment ending at e,
/// G_t^k = Σ_{l<k} γˡ r_{t+l} + γᵏ V̂_{t+k} and
/// G^λ_t = (1−λ) Σ_{k=1}^{K−1} λ^{k−1} G_t^k + λ^{K−1} G_t^K with K = e − t + 1.
/// Returns (targets, Σ over segment starts of G^K_{t₀}, Σ over segment starts of G^λ_{t₀}).
fn brute_force(cs: &Case, lambda: f64) -> (Vec<f64>, f64, f64) {
    let (g, h) = (cs.gamma, cs.h);
    let mut targets = vec![0.0; cs.n * h];
    let (mut sum_full, mut sum_lambda) = (0.0, 0.0);
    for env in 0..cs.n {
        let idx = |t: usize| env * h + t;
        for t in 0..h {
            let e = (t..h).find(|&e| e + 1 == h || cs.done(idx(e))).unwrap();
            let big_k = e - t + 1;
            let k_step = |k: usize| {
                let rewards: f64 = (0..k).map(|l| g.powi(l as i32) * cs.rewards[idx(t + l)]).sum();
                let last = idx(t + k - 1);
                let v = if cs.terminated[last] { 0.0 } else { cs.next_values[last] };
                rewards + g.powi(k as i32) * v
            };
            let mut y = lambda.powi(big_k as i32 - 1) * k_step(big_k);
            for k in 1..big_k {
                y += (1.0 - lambda) * lambda.powi(k as i32 - 1) * k_step(k);
            }
            targets[idx(t)] = y;
            if t == 0 || cs.done(idx(t - 1)) {
                sum_full += k_step(big_k);
                sum_lambda += y;
            }
        }
    }
    (targets, sum_full, sum_lambda)
}

/// The reference's recursion (DiffRL's `SHAC.compute_target_values`), literally, for λ < 1.
fn reference_recursion(cs: &Case) -> Vec<f64> {
    let (g, l, h) = (cs.gamma, cs.lambda, cs.h);
    let mut y = vec![0.0; cs.n * h];
    for env in 0..cs.n {
        let (mut a, mut b, mut big_l) = (0.0, 0.0, 1.0);
        for i in (0..h).rev() {
            let k = env * h + i;
            let d = if i + 1 == h || cs.done(k) { 1.0 } else { 0.0 };
            let v = if cs.terminated[k] { 0.0 } else { cs.next_values[k] };
            let r = cs.rewards[k];
            big_l = big_l * l * (1.0 - d) + d;
            a = (1.0 - d) * (l * g * a + g * v + (1.0 - big_l) / (1.0 - l) * r);
            b = g * (d * v + (1.0 - d) * b) + r;
            y[k] = (1.0 - l) * a + big_l * b;
        }
    }
    y
}

/// Agreement of two sums of at most 64 terms of size ≤ 4·h ≤ 32 computed in different orders:
/// rounding is below 64·32·(few ε) ≈ 1e-12; 1e-10 leaves a margin of 100.
const SUM_TOL: f64 = 1e-10;

fn assert_close(a: &[f64], b: &[f64], what: &str) -> Result<(), TestCaseError> {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        prop_assert!((x - y).abs() <= SUM_TOL * (1.0 + x.abs()), "{what}[{i}]: {x} vs {y}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The adjoint of (L₀, L_λ) passes the dot-product test against dual numbers and FD.
    #[test]
    fn adjoint_passes_dot_product_test(cs in case(), s in seed()) {
        let f = cs.function();
        let x = [cs.rewards.clone(), cs.next_values.clone()].concat();
        let mut rng = seeded_rng(s);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut rng, &DotOptions::default())?;
    }

    /// Critic targets, L_λ and L₀ equal the brute-force k-step sums per segment.
    #[test]
    fn lambda_returns_equal_brute_force(cs in case(), w0 in float_in(-2.0, 2.0), wl in float_in(-2.0, 2.0)) {
        let params = LossParams::new(cs.gamma, cs.lambda, LossWeights { l0: w0, l_lambda: wl }).unwrap();
        let out = actor_loss(&cs.window(), &params);
        let (targets, sum_full, sum_lambda) = brute_force(&cs, cs.lambda);
        assert_close(&out.critic_targets, &targets, "critic_targets")?;
        let norm = (cs.n * cs.h) as f64;
        assert_close(&[out.l0, out.l_lambda], &[-sum_full / norm, -sum_lambda / norm], "(l0, l_lambda)")?;
        assert_close(&[out.loss], &[w0 * out.l0 + wl * out.l_lambda], "loss")?;
        let mean_share = out.env_losses.iter().sum::<f64>() / cs.n as f64;
        assert_close(&[out.loss], &[mean_share], "loss vs mean of env_losses")?;
    }

    /// For λ < 1 the targets equal the reference's A/B/Λ recursion.
    #[test]
    fn targets_equal_reference_recursion(mut cs in case()) {
        cs.lambda = cs.lambda.min(0.99);
        let y = td_lambda_targets(&cs.window(), cs.gamma, cs.lambda);
        // The reference divides by 1−λ ≥ 0.01 and cancels (1−λ)·(1−Λ)/(1−λ): its rounding grows
        // by up to 1/(1−λ) = 100 over ours, so the tolerance is scaled by 100.
        for (i, (a, b)) in y.iter().zip(reference_recursion(&cs)).enumerate() {
            prop_assert!((a - b).abs() <= 100.0 * SUM_TOL * (1.0 + a.abs()), "y[{i}]: {a} vs {b}");
        }
    }

    /// λ = 0: y_t = r_t + γV̂_{t+1}. λ = 1: the Monte-Carlo return to the segment end,
    /// bootstrapped there, and L_λ = L₀.
    #[test]
    fn lambda_limits(cs in case()) {
        let w = cs.window();
        let one_step: Vec<f64> = (0..cs.n * cs.h)
            .map(|i| cs.rewards[i] + cs.gamma * if cs.terminated[i] { 0.0 } else { cs.next_values[i] })
            .collect();
        assert_close(&td_lambda_targets(&w, cs.gamma, 0.0), &one_step, "λ=0")?;
        let (monte_carlo, _, _) = brute_force(&cs, 1.0);
        assert_close(&td_lambda_targets(&w, cs.gamma, 1.0), &monte_carlo, "λ=1")?;
        let out = actor_loss(&w, &LossParams::new(cs.gamma, 1.0, LossWeights::default()).unwrap());
        assert_close(&[out.l_lambda], &[out.l0], "L_λ at λ=1")?;
        // λ → 1 is continuous: |y(λ) − y(1)| ≤ (1−λ)·K·max|G^k − G^K| ≤ (1−λ)·8·36, since
        // |G^k| ≤ Σ|r| + |V| ≤ 8·2 + 2.
        let near = 1.0 - 2f64.powi(-20);
        for (a, b) in td_lambda_targets(&w, cs.gamma, near).iter().zip(&monte_carlo) {
            prop_assert!((a - b).abs() <= 288.0 * (1.0 - near), "λ→1: {a} vs {b}");
        }
    }

    /// N times row i of the adjoint is the gradient of environment i's share ℓᵢ (the FoBG sample),
    /// and row i involves environment i's inputs only: against the dual-number Jacobian of
    /// x ↦ (ℓ₁, …, ℓ_N), entry by entry.
    #[test]
    fn adjoint_rows_are_per_environment_gradients(cs in case(), w0 in float_in(-2.0, 2.0), wl in float_in(-2.0, 2.0)) {
        let params = LossParams::new(cs.gamma, cs.lambda, LossWeights { l0: w0, l_lambda: wl }).unwrap();
        let f = EnvLosses { case: cs.clone(), params };
        let x = [cs.rewards.clone(), cs.next_values.clone()].concat();
        let jac = shac_oracles::dual::jacobian(&f, &x);
        let grad = actor_loss_vjp(&cs.window(), &params, 1.0);
        let s = cs.n * cs.h;
        for env in 0..cs.n {
            for j in 0..2 * s {
                let row = if j < s { &grad.d_rewards } else { &grad.d_next_values };
                let k = j % s;
                let expected = if k / cs.h == env { cs.n as f64 * row[k] } else { 0.0 };
                // Linear in the inputs: the two differ by rounding of a few products (< 1e-14).
                prop_assert!((jac[(env, j)] - expected).abs() <= 1e-12, "∂ℓ_{env}/∂x_{j}: {} vs {expected}", jac[(env, j)]);
            }
        }
    }

    /// Termination wins over truncation: where both are set, the passed value is not used.
    #[test]
    fn termination_wins(mut cs in case(), junk in float_in(-100.0, 100.0)) {
        for i in 0..cs.n * cs.h {
            if cs.terminated[i] { cs.truncated[i] = true; }
        }
        let params = LossParams::new(cs.gamma, cs.lambda, LossWeights::default()).unwrap();
        let before = actor_loss(&cs.window(), &params);
        let grad = actor_loss_vjp(&cs.window(), &params, 1.0);
        for i in 0..cs.n * cs.h {
            if cs.terminated[i] {
                cs.next_values[i] = junk;
                prop_assert_eq!(grad.d_next_values[i], 0.0);
            }
        }
        prop_assert_eq!(actor_loss(&cs.window(), &params), before);
    }

    /// The sign test. On a small differentiable rollout, one small gradient-descent step on a loss
    /// raises the return that loss measures, for L₀, for pure L_λ (α = 0) and for the default
    /// blend. The seed code's pure L_λ (weights (0, −1), defect (a)) lowers it instead.
    #[test]
    fn descent_step_increases_return(
        n in 1usize..=3, h in 1usize..=6, s in seed(),
        gamma in float_in(0.5, 1.0), lambda in float_in(0.0, 1.0),
    ) {
        let mut rng = seeded_rng(s);
        let rollout = PointMassRollout::random(n, h, &mut rng);
        let theta: Vec<f64> = (0..n * h).map(|_| rand::RngExt::random_range(&mut rng, -1.0..1.0)).collect();
        for (weights, sign) in [
            (LossWeights { l0: 1.0, l_lambda: 0.0 }, 1.0),
            (LossWeights::blend(0.0), 1.0),
            (LossWeights::default(), 1.0),
            (LossWeights::seed_code(0.0), -1.0),
        ] {
            let params = LossParams::new(gamma, lambda, weights).unwrap();
            // What the paper's loss measures: the return w₀·R₀ + w_λ·R_λ = −(w₀L₀ + w_λL_λ).
            let measured = LossWeights { l0: weights.l0.abs(), l_lambda: weights.l_lambda.abs() };
            let measured = LossParams { weights: measured, ..params };
            let grad = rollout.loss_gradient(&theta, &params);
            let norm_sq: f64 = grad.iter().map(|g| g * g).sum();
            // η‖∇‖² is the first-order gain; the second-order term is at most η·‖Hessian‖/2
            // ≈ 1e-4·O(10) of it, so the step gains at least half the first-order amount.
            let eta = 1e-4;
            let stepped: Vec<f64> = theta.iter().zip(&grad).map(|(t, g)| t - eta * g).collect();
            let gain = rollout.loss(&theta, &measured) - rollout.loss(&stepped, &measured);
            prop_assert!(sign * gain >= 0.5 * eta * norm_sq,
                "weights {:?}: return changed by {gain:e}, first-order {:e}", weights, eta * norm_sq);
        }
    }
}

/// A point mass on a line, one open-loop action per step: x_{t+1} = x_t + a_t,
/// r_t = −(x_{t+1} − 1)² − 0.1a_t², V(x) = −2(x − 1)². Episodes end by fixed random masks; after
/// one the state resets to x₀ (gradient cut). θ = the N·h actions.
struct PointMassRollout {
    n: usize,
    h: usize,
    x0: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl PointMassRollout {
    fn random<R: rand::Rng>(n: usize, h: usize, rng: &mut R) -> Self {
        use rand::RngExt;
        let x0 = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let terminated = (0..n * h).map(|_| rng.random::<f64>() < 0.25).collect();
        let truncated = (0..n * h).map(|_| rng.random::<f64>() < 0.25).collect();
        PointMassRollout { n, h, x0, terminated, truncated }
    }

    fn loss(&self, theta: &[f64], params: &LossParams) -> f64 {
        let y = self.eval(theta);
        let s = self.n * self.h;
        let w = Window::new(self.n, self.h, &y[..s], &y[s..], &self.terminated, &self.truncated).unwrap();
        actor_loss(&w, params).loss
    }

    /// ∇_θ loss = J_rᵀ ∂loss/∂r + J_Vᵀ ∂loss/∂V, with the rollout Jacobian from dual numbers.
    fn loss_gradient(&self, theta: &[f64], params: &LossParams) -> Vec<f64> {
        let y = self.eval(theta);
        let s = self.n * self.h;
        let w = Window::new(self.n, self.h, &y[..s], &y[s..], &self.terminated, &self.truncated).unwrap();
        let g = actor_loss_vjp(&w, params, 1.0);
        let cot = [g.d_rewards, g.d_next_values].concat();
        let jac = shac_oracles::dual::jacobian(self, theta);
        (0..theta.len()).map(|j| (0..2 * s).map(|i| jac[(i, j)] * cot[i]).sum()).collect()
    }
}

impl GenericFunction for PointMassRollout {
    fn input_dim(&self) -> usize {
        self.n * self.h
    }
    fn output_dim(&self) -> usize {
        2 * self.n * self.h
    }
    /// θ ↦ [rewards, next_values].
    fn eval<T: nalgebra::RealField + Copy>(&self, theta: &[T]) -> Vec<T> {
        fn value<T: Real>(x: T) -> T {
            let d = x - T::one();
            -c::<T>(2.0) * d * d
        }
        let s = self.n * self.h;
        let mut out = vec![T::zero(); 2 * s];
        for env in 0..self.n {
            let mut x = c::<T>(self.x0[env]);
            for t in 0..self.h {
                let i = env * self.h + t;
                let a = theta[i];
                x += a;
                let d = x - T::one();
                out[i] = -(d * d) - c::<T>(0.1) * a * a;
                out[s + i] = value(x);
                if self.terminated[i] || self.truncated[i] {
                    x = c::<T>(self.x0[env]);
                }
            }
        }
        out
    }
}

/// x = [rewards, next_values] ↦ (ℓ₁, …, ℓ_N).
struct EnvLosses {
    case: Case,
    params: LossParams,
}

impl GenericFunction for EnvLosses {
    fn input_dim(&self) -> usize {
        2 * self.case.n * self.case.h
    }
    fn output_dim(&self) -> usize {
        self.case.n
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (cs, s) = (&self.case, self.case.n * self.case.h);
        let w = Window::new(cs.n, cs.h, &x[..s], &x[s..], &cs.terminated, &cs.truncated).unwrap();
        actor_loss(&w, &self.params).env_losses
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (r, v, m) = (vec![0.0; 6], vec![0.0; 6], vec![false; 6]);
    assert_eq!(
        Window::new(0, 3, &r[..0], &v[..0], &m[..0], &m[..0]).unwrap_err(),
        LossError::EmptyWindow { n_envs: 0, horizon: 3 }
    );
    assert_eq!(
        Window::new(2, 3, &r, &v[..5], &m, &m).unwrap_err(),
        LossError::LengthMismatch { field: "next_values", expected: 6, found: 5 }
    );
    let mut bad = r.clone();
    bad[4] = f64::NAN;
    let err = Window::new(2, 3, &bad, &v, &m, &m).unwrap_err();
    assert!(matches!(err, LossError::NonFinite { field: "rewards", env: 1, step: 1, .. }), "{err}");
    let err = LossParams::new(0.99, 1.5, LossWeights::default()).unwrap_err();
    assert!(matches!(err, LossError::OutOfRange { name: "lambda", .. }), "{err}");
    assert!(LossParams::new(-0.1, 0.5, LossWeights::default()).is_err());
    assert!(LossParams::new(0.9, 0.5, LossWeights { l0: f64::INFINITY, l_lambda: 0.0 }).is_err());
}

/// Hand-checked values: one step gives y = r + γV; two steps give
/// (1−λ)(r₀ + γV₁) + λ(r₀ + γr₁ + γ²V₂). With r = (1, 2), V = (3, 5), γ = ½, λ = ¼:
/// y₀ = ¾·2.5 + ¼·(1 + 1 + 1.25) = 2.6875, y₁ = 2 + 2.5 = 4.5; L₀ = −3.25/2, L_λ = −2.6875/2.
#[test]
fn two_step_window_by_hand() {
    let (r, v, m) = ([1.0, 2.0], [3.0, 5.0], [false, false]);
    let w = Window::new(1, 2, &r, &v, &m, &m).unwrap();
    let out = actor_loss(&w, &LossParams::new(0.5, 0.25, LossWeights::blend(0.5)).unwrap());
    assert_eq!(out.critic_targets, vec![2.6875, 4.5]);
    assert_eq!((out.l0, out.l_lambda), (-1.625, -1.34375));
    assert_eq!(out.loss, 0.5 * (-1.625) + 0.5 * (-1.34375));
}
