//! The SHAC training loop (Xu et al. 2022, SHAC, Algorithm 1; DiffRL's `algorithms/shac.py`): per epoch, the learning-rate schedule, one
//! actor step on the short-horizon loss through the simulator, the critic's TD(λ) fit and the
//! target critic's Polyak update, then one row of metrics.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::audit::{self, AuditError, AuditInput, Auditor};
use super::config::{Algo, TrainConfig};
use super::critic_fit::{dataset, fit_critic};
use super::phase::PhaseTimes;
use super::variants::{estimator_gradient, WindowStart};
use super::metrics::{EpisodeTracker, EpochMetrics};
use super::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord, VALUE_LIMIT};
use crate::envs::rng::RngSnapshot;
use crate::envs::{BatchSnapshot, BatchedEnv, Task};
use crate::estimators::EstimatorError;
use crate::loss::{actor_loss, actor_loss_vjp, LossError, LossParams, LossWeights, Window};
use crate::nn::{clip_grad_norm, polyak_update, Actor, Adam, AdamConfig, Critic, LinearLrDecay, NnError, RunningMeanStd};

/// The largest actor gradient norm (before clipping) the reference trains on.
pub const GRAD_NORM_LIMIT: f64 = 1e6;

/// Why training stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The actor's gradient norm was NaN/Inf or above [`GRAD_NORM_LIMIT`].
    #[error("epoch {epoch}: actor gradient norm {norm} is NaN or above 1e6; stopping (try a lower actor_lr)")]
    GradientExplosion {
        /// The epoch.
        epoch: usize,
        /// The norm before clipping.
        norm: f64,
    },
    /// A bootstrap value exceeded [`VALUE_LIMIT`] in magnitude.
    #[error("epoch {epoch}: a terminal value V′ = {value} exceeds 1e6 in magnitude; stopping")]
    ValueExplosion {
        /// The epoch.
        epoch: usize,
        /// The value.
        value: f64,
    },
    /// The loss refused its window (non-finite reward or value).
    #[error("epoch {epoch}: {source}")]
    Loss {
        /// The epoch.
        epoch: usize,
        /// The loss's error.
        source: LossError,
    },
    /// A network operation failed (non-finite critic gradient, bad shapes).
    #[error("epoch {epoch}: {source}")]
    Nn {
        /// The epoch.
        epoch: usize,
        /// The network's error.
        source: NnError,
    },
    /// A gradient estimator refused its samples (too few, non-finite).
    #[error("epoch {epoch}: {source}")]
    Estimator {
        /// The epoch.
        epoch: usize,
        /// The estimator's error.
        source: EstimatorError,
    },
    /// A checkpoint does not fit the configuration.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// The in-run gradient audit found a gradient that disagrees with the dual numbers.
    #[error(transparent)]
    Audit(Box<AuditError>),
    /// The audit log could not be written.
    #[error("{path}: {source}")]
    AuditLog {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Everything a run's future depends on; serialised as the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainerState {
    /// The run's configuration.
    pub config: TrainConfig,
    /// The next epoch to run.
    pub epoch: usize,
    /// Control steps simulated so far (all environments).
    pub env_steps: u64,
    /// Training seconds so far.
    pub wall_seconds: f64,
    /// The policy.
    pub actor: Actor,
    /// The critic.
    pub critic: Critic,
    /// The target critic V′.
    pub target_critic: Critic,
    /// The actor's optimiser.
    pub actor_opt: Adam,
    /// The critic's optimiser.
    pub critic_opt: Adam,
    /// The live observation normaliser.
    pub obs_rms: RunningMeanStd,
    /// The policy-noise stream.
    pub rng: RngSnapshot,
    /// The environments.
    pub envs: BatchSnapshot,
    /// Episode returns.
    pub tracker: EpisodeTracker,
    /// All completed epochs' metrics.
    pub metrics: Vec<EpochMetrics>,
}

/// A SHAC run on task `K`.
pub struct Trainer<K: Task> {
    /// The configuration.
    pub config: TrainConfig,
    env: BatchedEnv<K>,
    actor: Actor,
    critic: Critic,
    target_critic: Critic,
    actor_opt: Adam,
    critic_opt: Adam,
    obs_rms: RunningMeanStd,
    rng: ChaCha8Rng,
    tracker: EpisodeTracker,
    epoch: usize,
    env_steps: u64,
    wall_seconds: f64,
    metrics: Vec<EpochMetrics>,
    record: WindowRecord<K::Tape>,
    sweep: SweepWorkspace,
    times: PhaseTimes,
    /// The in-run gradient audit (`train::audit`).
    pub auditor: Auditor,
}

/// The trainer's own stream: key from the seed, stream 0 (environments use 1…N).
fn trainer_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

impl<K: Task> Trainer<K> {
    /// A fresh run: networks initialised from the seed, environments reset.
    pub fn new(task: K, config: TrainConfig) -> Result<Self, TrainError> {
        let nn_err = |source| TrainError::Nn { epoch: 0, source };
        let mut rng = trainer_rng(config.seed);
        let (od, ad) = (task.obs_dim(), task.act_dim());
        let mut actor = Actor::new(od, &config.actor_hidden, ad, &mut rng).map_err(nn_err)?;
        let ls = actor.logstd_offset();
        actor.params_mut()[ls..].fill(config.actor_logstd_init);
        let critic = Critic::new(od, &config.critic_hidden, &mut rng).map_err(nn_err)?;
        let adam = |lr, n| Adam::new(n, AdamConfig { lr, beta1: config.betas[0], beta2: config.betas[1], ..AdamConfig::default() });
        Ok(Self {
            env: BatchedEnv::new(task, config.num_envs, config.seed, config.stochastic_init),
            actor_opt: adam(config.actor_lr, actor.num_params()),
            critic_opt: adam(config.critic_lr, critic.num_params()),
            target_critic: critic.clone(),
            obs_rms: RunningMeanStd::new(od),
            tracker: EpisodeTracker::new(config.num_envs),
            actor,
            critic,
            rng,
            config,
            epoch: 0,
            env_steps: 0,
            wall_seconds: 0.0,
            metrics: Vec::new(),
            record: WindowRecord::taped(),
            times: PhaseTimes::default(),
            sweep: SweepWorkspace::default(),
            auditor: Auditor::default(),
        })
    }

    /// A run resumed from a saved state.
    pub fn from_state(task: K, s: TrainerState) -> Result<Self, TrainError> {
        let cfg = &s.config;
        let ok = s.actor.obs_dim() == task.obs_dim()
            && s.actor.act_dim() == task.act_dim()
            && s.critic.obs_dim() == task.obs_dim()
            && s.tracker.running.len() == cfg.num_envs;
        if !ok {
            return Err(TrainError::Checkpoint(format!("it does not fit task {} with {} environments", task.name(), cfg.num_envs)));
        }
        let mut env = BatchedEnv::new(task, cfg.num_envs, cfg.seed, cfg.stochastic_init);
        env.restore(&s.envs).map_err(TrainError::Checkpoint)?;
        let rng = s.rng.restore().ok_or_else(|| TrainError::Checkpoint("bad random-stream position".into()))?;
        Ok(Self {
            config: s.config,
            env,
            actor: s.actor,
            critic: s.critic,
            target_critic: s.target_critic,
            actor_opt: s.actor_opt,
            critic_opt: s.critic_opt,
            obs_rms: s.obs_rms,
            rng,
            tracker: s.tracker,
            epoch: s.epoch,
            env_steps: s.env_steps,
            wall_seconds: s.wall_seconds,
            metrics: s.metrics,
            record: WindowRecord::taped(),
            times: PhaseTimes::default(),
            sweep: SweepWorkspace::default(),
            auditor: Auditor::default(),
        })
    }

    /// The saved state (the checkpoint's content).
    pub fn state(&self) -> TrainerState {
        TrainerState {
            config: self.config.clone(),
            epoch: self.epoch,
            env_steps: self.env_steps,
            wall_seconds: self.wall_seconds,
            actor: self.actor.clone(),
            critic: self.critic.clone(),
            target_critic: self.target_critic.clone(),
            actor_opt: self.actor_opt.clone(),
            critic_opt: self.critic_opt.clone(),
            obs_rms: self.obs_rms.clone(),
            rng: RngSnapshot::of(&self.rng),
            envs: self.env.snapshot(),
            tracker: self.tracker.clone(),
            metrics: self.metrics.clone(),
        }
    }

    /// The next epoch to run.
    pub fn epoch(&self) -> usize {
        self.epoch
    }
    /// Whether every configured epoch has run.
    pub fn finished(&self) -> bool {
        self.epoch >= self.config.epochs
    }
    /// Wall time per phase over the epochs this trainer ran (not saved in checkpoints).
    pub fn phase_times(&self) -> &PhaseTimes {
        &self.times
    }

    /// The completed epochs' metrics.
    pub fn metrics(&self) -> &[EpochMetrics] {
        &self.metrics
    }
    /// The policy.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }
    /// The live observation normaliser.
    pub fn obs_rms(&self) -> &RunningMeanStd {
        &self.obs_rms
    }

    /// The actor loss: the TD(λ) blend for `shac-td`, the seed code's sign for `shac-td-seed`,
    /// L₀ for every other variant.
    fn loss_weights(&self) -> LossWeights {
        match self.config.algo {
            Algo::ShacTd => LossWeights::blend(self.config.td_blend_alpha),
            Algo::ShacTdSeed => LossWeights::seed_code(self.config.td_blend_alpha),
            _ => LossWeights::blend(1.0),
        }
    }

    /// Runs one epoch and returns its metrics.
    pub fn run_epoch(&mut self) -> Result<&EpochMetrics, TrainError> {
        let start = Instant::now();
        let epoch = self.epoch;
        let cfg = self.config.clone();
        let nn_err = |source| TrainError::Nn { epoch, source };
        let weights = self.loss_weights();
        let estimated = !matches!(cfg.algo, Algo::Shac | Algo::ShacTd | Algo::ShacTdSeed);
        let window_start = estimated.then(|| (self.env.snapshot(), self.obs_rms.clone()));
        // 1. Learning rates.
        let decay = |lr0| LinearLrDecay::new(lr0, cfg.lr_end, cfg.epochs).map(|d| d.at(epoch)).map_err(nn_err);
        self.actor_opt.config.lr = decay(cfg.actor_lr)?;
        self.critic_opt.config.lr = decay(cfg.critic_lr)?;
        // 2. Actor: rollout, loss, reverse sweep, clip, Adam.
        let tracker = &mut self.tracker;
        rollout(
            &mut self.env,
            &self.actor,
            &self.target_critic,
            &mut self.obs_rms,
            &mut self.rng,
            cfg.horizon,
            true,
            &mut self.record,
            |rewards, done| tracker.record(rewards, done),
        );
        let rec = &self.record;
        if let Some(v) = rec.next_values.iter().find(|v| v.is_nan() || v.abs() > VALUE_LIMIT) {
            return Err(TrainError::ValueExplosion { epoch, value: *v });
        }
        let loss_err = |source| TrainError::Loss { epoch, source };
        let params = LossParams::new(cfg.gamma, cfg.lambda, weights).map_err(loss_err)?;
        let window = Window::new(cfg.num_envs, cfg.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated)
            .map_err(loss_err)?;
        let loss = actor_loss(&window, &params);
        let dloss = actor_loss_vjp(&window, &params, 1.0);
        let mut grad = vec![0.0; self.actor.num_params()];
        let audit_due = audit::due(epoch, cfg.epochs, cfg.audit_every);
        let mut per_env = (estimated || audit_due).then(|| vec![vec![0.0; self.actor.num_params()]; cfg.num_envs]);
        reverse_sweep(
            self.env.task(),
            &self.actor,
            &self.target_critic,
            rec,
            &dloss.d_rewards,
            &dloss.d_next_values,
            &mut grad,
            per_env.as_deref_mut(),
            &mut self.sweep,
        );
        let (inputs, targets) = dataset(&rec.norm_obs, &loss.critic_targets, cfg.num_envs);
        let audit = match (audit_due, per_env.as_deref()) {
            (true, Some(per_env)) => Some(self.auditor.audit(&AuditInput {
                epoch,
                config: &cfg,
                task: self.env.task(),
                actor: &self.actor,
                target_critic: &self.target_critic,
                record: rec,
                params: &params,
                per_env,
                critic: &self.critic,
                critic_inputs: &inputs,
                critic_targets: &targets,
            })?),
            _ => None,
        };
        let est_err = |source| TrainError::Estimator { epoch, source };
        let mut sim_steps = (cfg.num_envs * cfg.horizon) as u64;
        let stats = match (per_env, window_start) {
            (Some(per_env), Some((start, rms))) => {
                let after = self.env.snapshot();
                let mut from = WindowStart {
                    env: &mut self.env,
                    start: &start,
                    obs_rms: &rms,
                    target_critic: &self.target_critic,
                    horizon: cfg.horizon,
                    params: &params,
                    sim_steps: 0,
                };
                let (g, stats) = estimator_gradient(&cfg, &mut from, &self.actor, rec, &per_env, &mut self.rng).map_err(est_err)?;
                sim_steps += from.sim_steps;
                self.env.restore(&after).map_err(TrainError::Checkpoint)?;
                grad = g;
                Some(stats)
            }
            _ => None,
        };
        let norm = match clip_grad_norm(&mut grad, cfg.grad_norm) {
            Ok(n) if n <= GRAD_NORM_LIMIT => n,
            Ok(n) => return Err(TrainError::GradientExplosion { epoch, norm: n }),
            Err(_) => return Err(TrainError::GradientExplosion { epoch, norm: f64::NAN }),
        };
        self.actor_opt.step(self.actor.params_mut(), &grad);
        // 3–4. Critic: TD(λ) targets (constants), minibatch fit on the time-major dataset.
        let (n, h) = (cfg.num_envs, cfg.horizon);
        let critic = &mut self.critic;
        let critic_opt = &mut self.critic_opt;
        let mut fit_seconds = 0.0;
        let critic_loss = PhaseTimes::time(&mut fit_seconds, || {
            fit_critic(critic, critic_opt, &inputs, &targets, cfg.critic_iterations, cfg.num_batch, cfg.grad_norm)
        })
        .map_err(nn_err)?;
        // 6. Target critic.
        polyak_update(self.target_critic.params_mut(), self.critic.params(), cfg.target_alpha);
        // 5. Record.
        self.env_steps += (n * h) as u64;
        let sim_steps = self.metrics.last().map_or(0, |m| m.sim_steps) + sim_steps;
        let elapsed = start.elapsed().as_secs_f64();
        self.wall_seconds += elapsed;

        let logstd = self.actor.logstd();
        self.metrics.push(EpochMetrics {
            epoch,
            env_steps: self.env_steps,
            sim_steps,
            wall_seconds: self.wall_seconds,
            episode_reward: self.tracker.mean(),
            actor_loss: loss.loss,
            critic_loss,
            grad_norm: norm,
            alpha: stats.map(|s| s.alpha),
            sigma0_sq: stats.map(|s| s.sigma0_sq),
            sigma1_sq: stats.map(|s| s.sigma1_sq),
            bias_norm: stats.map(|s| s.bias_norm),
            policy_sigma: logstd.iter().map(|l| l.exp()).sum::<f64>() / logstd.len() as f64,
            invalid_steps: rec.invalid_steps,
            audit_rel_err_dual: audit.as_ref().map(|a| a.rel_err_dual),
            audit_rel_err_fd: audit.as_ref().map(|a| a.rel_err_fd),
        });
        let mut epoch_times = std::mem::take(&mut self.record.times);
        epoch_times.add(&std::mem::take(&mut self.sweep.times));
        epoch_times.critic += fit_seconds;
        epoch_times.total = elapsed;
        self.times.add(&epoch_times);
        self.epoch += 1;
        Ok(self.metrics.last().expect("just pushed"))
    }
}
