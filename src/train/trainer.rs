//! The SHAC training loop (Xu et al. 2022, SHAC, Algorithm 1; DiffRL's `algorithms/shac.py`): per epoch, the learning-rate schedule, one
//! actor step on the short-horizon loss through the simulator, the critic's TD(λ) fit and the
//! target critic's Polyak update, then one row of metrics.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::audit::{self, AuditError, AuditInput, Auditor};
use super::checkpoint::{check_finite, check_state, check_task, StateError};
use super::config::TrainConfig;
use super::critic_fit::{dataset, fit_critic, FitSettings};
use super::phase::PhaseTimes;
use super::variants::{estimator_gradient, WindowStart};
use super::metrics::{EpisodeTracker, EpochMetrics};
use super::rollout::{reverse_sweep, rollout, SweepWorkspace, WindowRecord, VALUE_LIMIT};
use crate::envs::rng::RngSnapshot;
use crate::envs::{BatchSnapshot, BatchedEnv, Task};
use crate::estimators::{AobgStats, EstimatorError};
use crate::loss::{actor_loss, actor_loss_vjp, LossError, LossParams, Window};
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

    /// One epoch, in the order of SHAC's Algorithm 1 (Xu et al. 2022): the learning rates, the
    /// window's rollout, the actor's loss and its first-order gradient, the audit (on the epochs
    /// that have one), the variant's estimator (for the `aobg-*`/`zobg-*` variants), the
    /// clipped Adam step, the critic fit and the target critic; then the epoch's metrics.
    fn advance(&mut self) -> Result<(), TrainError> {
        let start = Instant::now();
        let epoch = self.learner.epoch;
        let cfg = self.learner.config.clone();
        let mut times = PhaseTimes::default();
        self.set_learning_rates(&cfg)?;
        let window_start = cfg.algo.zeroth_order().map(|_| (self.env.snapshot(), self.learner.obs_rms.clone()));
        self.collect_window(&cfg)?;
        let weights = cfg.algo.loss_weights(cfg.td_blend_alpha);
        let params = LossParams::new(cfg.gamma, cfg.lambda, weights).map_err(|source| TrainError::Loss { epoch, source })?;
        let audit_due = audit::due(epoch, cfg.epochs, cfg.audit_every);
        let first = self.first_order_gradient(&cfg, &params, window_start.is_some() || audit_due)?;
        let (inputs, targets) = dataset(&self.record.norm_obs, &first.critic_targets, cfg.num_envs);
        let audit = match (audit_due, first.per_env.as_deref()) {
            (true, Some(per_env)) => Some(PhaseTimes::time(&mut times.audit, || self.audit_window(&cfg, &params, per_env, &inputs, &targets))?),
            _ => None,
        };
        let mut sim_steps = (cfg.num_envs * cfg.horizon) as u64;
        let (mut grad, stats) = match (first.per_env, window_start) {
            (Some(per_env), Some((env, obs_rms))) => {
                let (g, stats, steps) = self.estimate(&cfg, &params, &per_env, &env, &obs_rms)?;
                sim_steps += steps;
                (g, Some(stats))
            }
            _ => (first.grad, None),
        };
        let norm = self.actor_step(&cfg, &mut grad)?;
        let critic_loss = PhaseTimes::time(&mut times.critic, || self.critic_step(&cfg, &inputs, &targets))?;
        let elapsed = start.elapsed().as_secs_f64();
        self.record_epoch(EpochOutcome { elapsed, sim_steps, actor_loss: first.loss, critic_loss, grad_norm: norm, stats, audit }, times)
    }

    /// Step 1: the actor's and the critic's learning rates on their linear schedules.
    fn set_learning_rates(&mut self, cfg: &TrainConfig) -> Result<(), TrainError> {
        let epoch = self.learner.epoch;
        let decay = |lr0| LinearLrDecay::new(lr0, cfg.lr_end, cfg.epochs).map(|d| d.at(epoch)).map_err(|source| TrainError::Nn { epoch, source });
        self.learner.actor_opt.config.lr = decay(cfg.actor_lr)?;
        self.learner.critic_opt.config.lr = decay(cfg.critic_lr)?;
        Ok(())
    }

    /// Step 2: the window of h control steps of every environment under the stochastic policy,
    /// recorded with its step tapes; refused when a terminal value V′ exploded.
    fn collect_window(&mut self, cfg: &TrainConfig) -> Result<(), TrainError> {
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
        match self.record.next_values.iter().find(|v| v.is_nan() || v.abs() > VALUE_LIMIT) {
            Some(v) => Err(TrainError::ValueExplosion { epoch: self.learner.epoch, value: *v }),
            None => Ok(()),
        }
    }

    /// Step 3: the window's actor loss, its gradient through the simulator (the reverse sweep),
    /// and, when `per_env`, each environment's share of that gradient.
    fn first_order_gradient(&mut self, cfg: &TrainConfig, params: &LossParams, per_env: bool) -> Result<FirstOrder, TrainError> {
        let epoch = self.learner.epoch;
        let loss_err = |source| TrainError::Loss { epoch, source };
        let rec = &self.record;
        let window = Window::new(cfg.num_envs, cfg.horizon, &rec.rewards, &rec.next_values, &rec.terminated, &rec.truncated)
            .map_err(loss_err)?;
        let loss = actor_loss(&window, params);
        let dloss = actor_loss_vjp(&window, params, 1.0);
        let mut grad = vec![0.0; self.learner.actor.num_params()];
        let mut per_env = per_env.then(|| vec![vec![0.0; self.learner.actor.num_params()]; cfg.num_envs]);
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
        Ok(FirstOrder { loss: loss.loss, critic_targets: loss.critic_targets, grad, per_env })
    }

    /// Step 4 (on the epochs [`audit::due`] names): the in-run gradient audit of the window just
    /// used, and of the critic fit's gradient on one minibatch.
    fn audit_window(
        &mut self,
        cfg: &TrainConfig,
        params: &LossParams,
        per_env: &[Vec<f64>],
        critic_inputs: &[f64],
        critic_targets: &[f64],
    ) -> Result<audit::AuditRecord, TrainError> {
        self.auditor.audit(&AuditInput {
            epoch: self.learner.epoch,
            config: cfg,
            task: self.env.task(),
            actor: &self.learner.actor,
            target_critic: &self.learner.target_critic,
            record: &self.record,
            params,
            per_env,
            critic: &self.learner.critic,
            critic_inputs,
            critic_targets,
        })
    }

    /// Step 5 (estimator variants): the actor gradient of the variant's estimator
    /// ([`estimator_gradient`]) from the window's start `env`/`obs_rms`, its statistics, and
    /// the control steps its extra rollouts simulated. The environments end where the window
    /// left them.
    fn estimate(
        &mut self,
        cfg: &TrainConfig,
        params: &LossParams,
        per_env: &[Vec<f64>],
        env: &BatchSnapshot,
        obs_rms: &RunningMeanStd,
    ) -> Result<(Vec<f64>, AobgStats, u64), TrainError> {
        let epoch = self.learner.epoch;
        let after = self.env.snapshot();
        let mut from = WindowStart {
            env: &mut self.env,
            start: env,
            obs_rms,
            target_critic: &self.learner.target_critic,
            horizon: cfg.horizon,
            params,
            sim_steps: 0,
        };
        let (g, stats) = estimator_gradient(cfg, &mut from, &self.learner.actor, &self.record, per_env, &mut self.rng)
            .map_err(|source| TrainError::Estimator { epoch, source })?;
        let steps = from.sim_steps;
        self.env.restore(&after).map_err(|reason| TrainError::Env { epoch, reason })?;
        Ok((g, stats, steps))
    }

    /// Step 6: the gradient clipped to `grad_norm`, then Adam; returns the norm before clipping,
    /// refused when NaN or above [`GRAD_NORM_LIMIT`].
    fn actor_step(&mut self, cfg: &TrainConfig, grad: &mut [f64]) -> Result<f64, TrainError> {
        let epoch = self.learner.epoch;
        let norm = match clip_grad_norm(grad, cfg.grad_norm) {
            Ok(n) if n <= GRAD_NORM_LIMIT => n,
            Ok(n) => return Err(TrainError::GradientExplosion { epoch, norm: n }),
            Err(_) => return Err(TrainError::GradientExplosion { epoch, norm: f64::NAN }),
        };
        self.learner.actor_opt.step(self.learner.actor.params_mut(), grad);
        Ok(norm)
    }

    /// Steps 7–8: the critic's minibatch fit to the TD(λ) targets (constants) on the
    /// time-major dataset, then the target critic's Polyak update; returns the fit's loss.
    fn critic_step(&mut self, cfg: &TrainConfig, inputs: &[f64], targets: &[f64]) -> Result<f64, TrainError> {
        let epoch = self.learner.epoch;
        let l = &mut self.learner;
        let settings = FitSettings { iterations: cfg.critic_iterations, num_batch: cfg.num_batch, max_grad_norm: cfg.grad_norm, precision: cfg.critic_precision };
        let loss = fit_critic(&mut l.critic, &mut l.critic_opt, inputs, targets, &settings)
            .map_err(|source| TrainError::Nn { epoch, source })?;
        polyak_update(l.target_critic.params_mut(), l.critic.params(), cfg.target_alpha);
        Ok(loss)
    }

    /// Step 9: the counters and the epoch's row of metrics (refused when anything in the state
    /// or the row is not finite), and the epoch's phase times.
    fn record_epoch(&mut self, out: EpochOutcome, mut times: PhaseTimes) -> Result<(), TrainError> {
        let epoch = self.learner.epoch;
        let cfg = &self.learner.config;
        self.learner.env_steps += (cfg.num_envs * cfg.horizon) as u64;
        self.learner.wall_seconds += out.elapsed;
        let logstd = self.learner.actor.logstd();
        let row = EpochMetrics {
            epoch,
            env_steps: self.learner.env_steps,
            sim_steps: self.metrics.last().map_or(0, |m| m.sim_steps) + out.sim_steps,
            wall_seconds: self.learner.wall_seconds,
            episode_reward: self.learner.tracker.mean(),
            actor_loss: out.actor_loss,
            critic_loss: out.critic_loss,
            grad_norm: out.grad_norm,
            alpha: out.stats.map(|s| s.alpha),
            sigma0_sq: out.stats.map(|s| s.sigma0_sq),
            sigma1_sq: out.stats.map(|s| s.sigma1_sq),
            bias_norm: out.stats.map(|s| s.bias_norm),
            policy_sigma: logstd.iter().map(|l| l.exp()).sum::<f64>() / logstd.len() as f64,
            invalid_steps: self.record.invalid_steps,
            audit_rel_err_dual: out.audit.as_ref().map(|a| a.rel_err_dual),
            audit_rel_err_fd: out.audit.as_ref().map(|a| a.rel_err_fd),
        };
        check_finite(&self.learner, std::slice::from_ref(&row)).map_err(|source| TrainError::NonFinite { epoch, source })?;
        self.metrics.push(row);
        times.add(&std::mem::take(&mut self.record.times));
        times.add(&std::mem::take(&mut self.sweep.times));
        times.total = out.elapsed;
        self.times.add(&times);
        self.learner.epoch += 1;
        Ok(())
    }
}

/// The window's actor loss and its first-order gradient (step 3 of an epoch).
struct FirstOrder {
    /// The loss's value.
    loss: f64,
    /// The TD(λ) targets of the critic fit.
    critic_targets: Vec<f64>,
    /// ∂loss/∂θ through the simulator, over every environment.
    grad: Vec<f64>,
    /// Each environment's share of `grad`, when asked.
    per_env: Option<Vec<Vec<f64>>>,
}

/// What an epoch's steps produced, for its row of metrics (step 9).
struct EpochOutcome {
    elapsed: f64,
    sim_steps: u64,
    actor_loss: f64,
    critic_loss: f64,
    grad_norm: f64,
    stats: Option<AobgStats>,
    audit: Option<audit::AuditRecord>,
}
