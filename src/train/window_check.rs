//! The whole SHAC actor gradient of one window, as a [`GenericFunction`] of the actor's
//! parameters, for the oracles: the generic forward re-runs the window from its recorded start
//! states, noise and reset pattern (rollout through the task, frozen normaliser, target-critic
//! bootstrap, L₀/L_λ blend); its adjoint is [`reverse_sweep`] fed by [`actor_loss_vjp`], exactly
//! as training computes it. Used by `shac check` and `proptests/train.rs`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shac_oracles::GenericFunction;

use super::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord};
use crate::envs::{BatchedEnv, CartPole, Task};
use crate::loss::{actor_loss, actor_loss_vjp, LossParams, LossWeights, Window};
use crate::nn::{Actor, Critic, RunningMeanStd};
use crate::scalar::c;

/// One recorded CartPole window and what its loss depends on besides the actor's parameters.
pub struct WindowCheck {
    /// The actor (its parameters are the check's input point).
    pub actor: Actor,
    /// The target critic.
    pub critic: Critic,
    /// The recorded window.
    pub record: WindowRecord,
    /// The loss settings.
    pub params: LossParams,
    noise: Vec<Vec<f64>>,
}

impl WindowCheck {
    /// N = 3 environments, h = 5 steps, actor [6, 5], critic [6], a warmed-up normaliser;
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
        let noise = record.actor_tapes.iter().map(|t| t.noise().expect("stochastic").to_vec()).collect();
        Self { actor, critic, record, params, noise }
    }

    /// ∂L/∂θ by the training path (loss adjoint, then the reverse sweep), and each
    /// environment's share of it.
    pub fn gradient(&self) -> (Vec<f64>, Vec<Vec<f64>>) {
        let rec = &self.record;
        let w = Window::new(rec.num_envs, rec.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated)
            .expect("a recorded window is valid");
        let d = actor_loss_vjp(&w, &self.params, 1.0);
        let mut grad = vec![0.0; self.actor.num_params()];
        let mut per_env = vec![vec![0.0; self.actor.num_params()]; rec.num_envs];
        let mut ws = SweepWorkspace::default();
        reverse_sweep(&CartPole, &self.actor, &self.critic, rec, &d.d_rewards, &d.d_next_values, &mut grad, Some(&mut per_env), &mut ws);
        (grad, per_env)
    }
}

impl GenericFunction for WindowCheck {
    fn input_dim(&self) -> usize {
        self.actor.num_params()
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: nalgebra::RealField + Copy>(&self, theta: &[T]) -> Vec<T> {
        let task = CartPole;
        let rec = &self.record;
        let (n, h, sd) = (rec.num_envs, rec.horizon, task.state_dim());
        let frozen = rec.frozen.as_ref().expect("a recorded window");
        let crit: Vec<T> = self.critic.params().iter().map(|p| c(*p)).collect();
        let konst = |v: &[f64]| v.iter().map(|x| c::<T>(*x)).collect::<Vec<T>>();
        let mut states: Vec<Vec<T>> = (0..n).map(|i| konst(&rec.states[0][i * sd..(i + 1) * sd])).collect();
        let (mut rewards, mut values) = (vec![T::zero(); n * h], vec![T::zero(); n * h]);
        for t in 0..h {
            let obs: Vec<T> = states.iter().flat_map(|s| task.observation(s)).collect();
            let actions = self.actor.forward_generic(theta, &frozen.normalize_generic(&obs), Some(&self.noise[t]));
            for i in 0..n {
                let next = task.dynamics(&states[i], &actions[i..i + 1]);
                rewards[i * h + t] = task.reward(&next, &actions[i..i + 1]);
                let nobs = frozen.normalize_generic(&task.observation(&next));
                values[i * h + t] = self.critic.forward_generic(&crit, &nobs)[0];
                // A reset replaces the state by a constant (the gradient is cut).
                states[i] = if rec.done[t][i] && t + 1 < h { konst(&rec.states[t + 1][i * sd..(i + 1) * sd]) } else { next };
            }
        }
        let w = Window::new(n, h, &rewards, &values, &rec.terminated, &rec.truncated).expect("finite window");
        vec![actor_loss(&w, &self.params).loss]
    }
}

/// The self-check for `shac check`.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    vec![shac_oracles::NamedCheck {
        name: "train: SHAC window gradient (CartPole rollout with resets, bootstrap, L0/Llambda blend)",
        run: |rng, opts| {
            use rand::RngExt;
            let check = WindowCheck::new(rng.random(), rng.random_range(0.0..1.0));
            let theta = check.actor.params().to_vec();
            let (grad, _) = check.gradient();
            let vjp = |_x: &[f64], yb: &[f64]| grad.iter().map(|g| g * yb[0]).collect();
            shac_oracles::check::dot_product_test_random(&check, vjp, &theta, rng, opts)
        },
    }]
}
