//! The SHAC training loop (Xu et al. 2022, SHAC, Algorithm 1; DiffRL's `algorithms/shac.py`): per epoch, the learning-rate schedule, one
//! actor step on the short-horizon loss through the simulator, the critic's TD(λ) fit and the
//! target critic's Polyak update, then one row of metrics.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::audit::{self, AuditError, AuditInput, Auditor};
use super::checkpoint::{check_finite, check_state, check_task, StateError};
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
    /// The environments' state could not be restored within an epoch (a batch snapshot that
    /// does not fit the batch it was taken from).
    #[error("epoch {epoch}: restoring the environments failed: {reason}")]
    Env {
        /// The epoch.
        epoch: usize,
        /// What did not fit.
        reason: String,
    },
    /// The epoch left a NaN or infinite number in the run's state or metrics (a diverging run:
    /// a learning rate too large, say); the trainer is rewound to the epoch's start.
    #[error("epoch {epoch}: the run diverged: {source}; stopping (try a lower actor_lr or lr_end)")]
    NonFinite {
        /// The epoch.
        epoch: usize,
        /// The first non-finite field.
        source: StateError,
    },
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

/// The learning part of a run: configuration, counters, networks, optimisers, normaliser and
/// episode tracker. The trainer works on it in place, and the checkpoint stores it as it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Learner {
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
    /// Episode returns.
    pub tracker: EpisodeTracker,
}

/// Everything a run's future depends on; serialised as the checkpoint's state. The live random
/// stream and environments of a [`Trainer`] appear here as their snapshots.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainerState {
    /// Networks, optimisers, counters.
    pub learner: Learner,
    /// The policy-noise stream.
    pub rng: RngSnapshot,
    /// The environments.
    pub envs: BatchSnapshot,
    /// All completed epochs' metrics.
    pub metrics: Vec<EpochMetrics>,
}

/// A SHAC run on task `K`.
pub struct Trainer<K: Task> {
    learner: Learner,
    metrics: Vec<EpochMetrics>,
    env: BatchedEnv<K>,
    rng: ChaCha8Rng,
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
        let env = BatchedEnv::new(task, config.num_envs, config.seed, config.stochastic_init);
        let learner = Learner {
            actor_opt: adam(config.actor_lr, actor.num_params()),
            critic_opt: adam(config.critic_lr, critic.num_params()),
            target_critic: critic.clone(),
            obs_rms: RunningMeanStd::new(od),
            tracker: EpisodeTracker::new(config.num_envs),
            actor,
            critic,
            config,
            epoch: 0,
            env_steps: 0,
            wall_seconds: 0.0,
        };
        Ok(Self::assemble(learner, Vec::new(), env, rng))
    }

    fn assemble(learner: Learner, metrics: Vec<EpochMetrics>, env: BatchedEnv<K>, rng: ChaCha8Rng) -> Self {
        Self { learner, metrics, env, rng, record: WindowRecord::taped(), sweep: SweepWorkspace::default(), times: PhaseTimes::default(), auditor: Auditor::default() }
    }

    /// A run resumed from a saved state, after checking every field against the configuration
    /// and the task ([`check_state`], [`check_task`]).
    pub fn from_state(task: K, s: TrainerState) -> Result<Self, StateError> {
        check_state(&s)?;
        check_task(&s, &task)?;
        let cfg = &s.learner.config;
        let mut env = BatchedEnv::new(task, cfg.num_envs, cfg.seed, cfg.stochastic_init);
        let invalid = |field: &str, reason: String| StateError::Invalid { field: field.into(), reason };
        env.restore(&s.envs).map_err(|reason| invalid("envs", reason))?;
        let rng = s.rng.restore().ok_or_else(|| invalid("rng.word_pos", "is not a whole number".into()))?;
        Ok(Self::assemble(s.learner, s.metrics, env, rng))
    }

    /// The saved state (the checkpoint's content).
    pub fn state(&self) -> TrainerState {
        TrainerState {
            learner: self.learner.clone(),
            rng: RngSnapshot::of(&self.rng),
            envs: self.env.snapshot(),
            metrics: self.metrics.clone(),
        }
    }

    /// The learning part of the state (networks, optimisers, counters).
    pub fn learner(&self) -> &Learner {
        &self.learner
    }
    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.learner.config
    }
    /// The next epoch to run.
    pub fn epoch(&self) -> usize {
        self.learner.epoch
    }
    /// Whether every configured epoch has run.
    pub fn finished(&self) -> bool {
        self.learner.epoch >= self.learner.config.epochs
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
        &self.learner.actor
    }
    /// The live observation normaliser.
    pub fn obs_rms(&self) -> &RunningMeanStd {
        &self.learner.obs_rms
    }

    /// The actor loss: the TD(λ) blend for `shac-td`, the seed code's sign for `shac-td-seed`,
    /// L₀ for every other variant.
    fn loss_weights(&self) -> LossWeights {
        match self.learner.config.algo {
            Algo::ShacTd => LossWeights::blend(self.learner.config.td_blend_alpha),
            Algo::ShacTdSeed => LossWeights::seed_code(self.learner.config.td_blend_alpha),
            _ => LossWeights::blend(1.0),
        }
    }

    /// Runs one epoch and returns its metrics. On an error the trainer is rewound to the
    /// epoch's start, so that [`Trainer::state`] is the last good state.
    pub fn run_epoch(&mut self) -> Result<&EpochMetrics, TrainError> {
        let (learner, rng, envs) = (self.learner.clone(), self.rng.clone(), self.env.snapshot());
        match self.advance() {
            Ok(()) => Ok(self.metrics.last().expect("just pushed")),
            Err(e) => {
                self.learner = learner;
                self.rng = rng;
                self.env.restore(&envs).expect("a snapshot of this very batch fits it");
                Err(e)
            }
        }
    }

    /// One epoch: learning rates, actor step, critic fit, target critic, metrics.
    fn advance(&mut self) -> Result<(), TrainError> {
        let start = Instant::now();
        let epoch = self.learner.epoch;
        let cfg = self.learner.config.clone();
        let nn_err = |source| TrainError::Nn { epoch, source };
        let weights = self.loss_weights();
        let estimated = !matches!(cfg.algo, Algo::Shac | Algo::ShacTd | Algo::ShacTdSeed);
        let window_start = estimated.then(|| (self.env.snapshot(), self.learner.obs_rms.clone()));
        // 1. Learning rates.
        let decay = |lr0| LinearLrDecay::new(lr0, cfg.lr_end, cfg.epochs).map(|d| d.at(epoch)).map_err(nn_err);
        self.learner.actor_opt.config.lr = decay(cfg.actor_lr)?;
        self.learner.critic_opt.config.lr = decay(cfg.critic_lr)?;
        // 2. Actor: rollout, loss, reverse sweep, clip, Adam.
        let tracker = &mut self.learner.tracker;
        rollout(
            &mut self.env,
            &self.learner.actor,
            &self.learner.target_critic,
            &mut self.learner.obs_rms,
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
        let mut grad = vec![0.0; self.learner.actor.num_params()];
        let audit_due = audit::due(epoch, cfg.epochs, cfg.audit_every);
        let mut per_env = (estimated || audit_due).then(|| vec![vec![0.0; self.learner.actor.num_params()]; cfg.num_envs]);
        reverse_sweep(
            self.env.task(),
            &self.learner.actor,
            &self.learner.target_critic,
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
                actor: &self.learner.actor,
                target_critic: &self.learner.target_critic,
                record: rec,
                params: &params,
                per_env,
                critic: &self.learner.critic,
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
                    target_critic: &self.learner.target_critic,
                    horizon: cfg.horizon,
                    params: &params,
                    sim_steps: 0,
                };
                let (g, stats) =
                    estimator_gradient(&cfg, &mut from, &self.learner.actor, rec, &per_env, &mut self.rng).map_err(est_err)?;
                sim_steps += from.sim_steps;
                self.env.restore(&after).map_err(|reason| TrainError::Env { epoch, reason })?;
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
        self.learner.actor_opt.step(self.learner.actor.params_mut(), &grad);
        // 3–4. Critic: TD(λ) targets (constants), minibatch fit on the time-major dataset.
        let (n, h) = (cfg.num_envs, cfg.horizon);
        let critic = &mut self.learner.critic;
        let critic_opt = &mut self.learner.critic_opt;
        let mut fit_seconds = 0.0;
        let critic_loss = PhaseTimes::time(&mut fit_seconds, || {
            fit_critic(critic, critic_opt, &inputs, &targets, cfg.critic_iterations, cfg.num_batch, cfg.grad_norm)
        })
        .map_err(nn_err)?;
        // 6. Target critic.
        polyak_update(self.learner.target_critic.params_mut(), self.learner.critic.params(), cfg.target_alpha);
        // 5. Record.
        self.learner.env_steps += (n * h) as u64;
        let sim_steps = self.metrics.last().map_or(0, |m| m.sim_steps) + sim_steps;
        let elapsed = start.elapsed().as_secs_f64();
        self.learner.wall_seconds += elapsed;

        let logstd = self.learner.actor.logstd();
        let row = EpochMetrics {
            epoch,
            env_steps: self.learner.env_steps,
            sim_steps,
            wall_seconds: self.learner.wall_seconds,
            episode_reward: self.learner.tracker.mean(),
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
        };
        check_finite(&self.learner, std::slice::from_ref(&row)).map_err(|source| TrainError::NonFinite { epoch, source })?;
        self.metrics.push(row);
        let mut epoch_times = std::mem::take(&mut self.record.times);
        epoch_times.add(&std::mem::take(&mut self.sweep.times));
        epoch_times.critic += fit_seconds;
        epoch_times.total = elapsed;
        self.times.add(&epoch_times);
        self.learner.epoch += 1;
        Ok(())
    }
}
