//! The SHAC actor loss of one recorded window as a [`GenericFunction`] of the actor's
//! parameters, for any task, for the oracles.
//!
//! A [`RecordedWindow`] keeps what the loss depends on besides θ: for a chosen set E of
//! environments their states sₜ (the start state s₀ and every post-reset state), the policy
//! noise εₜ, the reset and invalid-step pattern, the frozen normaliser, the target critic V′ and
//! the loss settings; for the other environments their recorded rewards and values, which enter
//! the loss as constants. [`WindowLoss`] re-runs the window for E through the task's generic
//! forward (`Task::dynamics/observation/reward` on any scalar):
//!   aₜ = tanh(μ_θ(norm(obs(sₜ))) + σ_θ ⊙ εₜ), sₜ₊₁ = f(sₜ, aₜ), rₜ = r(sₜ₊₁, aₜ),
//!   V̂ₜ = V′(norm(obs(sₜ₊₁))),
//! replacing sₜ₊₁ by the recorded post-reset state where the environment was reset (the gradient
//! is cut, as the reference's state cloning does), and rₜ, V̂ₜ by their recorded constants on an
//! invalid step (which the training sweep passes nothing through). Its value is the window's
//! loss w₀·L₀ + w_λ·L_λ (Xu et al. 2022, SHAC, eq. 5; Strozzi & Kick 2024, §3.2), so its
//! gradient is the share of ∂L/∂θ that flows through E: Σ_{i∈E} of the per-environment shares
//! of [`reverse_sweep`].
//!
//! Used by the in-run audit (`train::audit`), `shac check` and `proptests/train.rs`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shac_oracles::GenericFunction;

use super::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord};
use crate::envs::{BatchedEnv, CartPole, Task};
use crate::loss::{actor_loss, actor_loss_vjp, LossParams, LossWeights, Window};
use crate::nn::{Actor, Critic, RunningMeanStd};
use crate::scalar::{c, Real};

/// One window as the training rollout recorded it, restricted to the environments `envs`
/// (module doc). Per-step arrays are `[t]` and hold one row per entry of `envs`, in order; loss
/// arrays hold every environment, env-major (`env·h + t`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedWindow {
    /// The environments E whose steps are re-run (indices into the batch).
    pub envs: Vec<usize>,
    /// N, the batch size.
    pub num_envs: usize,
    /// h.
    pub horizon: usize,
    /// The actor (its parameters are the check's input point θ).
    pub actor: Actor,
    /// The target critic V′.
    pub target_critic: Critic,
    /// The normaliser frozen at the window start.
    pub frozen: RunningMeanStd,
    /// The loss settings actually used (γ, λ, the L₀/L_λ weights).
    pub params: LossParams,
    /// sₜ of each environment of E before step t.
    pub states: Vec<Vec<f64>>,
    /// εₜ of each environment of E.
    pub noise: Vec<Vec<f64>>,
    /// Whether each environment of E was reset after step t.
    pub done: Vec<Vec<bool>>,
    /// Whether step t of each environment of E was invalid (NaN or exploded).
    pub invalid: Vec<Vec<bool>>,
    /// rₜ of every environment, env-major.
    pub rewards: Vec<f64>,
    /// V̂ₜ of every environment, env-major.
    pub next_values: Vec<f64>,
    /// terminated, env-major.
    pub terminated: Vec<bool>,
    /// truncated, env-major.
    pub truncated: Vec<bool>,
}

impl RecordedWindow {
    /// The window of `rec` (a stochastic training rollout of `actor` with V′ = `target_critic`)
    /// restricted to `envs`.
    pub fn new<P>(rec: &WindowRecord<P>, envs: &[usize], actor: &Actor, target_critic: &Critic, params: &LossParams) -> Self {
        let (sd, ad) = (rec.states[0].len() / rec.num_envs, actor.act_dim());
        let rows = |v: &[f64], w: usize| -> Vec<f64> { envs.iter().flat_map(|&i| v[i * w..(i + 1) * w].iter().copied()).collect() };
        let flags = |v: &[bool]| -> Vec<bool> { envs.iter().map(|&i| v[i]).collect() };
        RecordedWindow {
            envs: envs.to_vec(),
            num_envs: rec.num_envs,
            horizon: rec.horizon,
            actor: actor.clone(),
            target_critic: target_critic.clone(),
            frozen: rec.frozen.clone().expect("a recorded window"),
            params: *params,
            states: rec.states.iter().map(|s| rows(s, sd)).collect(),
            noise: rec.actor_tapes.iter().map(|t| rows(t.noise().expect("a stochastic rollout"), ad)).collect(),
            done: rec.done.iter().map(|d| flags(d)).collect(),
            invalid: rec.invalid.iter().map(|d| flags(d)).collect(),
            rewards: rec.rewards.clone(),
            next_values: rec.next_values.clone(),
            terminated: rec.terminated.clone(),
            truncated: rec.truncated.clone(),
        }
    }

    /// Σ_{i∈E} of the per-environment shares of ∂L/∂θ (what [`WindowLoss`]'s gradient is).
    pub fn restricted_gradient(&self, per_env: &[Vec<f64>]) -> Vec<f64> {
        let mut g = vec![0.0; self.actor.num_params()];
        for &i in &self.envs {
            for (a, b) in g.iter_mut().zip(&per_env[i]) {
                *a += b;
            }
        }
        g
    }

    /// Re-runs environment E[k] of the window (module doc) on scalar `T`: its rewards and values.
    fn rerun<K: Task, T: Real>(&self, task: &K, theta: &[T], critic: &[T], k: usize) -> (Vec<T>, Vec<T>) {
        let (sd, ad, h) = (task.state_dim(), task.act_dim(), self.horizon);
        let konst = |v: &[f64]| v.iter().map(|x| c::<T>(*x)).collect::<Vec<T>>();
        let (i, mut state) = (self.envs[k], konst(&self.states[0][k * sd..(k + 1) * sd]));
        let (mut rewards, mut values) = (Vec::with_capacity(h), Vec::with_capacity(h));
        for t in 0..h {
            let obs = self.frozen.normalize_generic(&task.observation(&state));
            let action = self.actor.forward_generic(theta, &obs, Some(&self.noise[t][k * ad..(k + 1) * ad]));
            let next = task.dynamics(&state, &action);
            if self.invalid[t][k] {
                rewards.push(c(self.rewards[i * h + t]));
                values.push(c(self.next_values[i * h + t]));
            } else {
                rewards.push(task.reward(&next, &action));
                let nobs = self.frozen.normalize_generic(&task.observation(&next));
                values.push(self.target_critic.forward_generic(critic, &nobs)[0]);
            }
            state = if self.done[t][k] && t + 1 < h { konst(&self.states[t + 1][k * sd..(k + 1) * sd]) } else { next };
        }
        (rewards, values)
    }
}

/// The window loss L(θ) of a [`RecordedWindow`] on `task` (module doc).
pub struct WindowLoss<'a, K: Task> {
    /// The task the window was recorded on.
    pub task: &'a K,
    /// The window.
    pub window: &'a RecordedWindow,
}

impl<K: Task> GenericFunction for WindowLoss<'_, K> {
    fn input_dim(&self) -> usize {
        self.window.actor.num_params()
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, theta: &[T]) -> Vec<T> {
        let w = self.window;
        let h = w.horizon;
        let critic: Vec<T> = w.target_critic.params().iter().map(|p| c(*p)).collect();
        let reruns: Vec<(Vec<T>, Vec<T>)> = (0..w.envs.len()).into_par_iter().map(|k| w.rerun(self.task, theta, &critic, k)).collect();
        let mut rewards: Vec<T> = w.rewards.iter().map(|r| c(*r)).collect();
        let mut values: Vec<T> = w.next_values.iter().map(|v| c(*v)).collect();
        for (&i, (r, v)) in w.envs.iter().zip(reruns) {
            rewards[i * h..(i + 1) * h].copy_from_slice(&r);
            values[i * h..(i + 1) * h].copy_from_slice(&v);
        }
        let window = Window::new(w.num_envs, h, &rewards, &values, &w.terminated, &w.truncated).expect("finite window");
        vec![actor_loss(&window, &w.params).loss]
    }
}

/// One recorded CartPole window for `shac check` and the property tests.
pub struct WindowCheck {
    /// The recorded window (every environment re-run).
    pub window: RecordedWindow,
    /// The rollout's record.
    pub record: WindowRecord,
}

impl WindowCheck {
    /// N = 3 environments, h = 5 steps, actor \[6, 5\], critic \[6\], a warmed-up normaliser;
    /// environments 0 and 1 time out inside the window (at steps 1 and 3), so the reset cut and
    /// the time-out bootstrap are exercised. The loss is α·L₀ + (1−α)·L_λ.
    pub fn new(seed: u64, alpha: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let actor = Actor::new(5, &[6, 5], 1, &mut rng).expect("valid widths");
        let critic = Critic::new(5, &[6], &mut rng).expect("valid widths");
        let mut env = BatchedEnv::new(CartPole, 3, seed, true);
        let mut snap = env.snapshot();
        snap.progress = vec![238, 236, 3];
        env.restore(&snap).expect("same batch");
        let mut obs_rms = RunningMeanStd::new(5);
        let warm: Vec<f64> = (0..40).map(|k| ((k * 37 % 17) as f64 - 8.0) * 0.3).collect();
        obs_rms.update(&warm);
        let mut record = WindowRecord::taped();
        rollout(&mut env, &actor, &critic, &mut obs_rms, &mut rng, 5, true, &mut record, |_, _| {});
        let params = LossParams::new(0.99, 0.95, LossWeights::blend(alpha)).expect("α in [0, 1]");
        let window = RecordedWindow::new(&record, &[0, 1, 2], &actor, &critic, &params);
        Self { window, record }
    }

    /// The actor.
    pub fn actor(&self) -> &Actor {
        &self.window.actor
    }

    /// ∂L/∂θ by the training path (loss adjoint, then the reverse sweep), and each
    /// environment's share of it.
    pub fn gradient(&self) -> (Vec<f64>, Vec<Vec<f64>>) {
        let (rec, w) = (&self.record, &self.window);
        let win = Window::new(rec.num_envs, rec.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated)
            .expect("a recorded window is valid");
        let d = actor_loss_vjp(&win, &w.params, 1.0);
        let mut grad = vec![0.0; w.actor.num_params()];
        let mut per_env = vec![vec![0.0; w.actor.num_params()]; rec.num_envs];
        let mut ws = SweepWorkspace::default();
        reverse_sweep(&CartPole, &w.actor, &w.target_critic, rec, &d.d_rewards, &d.d_next_values, &mut grad, Some(&mut per_env), &mut ws);
        (grad, per_env)
    }
}

impl GenericFunction for WindowCheck {
    fn input_dim(&self) -> usize {
        self.window.actor.num_params()
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, theta: &[T]) -> Vec<T> {
        WindowLoss { task: &CartPole, window: &self.window }.eval(theta)
    }
}

/// The self-check for `shac check`.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    vec![shac_oracles::NamedCheck {
        name: "train: SHAC window gradient (CartPole rollout with resets, bootstrap, L0/Llambda blend)",
        run: |rng, opts| {
            use rand::RngExt;
            let check = WindowCheck::new(rng.random(), rng.random_range(0.0..1.0));
            let theta = check.actor().params().to_vec();
            let (grad, _) = check.gradient();
            let vjp = |_x: &[f64], yb: &[f64]| grad.iter().map(|g| g * yb[0]).collect();
            shac_oracles::check::dot_product_test_random(&check, vjp, &theta, rng, opts)
        },
    }]
}
