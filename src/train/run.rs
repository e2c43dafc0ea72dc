//! Run folders: `shac train` (fresh or `--resume`), `shac eval` and `shac plot` on
//! `runs/NAME/`, which holds
//! - `config.toml`: the resolved configuration;
//! - `provenance.json`: the build, machine, configuration and model files ([`super::provenance`]);
//! - `metrics.csv`, `log.jsonl`: one row per completed epoch;
//! - `checkpoint.json`: the full [`TrainerState`], hashed and verified ([`super::checkpoint`]),
//!   written every `save_interval` epochs, every `checkpoint_minutes` of wall time, on SIGINT or
//!   SIGTERM, on a training error (the last good state) and at the end;
//! - `learning_curve.png`: the episode reward against environment steps;
//! - `.shac.lock`: the lock held by the process training in the folder ([`super::lock`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::checkpoint::{self, check_task, config_text, CheckpointError, StateError, CONFIG_FILE, FILE_NAME as CHECKPOINT};
use super::config::{ConfigError, TrainConfig};
use super::lock::{LockError, RunLock, LOCK_FILE};
use super::metrics;
use super::plot::{load_group, plot_learning_curves, XAxis};
use super::provenance::{self, ProvenanceError};
use super::trainer::{TrainError, Trainer, TrainerState};
use crate::envs::registry::{self, SnuOptions, TaskVisitor};
use crate::envs::scene::Scene;
use crate::envs::{BatchedEnv, Task};
use crate::nn::ActorTape;

/// The learning curve's file name in a run folder.
pub const CURVE: &str = "learning_curve.png";

/// Why a run command failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Training stopped with an error; the checkpoint holds the last good state.
    #[error("{source}\n{saved}")]
    Train {
        /// Why training stopped.
        source: TrainError,
        /// What became of the checkpoint, as a sentence.
        saved: String,
    },
    /// A checkpoint was refused or could not be written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint does not fit the task its configuration names.
    #[error("checkpoint {path} does not fit its task: {source}")]
    Task {
        /// The checkpoint.
        path: PathBuf,
        /// The field.
        source: StateError,
    },
    /// The run folder is locked by another process.
    #[error(transparent)]
    Locked(#[from] LockError),
    /// Provenance could not be written.
    #[error(transparent)]
    Provenance(#[from] ProvenanceError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The output folder already holds a run.
    #[error("{0} already holds a run (checkpoint.json), which --out never overwrites; continue it with `shac train --resume {0}`, or choose another --out")]
    Exists(String),
    /// The output folder is not empty.
    #[error("{0} is not empty; choose an empty or new folder for --out, or pass --force to train into it anyway")]
    NotEmpty(String),
    /// The run was stopped by a signal, after a checkpoint.
    #[error("stopped by {name} after epoch {epoch}; the checkpoint is saved: continue with `shac train --resume {dir}`", name = signal_name(*signal))]
    Interrupted {
        /// The signal number (SIGINT 2, SIGTERM 15).
        signal: i32,
        /// Epochs completed.
        epoch: usize,
        /// The run folder.
        dir: String,
    },
    /// Plotting failed.
    #[error("plot: {0}")]
    Plot(String),
    /// A command-line value that cannot work, with what to do instead.
    #[error("{0}")]
    Usage(String),
    /// The pool of worker threads could not be started.
    #[error("could not start the worker threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

impl RunError {
    /// The process exit status for this error: 128 + the signal for [`RunError::Interrupted`]
    /// (130 for SIGINT, 143 for SIGTERM), 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Interrupted { signal, .. } => (128 + signal) as u8,
            _ => 1,
        }
    }
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        2 => "SIGINT",
        15 => "SIGTERM",
        _ => "a signal",
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io { path: path.to_path_buf(), source }
}

/// The outcome of `shac eval`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalResult {
    /// Mean undiscounted return over the episodes.
    pub mean_return: f64,
    /// Sample standard deviation of the returns (0 for one episode).
    pub std_return: f64,
    /// How many episodes.
    pub episodes: usize,
}

/// Options of a training invocation.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// Stop (with a checkpoint) after this many epochs of this invocation.
    pub stop_after: Option<usize>,
    /// Show a progress bar.
    pub progress: bool,
    /// Train into a non-empty `--out` folder (never one that holds a checkpoint).
    pub force: bool,
    /// Set to a signal's number (by a handler the caller installs, e.g. signal-hook's
    /// `flag::register_usize`) to stop after the current epoch with a checkpoint.
    pub interrupt: Option<Arc<AtomicUsize>>,
}

impl TrainOptions {
    /// The signal received, if any.
    fn interrupted(&self) -> Option<i32> {
        self.interrupt.as_ref().map(|f| f.load(Ordering::SeqCst) as i32).filter(|&s| s != 0)
    }
}

/// Refuses `out` if it holds a checkpoint, or if it is not empty and `force` is off (the lock
/// file of a dead process does not count).
fn check_out_folder(out: &Path, force: bool) -> Result<(), RunError> {
    if out.join(CHECKPOINT).exists() {
        return Err(RunError::Exists(out.display().to_string()));
    }
    let entries = match std::fs::read_dir(out) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_err(out)(e)),
    };
    let mut others = entries.filter_map(Result::ok).filter(|e| e.file_name() != LOCK_FILE);
    if others.next().is_some() && !force {
        return Err(RunError::NotEmpty(out.display().to_string()));
    }
    Ok(())
}

/// Starts a fresh run of `config` in `out`. Every check (configuration, memory, folder) is
/// made before the folder is created.
pub fn train(config: TrainConfig, out: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    config.validate()?;
    check_out_folder(out, opts.force)?;
    let snu = config.snu_options();
    let env = config.env.clone();
    build(&env, &snu, Drive { start: Start::Fresh(Box::new(config.clone())), dir: out, opts })?
}

/// Creates the run folder `out`, locks it, checks it again (another process may have started
/// in it meanwhile) and writes the resolved `config.toml`, empty metrics files and provenance.
fn create_run_folder(config: &TrainConfig, out: &Path, force: bool) -> Result<RunLock, RunError> {
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let lock = RunLock::acquire(out)?;
    check_out_folder(out, force)?;
    let resolved = out.join(CONFIG_FILE);
    std::fs::write(&resolved, config_text(config)).map_err(io_err(&resolved))?;
    metrics::rewrite(out, &[]).map_err(io_err(out))?;
    provenance::write_start(out, config, false)?;
    Ok(lock)
}

/// Builds the run's task; a failure is reported as a bad `env` (or `assets`) key.
fn build<V: TaskVisitor>(env: &str, snu: &SnuOptions, visitor: V) -> Result<V::Output, RunError> {
    let key = if snu.assets.is_some() { "assets" } else { "env" };
    registry::build(env, snu, visitor).map_err(|e| ConfigError::Invalid { key, reason: e.to_string() }.into())
}

/// How a run starts: a fresh configuration, or a checkpoint (with the folder's lock).
enum Start {
    Fresh(Box<TrainConfig>),
    Resume(Box<TrainerState>, RunLock),
}

/// Trains the run in `dir` from `start` to its last epoch (or `opts.stop_after`).
struct Drive<'a> {
    start: Start,
    dir: &'a Path,
    opts: &'a TrainOptions,
}

impl TaskVisitor for Drive<'_> {
    type Output = Result<TrainerState, RunError>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        // The task is built: only now is a fresh run's folder created, so that a bad task
        // (a missing MASS folder, say) or a run too large for the machine leaves nothing behind.
        let (trainer, _lock) = match self.start {
            Start::Fresh(config) => {
                config.check_memory(task.obs_dim(), task.act_dim(), task.state_dim())?;
                let lock = create_run_folder(&config, self.dir, self.opts.force)?;
                let fresh = Trainer::new(task, *config).map_err(|source| RunError::Train { source, saved: "No checkpoint was written.".into() })?;
                (fresh, lock)
            }
            Start::Resume(state, lock) => {
                let path = self.dir.join(CHECKPOINT);
                let trainer = Trainer::from_state(task, *state).map_err(|source| RunError::Task { path, source })?;
                provenance::write_start(self.dir, trainer.config(), true)?;
                (trainer, lock)
            }
        };
        let mut trainer = trainer;
        trainer.auditor.attach(self.dir, trainer.epoch()).map_err(io_err(self.dir))?;
        // The run on one of the pool's threads (RAYON_NUM_THREADS of them): its serial work
        // between parallel phases then shares the cores with idle workers only, not with a
        // calling thread besides them (Ant +6 to +20 %, BENCHMARKS.md).
        rayon::ThreadPoolBuilder::new().build()?.install(|| drive(trainer, self.dir, self.opts))
    }
}

/// The evaluation of a checkpoint's deterministic policy over `episodes` episodes.
struct Evaluate<'a> {
    state: &'a TrainerState,
    episodes: usize,
    path: PathBuf,
}

impl TaskVisitor for Evaluate<'_> {
    type Output = Result<EvalResult, RunError>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        check_task(self.state, &task).map_err(|source| RunError::Task { path: self.path, source })?;
        Ok(eval_task(task, self.state, self.episodes))
    }
}

/// Reads and verifies a run folder's checkpoint and its `config.toml` ([`checkpoint::verify`]).
pub fn load_checkpoint(dir: &Path) -> Result<TrainerState, RunError> {
    Ok(checkpoint::verify(dir)?.state)
}

/// Continues the run in `dir` from its checkpoint; the result is identical to an uninterrupted
/// run (every random stream, optimiser moment, normaliser and environment state is restored, and
/// the metrics files are rewritten to the checkpoint's epochs). The folder is locked first, so a
/// resume while another process trains in it is refused.
pub fn resume(dir: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    if !dir.is_dir() {
        return Err(io_err(dir)(std::io::Error::new(std::io::ErrorKind::NotFound, "no such run folder")));
    }
    let lock = RunLock::acquire(dir)?;
    let state = load_checkpoint(dir)?;
    metrics::rewrite(dir, &state.metrics).map_err(io_err(dir))?;
    let config = state.learner.config.clone();
    build(&config.env, &config.snu_options(), Drive { start: Start::Resume(Box::new(state), lock), dir, opts })?
}

/// Trains to the end (or `opts.stop_after`, or a signal), with checkpoints every `save_interval`
/// epochs, every `checkpoint_minutes`, on a signal, on an error (the trainer's rewound, last good
/// state) and at the end; records the session's end in provenance.
fn drive<K: Task>(mut trainer: Trainer<K>, dir: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    let path = dir.join(CHECKPOINT);
    let config_file = dir.join(CONFIG_FILE);
    let config_sha256 = checkpoint::sha256_hex(&std::fs::read(&config_file).map_err(io_err(&config_file))?);
    let save = |t: &Trainer<K>| checkpoint::save(&path, &t.state(), &config_sha256);
    let total = trainer.config().epochs;
    let every = trainer.config().save_interval;
    let minutes = trainer.config().checkpoint_minutes;
    let wall_interval = (minutes > 0.0).then(|| Duration::from_secs_f64(minutes * 60.0));
    let bar = if opts.progress { ProgressBar::new(total as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} epoch {pos}/{len} {msg} [{elapsed_precise} ETA {eta}]")
            .expect("valid template"),
    );
    bar.set_position(trainer.epoch() as u64);
    let end = |t: &Trainer<K>, status: &str| {
        provenance::write_end(dir, status, t.epoch(), t.learner().wall_seconds, t.metrics().last())
    };
    let (mut ran, mut last_save) = (0, Instant::now());
    while !trainer.finished() && opts.stop_after.is_none_or(|k| ran < k) {
        if let Some(signal) = opts.interrupted() {
            bar.finish_and_clear();
            save(&trainer)?;
            end(&trainer, "interrupted")?;
            return Err(RunError::Interrupted { signal, epoch: trainer.epoch(), dir: dir.display().to_string() });
        }
        let row = match trainer.run_epoch() {
            Ok(row) => row.clone(),
            Err(source) => {
                bar.finish_and_clear();
                let saved = match save(&trainer) {
                    Ok(_) => format!("The checkpoint {} holds the last good state (epoch {}).", path.display(), trainer.epoch()),
                    Err(e) => format!("The last good state could not be saved ({e}); the previous checkpoint, if any, is kept."),
                };
                end(&trainer, &format!("failed: {source}"))?;
                return Err(RunError::Train { source, saved });
            }
        };
        ran += 1;
        metrics::append(dir, &row).map_err(io_err(dir))?;
        let sps = row.env_steps as f64 / row.wall_seconds.max(1e-9);
        let reward = row.episode_reward.map_or("–".to_string(), |r| format!("{r:.1}"));
        bar.set_message(format!("reward {reward}  {sps:.0} steps/s"));
        bar.inc(1);
        if trainer.epoch().is_multiple_of(every) || wall_interval.is_some_and(|d| last_save.elapsed() >= d) {
            save(&trainer)?;
            last_save = Instant::now();
        }
    }
    bar.finish_and_clear();
    if ran > 0 {
        println!("time per phase: {}", trainer.phase_times().summary());
    }
    let state = save(&trainer)?.state;
    end(&trainer, if trainer.finished() { "finished" } else { "stopped" })?;
    plot_runs(&[dir.to_path_buf()], "episode reward", &dir.join(CURVE))?;
    Ok(state)
}

/// Rolls out the deterministic policy tanh(μ(norm(o))) of the run in `dir` (live normaliser
/// statistics, as the reference evaluates) for `episodes` episodes, each to its time-out or its
/// first termination, from randomised starts drawn from streams the training never used;
/// returns the mean and std of the undiscounted returns.
pub fn eval(dir: &Path, episodes: usize) -> Result<EvalResult, RunError> {
    if episodes == 0 {
        return Err(RunError::Usage("--episodes is 0: evaluation needs at least 1 episode; pass --episodes 1 or more (or leave it out for the config's eval_episodes)".into()));
    }
    let state = load_checkpoint(dir)?;
    let c = &state.learner.config;
    build(&c.env, &c.snu_options(), Evaluate { state: &state, episodes, path: dir.join(CHECKPOINT) })?
}

/// Seed salt for evaluation streams, so evaluation starts differ from training starts.
const EVAL_SEED_SALT: u64 = 0x5eed_e7a1;

fn eval_task<K: Task>(task: K, state: &TrainerState, episodes: usize) -> EvalResult {
    let steps = task.episode_length();
    let od = task.obs_dim();
    let mut env = BatchedEnv::new(task, episodes, state.learner.config.seed ^ EVAL_SEED_SALT, state.learner.config.stochastic_init);
    let mut returns = vec![0.0; episodes];
    let mut tape = ActorTape::new();
    let mut nobs = vec![0.0; episodes * od];
    // Each environment's first episode only: it ends at its time-out or at its first
    // termination (the batch resets it inside the step; what follows is another episode).
    let mut running = vec![true; episodes];
    for _ in 0..steps {
        state.learner.obs_rms.normalize(&env.observations(), &mut nobs);
        let actions = state.learner.actor.forward(&nobs, None, &mut tape).to_vec();
        let out = env.step(&actions);
        for (i, (r, x)) in returns.iter_mut().zip(&out.rewards).enumerate() {
            if running[i] {
                *r += x;
                running[i] = !out.done(i);
            }
        }
        if !running.contains(&true) {
            break;
        }
    }
    let n = episodes as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let var = if episodes > 1 { returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    EvalResult { mean_return: mean, std_return: var.sqrt(), episodes }
}

/// Checks that `out` can be written as a file of type `ext` (`png`, `gif`): not a folder, in a
/// folder that exists, with that extension (the only format the writer knows).
pub fn check_output_file(out: &Path, ext: &str) -> Result<(), RunError> {
    if out.is_dir() {
        return Err(RunError::Usage(format!("--out {} is a folder; give a file name ending in .{ext}, e.g. {}", out.display(), out.join(format!("out.{ext}")).display())));
    }
    if out.extension().and_then(|e| e.to_str()).is_none_or(|e| !e.eq_ignore_ascii_case(ext)) {
        return Err(RunError::Usage(format!("--out {}: only .{ext} files can be written; give a name ending in .{ext}", out.display())));
    }
    match out.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) if !dir.is_dir() => Err(RunError::Usage(format!("--out {}: the folder {} does not exist; create it first", out.display(), dir.display()))),
        _ => Ok(()),
    }
}

/// Overlays the learning curves of `paths` (each a run folder or a folder of seed folders),
/// under `title`, into the PNG `out`.
pub fn plot_runs(paths: &[PathBuf], title: &str, out: &Path) -> Result<(), RunError> {
    check_output_file(out, "png")?;
    let groups = paths.iter().map(|p| load_group(p)).collect::<Result<Vec<_>, _>>().map_err(RunError::Plot)?;
    plot_learning_curves(&groups, title, XAxis::EnvSteps, out).map_err(RunError::Plot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::snu_humanoid::SnuHumanoid;
    use crate::sim::mass_format::BuiltinMass;

    /// `eval` sums each environment's first episode only: on the muscle humanoid, whose untrained
    /// policy falls long before the time-out, its return equals the rewards up to that first
    /// termination, rolled out here one environment at a time.
    #[test]
    fn eval_stops_each_episode_at_its_first_termination() {
        let task = || SnuHumanoid::new(&BuiltinMass::SnuLower.load().unwrap()).unwrap();
        let text = crate::train::presets::preset("snu_humanoid", crate::train::Algo::Shac).unwrap();
        let config = TrainConfig::from_toml(text, Path::new("snu"), &["actor_hidden=[8]".into()]).unwrap();
        let state = Trainer::new(task(), config).unwrap().state();
        let result = eval_task(task(), &state, 1);
        let mut env = BatchedEnv::new(task(), 1, state.learner.config.seed ^ EVAL_SEED_SALT, state.learner.config.stochastic_init);
        let (mut total, mut steps) = (0.0, 0);
        let mut tape = ActorTape::new();
        let mut nobs = vec![0.0; env.task().obs_dim()];
        loop {
            state.learner.obs_rms.normalize(&env.observations(), &mut nobs);
            let out = env.step(state.learner.actor.forward(&nobs, None, &mut tape));
            total += out.rewards[0];
            steps += 1;
            if out.done(0) {
                assert!(out.terminated[0], "the untrained policy should fall before the time-out");
                break;
            }
        }
        assert!(steps < env.task().episode_length());
        assert_eq!(result.mean_return, total);
    }
}
