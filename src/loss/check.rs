//! The actor loss as a [`GenericFunction`] for the gradient oracles, and its `shac check` entry.

use nalgebra::RealField;
use rand::{Rng, RngExt};
use shac_oracles::check::{dot_product_test_random, standard_normal_vec};
use shac_oracles::{GenericFunction, NamedCheck};

use super::actor::{actor_loss, actor_loss_vjp};
use super::window::{LossParams, LossWeights, Window};
use crate::scalar::Real;

/// x = [rewards (N·h), next_values (N·h)] ↦ (L₀, L_λ) for fixed masks, γ and λ. Its VJP with
/// cotangent (ȳ₀, ȳ_λ) is [`actor_loss_vjp`] with weights (ȳ₀, ȳ_λ), so the dot-product test
/// checks the adjoints of both losses at once.
#[derive(Debug, Clone)]
pub struct ActorLossFunction {
    /// N.
    pub n_envs: usize,
    /// h.
    pub horizon: usize,
    /// The termination mask, env-major.
    pub terminated: Vec<bool>,
    /// The truncation mask, env-major.
    pub truncated: Vec<bool>,
    /// γ.
    pub gamma: f64,
    /// λ.
    pub lambda: f64,
}

impl ActorLossFunction {
    /// The window x = [rewards, next_values] describes, with this instance's masks.
    fn window<'a, T: Real>(&'a self, x: &'a [T]) -> Window<'a, T> {
        let size = self.n_envs * self.horizon;
        Window::new(self.n_envs, self.horizon, &x[..size], &x[size..], &self.terminated, &self.truncated)
            .expect("ActorLossFunction: inconsistent shapes")
    }

    fn params(&self, weights: LossWeights) -> LossParams {
        LossParams { gamma: self.gamma, lambda: self.lambda, weights }
    }

    /// Jᵀȳ for the oracles: the gradient of ȳ₀·L₀ + ȳ_λ·L_λ, as [d_rewards, d_next_values].
    pub fn vjp(&self, x: &[f64], ybar: &[f64]) -> Vec<f64> {
        let window = self.window(x);
        let weights = LossWeights { l0: ybar[0], l_lambda: ybar[1] };
        let grad = actor_loss_vjp(&window, &self.params(weights), 1.0);
        [grad.d_rewards, grad.d_next_values].concat()
    }

    /// A random instance: N ∈ 1..=4, h ∈ 1..=8, masks with probability ¼ each, γ, λ ∈ [0, 1],
    /// and inputs from N(0, 1).
    pub fn random<R: Rng + ?Sized>(rng: &mut R) -> (Self, Vec<f64>) {
        let n_envs = rng.random_range(1..=4);
        let horizon = rng.random_range(1..=8);
        let size = n_envs * horizon;
        let mut mask = || (0..size).map(|_| rng.random::<f64>() < 0.25).collect::<Vec<_>>();
        let (terminated, truncated) = (mask(), mask());
        let f = ActorLossFunction {
            n_envs,
            horizon,
            terminated,
            truncated,
            gamma: rng.random(),
            lambda: rng.random(),
        };
        let x = standard_normal_vec(rng, 2 * size);
        (f, x)
    }
}

impl GenericFunction for ActorLossFunction {
    fn input_dim(&self) -> usize {
        2 * self.n_envs * self.horizon
    }

    fn output_dim(&self) -> usize {
        2
    }

    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let window = self.window(x);
        let out = actor_loss(&window, &self.params(LossWeights { l0: 1.0, l_lambda: 0.0 }));
        vec![out.l0, out.l_lambda]
    }
}

/// The loss layer's entries in `shac check`.
pub fn selfchecks() -> Vec<NamedCheck> {
    vec![NamedCheck {
        name: "loss: L₀ and L_λ adjoint (random N, h, γ, λ, termination/truncation masks)",
        run: |rng, opts| {
            let (f, x) = ActorLossFunction::random(rng);
            dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
        },
    }]
}
