//! The zeroth-order and blended actor gradients of the AoBG/ZoBG variants (seed paper §3.1;
//! Suh et al. 2022; estimators-reference §1.2, §1.7), built from one SHAC window.
//!
//! Every estimator here targets the gradient of the same objective, the window's SHAC loss
//! L = (1/N) Σᵢ Fᵢ, with Fᵢ = N·Lᵢ the loss of environment i alone (its own window loss with
//! normalisation 1/h). Samples are per environment, unscaled; means and variances come from
//! `crate::estimators`.
//!
//! - FoBG samples g₁ᵢ = ∇_θ Fᵢ: the reverse sweep's per-environment shares, times N.
//! - Theoretical ZoBG (Suh's, noise on every step of the window): the training rollout's own
//!   noise wₜ = σ ⊙ εₜ on the pre-tanh action, the baseline Fᵢ(0) a noise-free rollout from the
//!   same start states, and g₀ᵢ = ΔFᵢ Σₜ D_θμ(sₜⁱ)ᵀ (wₜ/σ²) for the mean network (the policy VJP
//!   of `estimators::zobg_samples`, with the policy's per-dimension σ), and for
//!   logstd_j the score-function term ΔFᵢ Σₜ (ε²ₜⱼ − 1) (the same likelihood-ratio estimator:
//!   ∂/∂log σⱼ of log N(w; 0, σ²) is ε²ⱼ − 1).
//! - Empirical cGSG: `estimators::cgsg` in weight space with σ = `cgsg_sigma` and
//!   `cgsg_queries` directions; each evaluation is a noise-free rollout of the perturbed policy
//!   from the window's start states (the current observation: the seed's defect (e) avoided).
//! - AoBG: `estimators::aobg` with γ − ε = `alpha_bound` (ε = 0, γ = bound, as the seed paper
//!   treats γ − ε as one hyperparameter); the `zobg-*` variants use α = 0 and log the rest.

use rand::SeedableRng;

use crate::envs::{BatchSnapshot, BatchedEnv, Task};
use crate::estimators::{aobg, cgsg, fobg, zobg_samples, AobgParams, AobgStats, BatchedGradient, Confidence, EstimatorError, NoiseStd, ZobgRollout};
use crate::loss::{actor_loss, LossParams, Window};
use crate::nn::{Actor, ActorTape, ActorWorkspace, Critic, RunningMeanStd};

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

/// The FoBG ([`first_order_samples`], `estimators::fobg`).
pub fn first_order(per_env: &[Vec<f64>]) -> Result<BatchedGradient, EstimatorError> {
    fobg(&first_order_samples(per_env))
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
}

impl<K: Task> WindowStart<'_, K> {
    /// A noise-free rollout of `actor` from the window start; returns its record. The
    /// environments are left wherever the rollout took them (the caller restores them).
    fn noise_free(&mut self, actor: &Actor) -> WindowRecord<K::Tape> {
        self.env.restore(self.start).expect("a snapshot of this batch");
        let mut rms = self.obs_rms.clone();
        let mut rec = WindowRecord::default();
        // A noise-free rollout never draws from its RNG.
        let mut unused = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        rollout(self.env, actor, self.target_critic, &mut rms, &mut unused, self.horizon, false, &mut rec, |_, _| {});
        rec
    }
}

/// Suh's ZoBG over the window ([`zobg_theoretical_samples`]) with its variance.
pub fn zobg_theoretical<K: Task>(
    start: &mut WindowStart<'_, K>,
    actor: &Actor,
    rec: &WindowRecord<K::Tape>,
) -> Result<BatchedGradient, EstimatorError> {
    BatchedGradient::from_samples("ZoBG", &zobg_theoretical_samples(start, actor, rec)?)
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
    let baseline = per_env_losses(&start.noise_free(actor), start.params);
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

/// The cGSG in weight space (module doc), directions from `rng`.
pub fn cgsg_empirical<K: Task>(
    start: &mut WindowStart<'_, K>,
    actor: &Actor,
    sigma: f64,
    queries: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<BatchedGradient, EstimatorError> {
    let objective = |theta: &[f64]| -> f64 {
        let perturbed = Actor::from_params(actor.mlp().clone(), theta.to_vec()).expect("same layout");
        let rec = start.noise_free(&perturbed);
        let w = Window::new(rec.num_envs, rec.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated);
        w.map_or(f64::NAN, |w| actor_loss(&w, start.params).loss)
    };
    cgsg(actor.params(), sigma, queries, objective, rng)
}

/// The blended estimate and its statistics: α from the rule (`fixed_alpha = None`) or fixed.
pub fn blend(
    first: &BatchedGradient,
    zeroth: &BatchedGradient,
    bound: f64,
    fixed_alpha: Option<f64>,
) -> Result<(Vec<f64>, AobgStats), EstimatorError> {
    let est = aobg(first, zeroth, &AobgParams { gamma: bound, confidence: Confidence::Fixed(0.0) })?;
    match fixed_alpha {
        None => Ok((est.gradient, est.stats)),
        Some(a) => {
            let g = first.mean.iter().zip(&zeroth.mean).map(|(g1, g0)| a * g1 + (1.0 - a) * g0).collect();
            Ok((g, AobgStats { alpha: a, ..est.stats }))
        }
    }
}
