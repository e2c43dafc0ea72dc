//! The actor gradients of the estimator variants (`aobg-*`, `zobg-*`), built from one SHAC
//! window: the first-order batched gradient (FoBG), a zeroth-order one, and their blend by the
//! α rule (Suh et al. 2022, §3–4; Strozzi & Kick 2024, §3.1).
//!
//! Every estimator here targets the gradient of the same objective, the **stochastic** window
//! loss L = (1/N) Σᵢ Fᵢ of the Gaussian policy, with Fᵢ = N·Lᵢ the loss of environment i alone
//! (its own window loss with normalisation 1/h), from the window's start states. Samples are per
//! environment, unscaled; means and variances come from `crate::estimators`.
//!
//! - FoBG samples g₁ᵢ = ∇_θ Fᵢ: the reverse sweep's per-environment shares, times N.
//! - Theoretical ZoBG (Suh's policy form, noise on every step of the window): the training
//!   rollout's own noise wₜ = σ ⊙ εₜ on the pre-tanh action, the baseline Fᵢ(0) a noise-free
//!   rollout from the same start states, and g₀ᵢ = ΔFᵢ Σₜ D_θμ(sₜⁱ)ᵀ (wₜ/σ²) for the mean
//!   network (the policy VJP of `estimators::zobg_samples`, with the policy's per-dimension σ),
//!   and for logstd_j the score-function term ΔFᵢ Σₜ (ε²ₜⱼ − 1) (the same likelihood-ratio
//!   estimator: ∂/∂log σⱼ of log N(w; 0, σ²) is ε²ⱼ − 1). g₀ᵢ and g₁ᵢ come from the same
//!   trajectory, so the α rule is given the covariance of the two means
//!   (`estimators::mean_covariance`).
//! - Empirical cGSG (Berahas et al. 2022): `estimators::cgsg` in weight space with
//!   σ = `cgsg_sigma` and `cgsg_queries` directions. Each evaluation is a rollout of the
//!   perturbed **stochastic** policy from the window's start states (the current observation),
//!   so logstd is perturbed like any weight and the cGSG estimates ∇_θ of the same objective as
//!   the FoBG, σ included. The two sides θ ± σuₖ of query k share their policy noise (common
//!   random numbers, a stream named by k), so the central difference carries only what the
//!   perturbation changes. That noise is drawn afresh, independent of the training window's:
//!   given the start states, the cGSG and the FoBG are then independent estimates, as the α
//!   rule assumes (Suh draws separate sample sets). Reusing the window's own ε instead would make
//!   the cGSG the FoBG plus direction noise, a covariance the rule cannot use (it would always
//!   pick the FoBG).
//! - AoBG: `estimators::aobg` with γ = `alpha_bound` and ε = 0 (the seed paper treats γ − ε as
//!   one hyperparameter), or ε from the vector Bernstein bound (`alpha_epsilon = "bernstein"`);
//!   the `zobg-*` variants use α = 0 and log the rest.
//!
//! [`WindowStart::sim_steps`] counts every control step these rollouts simulate (the training
//! window's steps are counted by the trainer).

use rand::SeedableRng;

use crate::envs::{BatchSnapshot, BatchedEnv, Task};
use crate::estimators::{
    aobg_correlated, cgsg, fobg, mean_covariance, zobg_samples, AobgParams, AobgStats, BatchedGradient, Confidence,
    EstimatorError, NoiseStd, ZobgRollout,
};
use crate::loss::{actor_loss, LossParams, Window};
use crate::nn::{Actor, ActorTape, ActorWorkspace, Critic, RunningMeanStd};

use super::config::{AlphaEpsilon, TrainConfig, ZerothOrder};
use super::rollout::{rollout, WindowRecord};

/// Fᵢ = N·Lᵢ, each environment's window loss on its own (normalised by h, not N·h).
pub fn per_env_losses<P>(rec: &WindowRecord<P>, params: &LossParams) -> Vec<f64> {
    let h = rec.horizon;
    (0..rec.num_envs)
        .map(|i| {
            let r = i * h..(i + 1) * h;
            let w = Window::new(1, h, &rec.rewards[r.clone()], &rec.next_values[r.clone()], &rec.terminated[r.clone()], &rec.truncated[r])
                .expect("a slice of a valid window is valid");
            actor_loss(&w, params).loss
        })
        .collect()
}

/// The FoBG samples from the per-environment shares of ∂L/∂θ: g₁ᵢ = N·shareᵢ.
pub fn first_order_samples(per_env: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = per_env.len() as f64;
    per_env.iter().map(|g| g.iter().map(|x| x * n).collect()).collect()
}

/// What the zeroth-order estimators need to re-run the window from its start.
pub struct WindowStart<'a, K: Task> {
    /// The environments, to be restored and rolled out again.
    pub env: &'a mut BatchedEnv<K>,
    /// Their state at the window start.
    pub start: &'a BatchSnapshot,
    /// The live normaliser as it was at the window start.
    pub obs_rms: &'a RunningMeanStd,
    /// The target critic.
    pub target_critic: &'a Critic,
    /// h.
    pub horizon: usize,
    /// The loss settings.
    pub params: &'a LossParams,
    /// Control steps simulated from the window start so far (all environments).
    pub sim_steps: u64,
}

impl<K: Task> WindowStart<'_, K> {
    /// A rollout of `actor` from the window start, stochastic with its noise from `noise` or
    /// noise-free; returns its record. The environments are left wherever the rollout took them
    /// (the caller restores them).
    fn rollout_from_start(&mut self, actor: &Actor, noise: Option<&mut rand_chacha::ChaCha8Rng>) -> WindowRecord<K::Tape> {
        self.env.restore(self.start).expect("a snapshot of this batch");
        let mut rms = self.obs_rms.clone();
        let mut rec = WindowRecord::default();
        // A noise-free rollout never draws from its RNG.
        let mut unused = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let stochastic = noise.is_some();
        let rng = noise.unwrap_or(&mut unused);
        rollout(self.env, actor, self.target_critic, &mut rms, rng, self.horizon, stochastic, &mut rec, |_, _| {});
        self.sim_steps += (rec.num_envs * rec.horizon) as u64;
        rec
    }

    /// The window loss L of a rollout from the window start (NaN if the window is invalid).
    fn loss_of(&mut self, actor: &Actor, noise: Option<&mut rand_chacha::ChaCha8Rng>) -> f64 {
        let rec = self.rollout_from_start(actor, noise);
        let w = Window::new(rec.num_envs, rec.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated);
        w.map_or(f64::NAN, |w| actor_loss(&w, self.params).loss)
    }

    /// The empirical objective of query `query`: the stochastic window loss of the policy with
    /// weights `theta`, its noise from stream `query` of the key `noise_key` (common random
    /// numbers for both sides of a query).
    pub fn stochastic_loss(&mut self, actor: &Actor, theta: &[f64], noise_key: u64, query: usize) -> f64 {
        let perturbed = Actor::from_params(actor.mlp().clone(), theta.to_vec()).expect("same layout");
        let mut noise = rand_chacha::ChaCha8Rng::seed_from_u64(noise_key);
        noise.set_stream(query as u64);
        self.loss_of(&perturbed, Some(&mut noise))
    }
}

/// The per-environment samples g₀ᵢ of Suh's ZoBG over the window (module doc) for the noisy
/// training window `rec` of `actor`, unscaled.
pub fn zobg_theoretical_samples<K: Task>(
    start: &mut WindowStart<'_, K>,
    actor: &Actor,
    rec: &WindowRecord<K::Tape>,
) -> Result<Vec<Vec<f64>>, EstimatorError> {
    let (n, h) = (rec.num_envs, rec.horizon);
    let (od, ad) = (actor.obs_dim(), actor.act_dim());
    let noisy = per_env_losses(rec, start.params);
    let baseline = per_env_losses(&start.rollout_from_start(actor, None), start.params);
    let sigma: Vec<f64> = actor.logstd().iter().map(|l| l.exp()).collect();
    // Per environment, time-major h × act_dim: wₜ = σ ⊙ εₜ, and σ repeated for every step.
    let noise: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..h)
                .flat_map(|t| {
                    let eps = rec.actor_tapes[t].noise().expect("training rollouts are stochastic");
                    (0..ad).map(move |j| eps[i * ad + j])
                })
                .enumerate()
                .map(|(k, e)| e * sigma[k % ad])
                .collect()
        })
        .collect();
    let sigma_per_coordinate: Vec<f64> = (0..h * ad).map(|k| sigma[k % ad]).collect();
    let rollouts: Vec<ZobgRollout> = (0..n)
        .map(|i| ZobgRollout { value_noisy: noisy[i], value_baseline: baseline[i], noise: &noise[i] })
        .collect();
    // Σₜ D_θμ(sₜⁱ)ᵀ cₜ: the deterministic (ε = 0) policy VJP replayed row by row.
    let policy_vjp = |i: usize, c: &[f64]| -> Vec<f64> {
        let mut g = vec![0.0; actor.num_params()];
        let (mut tape, mut ws) = (ActorTape::new(), ActorWorkspace::new());
        for t in 0..h {
            actor.forward(&rec.norm_obs[t][i * od..(i + 1) * od], None, &mut tape);
            actor.vjp_pre_tanh(&tape, &c[t * ad..(t + 1) * ad], None, &mut g, &mut ws);
        }
        g
    };
    let mut samples = zobg_samples(&rollouts, NoiseStd::PerCoordinate(&sigma_per_coordinate), &policy_vjp)?;
    // The logstd coordinates: the score-function terms replace the policy VJP's zero entries.
    let off = actor.logstd_offset();
    for (i, g) in samples.iter_mut().enumerate() {
        for j in 0..ad {
            let score: f64 =
                (0..h).map(|t| rec.actor_tapes[t].noise().expect("stochastic")[i * ad + j].powi(2) - 1.0).sum();
            g[off + j] = (noisy[i] - baseline[i]) * score;
        }
    }
    Ok(samples)
}

/// The cGSG in weight space on the stochastic objective (module doc), directions and the
/// noise key from `rng`.
pub fn cgsg_empirical<K: Task>(
    start: &mut WindowStart<'_, K>,
    actor: &Actor,
    sigma: f64,
    queries: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<BatchedGradient, EstimatorError> {
    let noise_key: u64 = rand::Rng::next_u64(rng);
    cgsg(actor.params(), sigma, queries, |k, theta| start.stochastic_loss(actor, theta, noise_key, k), rng)
}

/// The AoBG settings of a configuration: γ = `alpha_bound`, and ε = 0 or the Bernstein radius
/// with L the largest per-sample norm and δ = `alpha_delta`.
pub fn aobg_params(cfg: &TrainConfig) -> AobgParams {
    let confidence = match cfg.alpha_epsilon {
        AlphaEpsilon::Zero => Confidence::Fixed(0.0),
        AlphaEpsilon::Bernstein => Confidence::BernsteinSampleMax { delta: cfg.alpha_delta },
    };
    AobgParams { gamma: cfg.alpha_bound, confidence }
}

/// The actor gradient of an estimator variant (`aobg-*`, `zobg-*`) and its statistics, from the
/// training window `rec` of `actor` and its per-environment first-order shares `per_env`:
/// FoBG and ZoBG (theoretical variants) or cGSG (empirical ones), blended by the α rule, or
/// α = 0 for the `zobg-*` variants. The rollouts it needs start from `start` (counted in
/// `start.sim_steps`); `rng` gives the cGSG's directions and noise.
pub fn estimator_gradient<K: Task>(
    cfg: &TrainConfig,
    start: &mut WindowStart<'_, K>,
    actor: &Actor,
    rec: &WindowRecord<K::Tape>,
    per_env: &[Vec<f64>],
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<(Vec<f64>, AobgStats), EstimatorError> {
    let g1 = first_order_samples(per_env);
    let first = fobg(&g1)?;
    let (zeroth, covariance) = match cfg.algo.zeroth_order() {
        Some(ZerothOrder::ActionNoise) => {
            let g0 = zobg_theoretical_samples(start, actor, rec)?;
            (BatchedGradient::from_samples("ZoBG", &g0)?, mean_covariance(&g1, &g0)?)
        }
        _ => (cgsg_empirical(start, actor, cfg.cgsg_sigma, cfg.cgsg_queries, rng)?, 0.0),
    };
    let est = aobg_correlated(&first, &zeroth, covariance, &aobg_params(cfg))?;
    if cfg.algo.blends() {
        Ok((est.gradient, est.stats))
    } else {
        Ok((zeroth.mean, AobgStats { alpha: 0.0, ..est.stats }))
    }
}
