//! The in-run gradient audit: every `audit_every` epochs (and at the first and the last), the
//! gradients the trainer has just formed are checked on the live window against the oracles.
//!
//! **Actor.** For `audit_envs` environments E and `audit_directions` random directions u in the
//! actor's parameter space, the directional derivative of the window loss through E is computed
//! three ways:
//! 1. the training path: Σ_{i∈E} of the reverse sweep's per-environment shares of ∂L/∂θ (the
//!    gradient handed to the optimiser, after the trainer's loss seeding, before clipping),
//!    dotted with u;
//! 2. dual numbers through the generic forward re-running that window (exact J·u,
//!    [`super::window_check::WindowLoss`]);
//! 3. central finite differences with the oracle's own error estimate.
//!
//! The dot-product harness of `shac_oracles::check` compares them. Adjoint against dual is a
//! code check: both are exact derivatives that differ only by rounding. Usually that rounding is
//! within the harness's tolerance (`DotOptions::exact_rel` relative to the magnitude
//! Σ|ȳᵢ|·|(J·u)ᵢ| + Σ|x̄ⱼ|·|uⱼ|). But the two are derivatives along two primal trajectories
//! that round differently (the training path's GEMM networks against the generic forward on
//! dual numbers), and late in training a window can be so chaotic that its derivative moves
//! far more than that tolerance when the parameters move by one unit in the last place. So a
//! disagreement beyond the tolerance is measured against the window's **rounding floor**
//! ([`rounding_floor`]): the largest change of the dual numbers' J·u under
//! [`FLOOR_PERTURBATIONS`] random 1-ulp perturbations of the parameters. Only a disagreement
//! beyond tolerance + floor is a bug; the run then stops and writes a failure file that
//! `shac check --replay` re-runs alone. The floor is logged, so an audit that could resolve
//! less than usual is visible (README, "Audited runs", has a measured case).
//!
//! Adjoint against FD is a measurement: over a long window through contact the exact gradient
//! of the sampled loss and the finite difference part ways (Suh et al. 2022, "Do differentiable
//! simulators give better policy gradients?", §3), and how far they part is logged.
//!
//! **Critic.** The first minibatch gradient of the epoch's critic fit
//! ([`super::critic_fit::minibatch_gradient`], at the critic's parameters before the fit)
//! against dual numbers and FD along one random direction, the same way; with an `f32` fit,
//! also the fit's `f32` gradient against that checked `f64` one.
//!
//! The audit reads the trainer's state and never writes to it, and its random choices (E, u)
//! come from a stream of their own, keyed by the run seed and the epoch: a run with audits is
//! bit for bit the run without.

mod critic;
mod integrity;
pub mod plot;
pub mod replay;
pub mod report;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shac_oracles::check::{dot_product_test, standard_normal_vec, DotOptions, DotProductReport, FailureKind};
use shac_oracles::GenericFunction;

pub use critic::{CriticMinibatch, PrecisionCheck, F32_FLOOR_FACTOR, F32_GRADIENT_TOL};

use super::config::TrainConfig;
use super::trainer::TrainError;
use super::rollout::WindowRecord;
use super::window_check::{RecordedWindow, WindowLoss};
use crate::envs::Task;
use crate::loss::LossParams;
use crate::nn::{Actor, Critic};

/// The audit log's file name in a run folder (one JSON object per line).
pub const AUDIT_LOG: &str = "audit.jsonl";

/// The failure file of an audit at `epoch`.
pub fn failure_file_name(epoch: usize) -> String {
    format!("audit_failure_{epoch}.json")
}

/// Whether epoch `epoch` of a run of `epochs` epochs is audited: every `every` epochs, and the
/// first and the last; never when `every` is 0.
pub fn due(epoch: usize, epochs: usize, every: usize) -> bool {
    every > 0 && (epoch.is_multiple_of(every) || epoch + 1 == epochs)
}

/// The harness settings of an in-run audit: the default tolerances, no per-coordinate
/// drill-down (that is `shac check --replay`'s job), and a vanishing derivative allowed (an
/// environment whose every step is invalid has none).
pub fn audit_options() -> DotOptions {
    DotOptions { drill_down_limit: 0, allow_zero: true, ..DotOptions::default() }
}

/// The three numbers of one direction and their comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DirectionCheck {
    /// ⟨∇L, u⟩ by the training path.
    pub adjoint: f64,
    /// J·u by dual numbers.
    pub dual: f64,
    /// J·u by central differences.
    pub fd: f64,
    /// The finite difference's error estimate.
    pub fd_error: f64,
    /// The harness's rounding scale |J·u| + Σ|∇Lⱼ·uⱼ|.
    pub magnitude: f64,
    /// |adjoint − dual| / magnitude.
    pub rel_err_dual: f64,
    /// |adjoint − fd| / magnitude.
    pub rel_err_fd: f64,
    /// The window's [`rounding_floor`], measured only when |adjoint − dual| exceeds the exact
    /// tolerance (0 otherwise).
    #[serde(default)]
    pub rounding_floor: f64,
}

impl DirectionCheck {
    fn from_report(r: &DotProductReport) -> Self {
        let rel = |d: f64| if r.magnitude > 0.0 { d / r.magnitude } else { 0.0 };
        DirectionCheck {
            adjoint: r.adjoint,
            dual: r.dual,
            fd: r.fd,
            fd_error: r.fd_error,
            magnitude: r.magnitude,
            rel_err_dual: rel((r.adjoint - r.dual).abs()),
            rel_err_fd: rel((r.adjoint - r.fd).abs()),
            rounding_floor: 0.0,
        }
    }
}

/// How many perturbations [`rounding_floor`] takes.
pub const FLOOR_PERTURBATIONS: u64 = 2;

/// The rounding floor of the dual numbers' directional derivative d = ⟨ȳ, J(x)·u⟩ with ȳ = 1
/// (a scalar `f`): max over m of |d(x ⊙ (1 + ε ξ_m)) − d(x)|, ε = `f64::EPSILON` (one unit in
/// the last place, relative), ξ_m ∈ {−1, +1}ⁿ drawn from a fixed stream m. It is how far rounding
/// alone can move d on this window: a disagreement below it cannot be told from rounding.
pub fn rounding_floor<F: GenericFunction>(f: &F, x: &[f64], u: &[f64], dual: f64) -> f64 {
    use rand::RngExt;
    const SEED: u64 = 0x0f10_0a0d_1700_0002;
    (0..FLOOR_PERTURBATIONS)
        .map(|m| {
            let mut rng = ChaCha8Rng::seed_from_u64(SEED);
            rng.set_stream(m);
            let perturbed: Vec<f64> = x.iter().map(|&xj| xj * if rng.random::<bool>() { 1.0 + f64::EPSILON } else { 1.0 - f64::EPSILON }).collect();
            (shac_oracles::dual::jvp(f, &perturbed, u).1[0] - dual).abs()
        })
        .fold(0.0, f64::max)
}

/// Whether the adjoint of `report` agrees with the dual numbers within the exact tolerance plus
/// the window's rounding floor `floor` (the audit's rule, shared by `shac check --replay`).
pub fn within_floor(report: &DotProductReport, floor: f64) -> bool {
    (report.adjoint - report.dual).abs() <= report.exact_tol + floor
}

/// Runs the harness on one direction of a scalar `f`; `Err` only when the adjoint disagrees
/// with the dual numbers by more than the exact tolerance plus the window's
/// [`rounding_floor`] (FD disagreement is a measurement).
pub fn check_direction<F: GenericFunction>(f: &F, gradient: &[f64], x: &[f64], u: &[f64], opts: &DotOptions) -> Result<DirectionCheck, DirectionCheck> {
    let vjp = |_: &[f64], yb: &[f64]| gradient.iter().map(|g| g * yb[0]).collect();
    match dot_product_test(f, vjp, x, u, &[1.0], opts) {
        Ok(r) => Ok(DirectionCheck::from_report(&r)),
        Err(e) => {
            let report = e.report.as_ref().expect("a length-checked test has its numbers");
            let mut r = DirectionCheck::from_report(report);
            if e.kind != FailureKind::AdjointVsDual {
                return Ok(r);
            }
            r.rounding_floor = rounding_floor(f, x, u, r.dual);
            if within_floor(report, r.rounding_floor) { Ok(r) } else { Err(r) }
        }
    }
}

/// The critic part of an audit record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticAudit {
    /// The minibatch's size B.
    pub batch: usize,
    /// The comparison along one direction.
    pub check: DirectionCheck,
    /// With an `f32` fit, ‖g₃₂ − g₆₄‖₂ / ‖g₆₄‖₂ ([`CriticMinibatch::precision_gap`]); 0 on `f64`.
    #[serde(default)]
    pub precision_gap: f64,
    /// The `f32` rounding floor ([`CriticMinibatch::precision_floor`]) where the gap exceeded
    /// [`F32_GRADIENT_TOL`]; 0 otherwise.
    #[serde(default)]
    pub precision_floor: f64,
    /// Adjoint within tolerance of the dual numbers, and the precision gap within
    /// [`F32_GRADIENT_TOL`] + [`critic::F32_FLOOR_FACTOR`] × floor.
    pub passed: bool,
}

/// One line of `audit.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AuditRecord {
    /// The epoch audited.
    pub epoch: usize,
    /// The task's name.
    pub task: String,
    /// The variant.
    pub algo: String,
    /// The environments audited.
    pub envs: Vec<usize>,
    /// How many directions.
    pub directions: usize,
    /// ⟨∇L, u⟩ by the training path, per direction.
    pub adjoint: Vec<f64>,
    /// By dual numbers, per direction.
    pub dual: Vec<f64>,
    /// By central differences, per direction.
    pub fd: Vec<f64>,
    /// The finite differences' error estimates.
    pub fd_error: Vec<f64>,
    /// The worst |adjoint − dual| / magnitude over the directions.
    pub rel_err_dual: f64,
    /// The worst |adjoint − fd| / magnitude over the directions.
    pub rel_err_fd: f64,
    /// The tolerance of `rel_err_dual` (the harness's `exact_rel`).
    pub tolerance: f64,
    /// Each direction's [`rounding_floor`] (0 where the exact tolerance held).
    #[serde(default)]
    pub rounding_floor: Vec<f64>,
    /// The critic's minibatch gradient.
    pub critic: CriticAudit,
    /// Every actor direction and the critic within tolerance.
    pub passed: bool,
    /// Seconds the audit took.
    pub seconds: f64,
}

/// What an audit needs from the trainer, read only. `per_env` are the reverse sweep's
/// per-environment shares of the gradient the trainer formed; the critic's dataset is the one
/// its fit is about to use.
pub struct AuditInput<'a, K: Task> {
    /// The epoch.
    pub epoch: usize,
    /// The run's configuration.
    pub config: &'a TrainConfig,
    /// The task.
    pub task: &'a K,
    /// The actor at the window's parameters.
    pub actor: &'a Actor,
    /// The target critic of the window's bootstrap.
    pub target_critic: &'a Critic,
    /// The window.
    pub record: &'a WindowRecord<K::Tape>,
    /// The loss settings used.
    pub params: &'a LossParams,
    /// The per-environment shares of ∂L/∂θ.
    pub per_env: &'a [Vec<f64>],
    /// The critic before its fit.
    pub critic: &'a Critic,
    /// The critic dataset's inputs (time-major rows).
    pub critic_inputs: &'a [f64],
    /// Its targets.
    pub critic_targets: &'a [f64],
}

/// Everything needed to re-run a failed audit alone (`audit_failure_<epoch>.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AuditFailure {
    /// What the audit logged.
    pub record: AuditRecord,
    /// The run's configuration (it names the task and its model).
    pub config: TrainConfig,
    /// The window, restricted to the audited environments.
    pub window: RecordedWindow,
    /// The directions u.
    pub directions: Vec<Vec<f64>>,
    /// The training path's gradient restricted to the audited environments.
    pub gradient: Vec<f64>,
    /// The critic's minibatch check.
    pub critic: CriticMinibatch,
}

/// An audit that found a wrong gradient.
#[derive(Debug, thiserror::Error)]
#[error("epoch {epoch}: gradient audit of task {task} failed: {worst}{}", .file.as_ref().map_or(String::new(), |f| format!("; re-run it with `shac check --replay {}`", f.display())))]
pub struct AuditError {
    /// The epoch.
    pub epoch: usize,
    /// The task.
    pub task: String,
    /// The worst case, in words.
    pub worst: String,
    /// The failure file, when the run has a folder.
    pub file: Option<PathBuf>,
    /// Its content.
    pub failure: Box<AuditFailure>,
}

/// The audit stream: keyed by the run seed (salted) and the epoch, apart from every training
/// stream.
fn audit_rng(seed: u64, epoch: usize) -> ChaCha8Rng {
    const SALT: u64 = 0xa0d1_7a0d_1700_0001;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ SALT);
    rng.set_stream(epoch as u64);
    rng
}

/// Audits one epoch (module doc). On a disagreement the error carries the failure file's
/// content.
pub fn audit_epoch<K: Task>(input: &AuditInput<'_, K>) -> Result<AuditRecord, Box<AuditError>> {
    let start = Instant::now();
    let cfg = input.config;
    let mut rng = audit_rng(cfg.seed, input.epoch);
    let n = input.record.num_envs;
    let mut envs = rand::seq::index::sample(&mut rng, n, cfg.audit_envs.min(n)).into_vec();
    envs.sort_unstable();
    let window = RecordedWindow::new(input.record, &envs, input.actor, input.target_critic, input.params);
    let gradient = window.restricted_gradient(input.per_env);
    let theta = input.actor.params();
    let directions: Vec<Vec<f64>> = (0..cfg.audit_directions).map(|_| standard_normal_vec(&mut rng, theta.len())).collect();
    let opts = audit_options();
    let f = WindowLoss { task: input.task, window: &window };
    let checks: Vec<Result<DirectionCheck, DirectionCheck>> = directions.iter().map(|u| check_direction(&f, &gradient, theta, u, &opts)).collect();
    let critic = CriticMinibatch::first_of_fit(input.critic, input.critic_inputs, input.critic_targets, cfg.num_batch, cfg.critic_precision, &mut rng);
    let critic_check = critic.check(&opts);
    let all = || checks.iter().map(|c| c.as_ref().unwrap_or_else(|e| e));
    let worst = |key: fn(&DirectionCheck) -> f64| all().map(key).fold(0.0, f64::max);
    let precision = critic.precision_check();
    let critic_passed = critic_check.is_ok() && precision.passed;
    let record = AuditRecord {
        epoch: input.epoch,
        task: input.task.name().to_string(),
        algo: cfg.algo.name().to_string(),
        envs,
        directions: directions.len(),
        adjoint: all().map(|c| c.adjoint).collect(),
        dual: all().map(|c| c.dual).collect(),
        fd: all().map(|c| c.fd).collect(),
        fd_error: all().map(|c| c.fd_error).collect(),
        rel_err_dual: worst(|c| c.rel_err_dual),
        rel_err_fd: worst(|c| c.rel_err_fd),
        tolerance: opts.exact_rel,
        rounding_floor: all().map(|c| c.rounding_floor).collect(),
        passed: critic_passed && checks.iter().all(Result::is_ok),
        critic: CriticAudit { batch: critic.targets.len(), check: critic_check.unwrap_or_else(|e| e), precision_gap: precision.gap, precision_floor: precision.floor, passed: critic_passed },
        seconds: start.elapsed().as_secs_f64(),
    };
    if record.passed {
        return Ok(record);
    }
    let failed: Vec<usize> = checks.iter().enumerate().filter(|(_, c)| c.is_err()).map(|(k, _)| k).collect();
    let worst = describe_worst(&record, &failed);
    let failure = AuditFailure { record, config: cfg.clone(), window, directions, gradient, critic };
    Err(Box::new(AuditError { epoch: input.epoch, task: input.task.name().to_string(), worst, file: None, failure: Box::new(failure) }))
}

/// The worst case of a failed record, in words; `failed` are the actor directions that failed.
fn describe_worst(r: &AuditRecord, failed: &[usize]) -> String {
    let gap = |k: usize| (r.adjoint[k] - r.dual[k]).abs();
    let actor = failed.iter().copied().max_by(|&a, &b| gap(a).total_cmp(&gap(b))).map(|k| {
        format!(
            "actor direction {k} of {} on environments {:?}: adjoint {:+.9e}, dual {:+.9e}, relative error {:.2e} > tolerance {:.0e}, and |adjoint − dual| = {:.2e} above the window's rounding floor {:.2e}",
            r.directions, r.envs, r.adjoint[k], r.dual[k], r.rel_err_dual, r.tolerance, gap(k), r.rounding_floor.get(k).copied().unwrap_or(0.0)
        )
    });
    let c = &r.critic;
    let critic = (!c.passed).then(|| {
        if c.precision_gap > F32_GRADIENT_TOL + F32_FLOOR_FACTOR * c.precision_floor {
            return format!(
                "critic minibatch of {} rows: the f32 fit's gradient is {:.2e} (relative, 2-norm) from the f64 one, above {:.1e} + {F32_FLOOR_FACTOR} × its f32 rounding floor {:.2e}",
                c.batch, c.precision_gap, F32_GRADIENT_TOL, c.precision_floor
            );
        }
        format!(
            "critic minibatch of {} rows: adjoint {:+.9e}, dual {:+.9e}, relative error {:.2e} > tolerance {:.0e}, and above the rounding floor {:.2e}",
            c.batch, c.check.adjoint, c.check.dual, c.check.rel_err_dual, r.tolerance, c.check.rounding_floor
        )
    });
    match (actor, critic) {
        (Some(a), Some(c)) => format!("{a}; {c}"),
        (Some(a), None) => a,
        (None, Some(c)) => c,
        (None, None) => "no direction disagrees (inconsistent record)".into(),
    }
}

/// The audit's side of a run folder: appends each record to `audit.jsonl` and writes the
/// failure file of a failed audit. Without a folder (a trainer driven by a test) it only keeps
/// the records.
#[derive(Debug, Default)]
pub struct Auditor {
    dir: Option<PathBuf>,
    /// The records of this trainer's audits, oldest first.
    pub records: Vec<AuditRecord>,
}

impl Auditor {
    /// Writes into the run folder `dir` from epoch `next_epoch` on: the records of later epochs
    /// (left by an interrupted run that is resumed) are dropped from its `audit.jsonl`.
    pub fn attach(&mut self, dir: &Path, next_epoch: usize) -> std::io::Result<()> {
        let path = dir.join(AUDIT_LOG);
        let kept: String = match std::fs::read_to_string(&path) {
            Ok(text) => text
                .lines()
                .filter(|l| serde_json::from_str::<AuditRecord>(l).is_ok_and(|r| r.epoch < next_epoch))
                .map(|l| format!("{l}\n"))
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(e),
        };
        std::fs::write(&path, kept)?;
        self.dir = Some(dir.to_path_buf());
        Ok(())
    }

    /// Audits one epoch ([`audit_epoch`]), logs the record, and on failure writes the failure
    /// file.
    pub fn audit<K: Task>(&mut self, input: &AuditInput<'_, K>) -> Result<AuditRecord, TrainError> {
        let result = audit_epoch(input);
        let record = match &result {
            Ok(r) => r.clone(),
            Err(e) => e.failure.record.clone(),
        };
        self.records.push(record.clone());
        let Some(dir) = &self.dir else { return result.map_err(TrainError::Audit) };
        let log_path = dir.join(AUDIT_LOG);
        let log_err = |source| TrainError::AuditLog { path: log_path.clone(), source };
        let mut log = std::fs::OpenOptions::new().append(true).create(true).open(&log_path).map_err(log_err)?;
        writeln!(log, "{}", serde_json::to_string(&record).map_err(std::io::Error::other).map_err(log_err)?).map_err(log_err)?;
        result.map_err(|mut e| {
            let path = dir.join(failure_file_name(e.epoch));
            match serde_json::to_vec(&e.failure).map_err(std::io::Error::other).and_then(|b| super::atomic::write_atomic(&path, &b)) {
                Ok(()) => e.file = Some(path),
                Err(err) => e.worst += &format!(" (the failure file {} could not be written: {err})", path.display()),
            }
            TrainError::Audit(e)
        })
    }
}
