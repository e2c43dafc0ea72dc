//! Run folders: `shac train` (fresh or `--resume`), `shac eval` and `shac plot` on
//! `runs/NAME/`, which holds
//! - `config.toml`: the resolved configuration;
//! - `metrics.csv`, `log.jsonl`: one row per completed epoch;
//! - `checkpoint.json`: the full [`TrainerState`], written atomically every `save_interval`
//!   epochs and at the end;
//! - `learning_curve.png`: the episode reward against environment steps.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::atomic::write_atomic;
use super::config::{ConfigError, TrainConfig};
use super::metrics;
use super::plot::{load_group, plot_learning_curves, XAxis};
use super::trainer::{TrainError, Trainer, TrainerState};
use crate::envs::registry::{self, SnuOptions, TaskVisitor};
use crate::envs::scene::Scene;
use crate::envs::{BatchedEnv, Task};
use crate::nn::ActorTape;

/// The checkpoint's file name in a run folder.
pub const CHECKPOINT: &str = "checkpoint.json";
/// The learning curve's file name in a run folder.
pub const CURVE: &str = "learning_curve.png";

/// Why a run command failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Training stopped.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A checkpoint could not be parsed.
    #[error("{path}: not a valid checkpoint: {message}")]
    BadCheckpoint {
        /// The file.
        path: PathBuf,
        /// serde_json's message, with line and column.
        message: String,
    },
    /// The output folder already holds a run.
    #[error("{0} already holds a run (checkpoint.json); use `shac train --resume {0}` or another --out")]
    Exists(String),
    /// Plotting failed.
    #[error("plot: {0}")]
    Plot(String),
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
}

/// Starts a fresh run of `config` in `out`.
pub fn train(config: TrainConfig, out: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    if out.join(CHECKPOINT).exists() {
        return Err(RunError::Exists(out.display().to_string()));
    }
    let snu = config.snu_options();
    let env = config.env.clone();
    build(&env, &snu, Drive { start: Start::Fresh(Box::new(config.clone())), dir: out, opts })?
}

/// Creates the run folder `out` with its resolved `config.toml` and empty metrics files.
fn create_run_folder(config: &TrainConfig, out: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    let resolved = out.join("config.toml");
    let toml = toml::to_string(config).map_err(|e| RunError::Io { path: resolved.clone(), source: std::io::Error::other(e) })?;
    std::fs::write(&resolved, toml).map_err(io_err(&resolved))?;
    metrics::rewrite(out, &[]).map_err(io_err(out))
}

/// Builds the run's task; a failure is reported as a bad `env` (or `assets`) key.
fn build<V: TaskVisitor>(env: &str, snu: &SnuOptions, visitor: V) -> Result<V::Output, RunError> {
    let key = if snu.assets.is_some() { "assets" } else { "env" };
    registry::build(env, snu, visitor).map_err(|e| ConfigError::Invalid { key, reason: e.to_string() }.into())
}

/// How a run starts: a fresh configuration, or a checkpoint.
enum Start {
    Fresh(Box<TrainConfig>),
    Resume(Box<TrainerState>),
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
        // (a missing MASS folder, say) leaves nothing behind.
        let trainer = match self.start {
            Start::Fresh(config) => {
                create_run_folder(&config, self.dir)?;
                Trainer::new(task, *config)?
            }
            Start::Resume(state) => Trainer::from_state(task, *state)?,
        };
        let mut trainer = trainer;
        trainer.auditor.attach(self.dir, trainer.epoch()).map_err(io_err(self.dir))?;
        drive(trainer, self.dir, self.opts)
    }
}

/// The evaluation of a checkpoint's deterministic policy over `episodes` episodes.
struct Evaluate<'a> {
    state: &'a TrainerState,
    episodes: usize,
}

impl TaskVisitor for Evaluate<'_> {
    type Output = EvalResult;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        eval_task(task, self.state, self.episodes)
    }
}

/// Reads a run folder's checkpoint.
pub fn load_checkpoint(dir: &Path) -> Result<TrainerState, RunError> {
    let path = dir.join(CHECKPOINT);
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    serde_json::from_str(&text).map_err(|e| RunError::BadCheckpoint { path, message: e.to_string() })
}

/// Continues the run in `dir` from its checkpoint; the result is identical to an uninterrupted
/// run (every random stream, optimiser moment, normaliser and environment state is restored, and
/// the metrics files are rewritten to the checkpoint's epochs).
pub fn resume(dir: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    let state = load_checkpoint(dir)?;
    state.config.validate()?;
    metrics::rewrite(dir, &state.metrics).map_err(io_err(dir))?;
    let (env, config) = (state.config.env.clone(), state.config.clone());
    build(&env, &config.snu_options(), Drive { start: Start::Resume(Box::new(state)), dir, opts })?
}

fn save(state: &TrainerState, dir: &Path) -> Result<(), RunError> {
    let path = dir.join(CHECKPOINT);
    let json = serde_json::to_vec(state).map_err(|e| RunError::BadCheckpoint { path: path.clone(), message: e.to_string() })?;
    write_atomic(&path, &json).map_err(io_err(&path))
}

fn drive<K: Task>(mut trainer: Trainer<K>, dir: &Path, opts: &TrainOptions) -> Result<TrainerState, RunError> {
    let total = trainer.config.epochs;
    let bar = if opts.progress { ProgressBar::new(total as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} epoch {pos}/{len} {msg} [{elapsed_precise} ETA {eta}]")
            .expect("valid template"),
    );
    bar.set_position(trainer.epoch() as u64);
    let mut ran = 0;
    while !trainer.finished() && opts.stop_after.is_none_or(|k| ran < k) {
        let row = trainer.run_epoch()?.clone();
        ran += 1;
        metrics::append(dir, &row).map_err(io_err(dir))?;
        let sps = row.env_steps as f64 / row.wall_seconds.max(1e-9);
        let reward = row.episode_reward.map_or("–".to_string(), |r| format!("{r:.1}"));
        bar.set_message(format!("reward {reward}  {sps:.0} steps/s"));
        bar.inc(1);
        if trainer.epoch().is_multiple_of(trainer.config.save_interval) {
            save(&trainer.state(), dir)?;
        }
    }
    bar.finish_and_clear();
    if ran > 0 {
        println!("time per phase: {}", trainer.phase_times().summary());
    }
    let state = trainer.state();
    save(&state, dir)?;
    plot_runs(&[dir.to_path_buf()], "episode reward", &dir.join(CURVE))?;
    Ok(state)
}

/// Rolls out the deterministic policy tanh(μ(norm(o))) of the run in `dir` (live normaliser
/// statistics, as the reference evaluates) for `episodes` episodes, each to its time-out or its
/// first termination, from randomised starts drawn from streams the training never used;
/// returns the mean and std of the undiscounted returns.
pub fn eval(dir: &Path, episodes: usize) -> Result<EvalResult, RunError> {
    let state = load_checkpoint(dir)?;
    if episodes == 0 {
        return Err(ConfigError::Invalid { key: "episodes", reason: "must be at least 1".into() }.into());
    }
    build(&state.config.env, &state.config.snu_options(), Evaluate { state: &state, episodes })
}

/// Seed salt for evaluation streams, so evaluation starts differ from training starts.
const EVAL_SEED_SALT: u64 = 0x5eed_e7a1;

fn eval_task<K: Task>(task: K, state: &TrainerState, episodes: usize) -> EvalResult {
    let steps = task.episode_length();
    let od = task.obs_dim();
    let mut env = BatchedEnv::new(task, episodes, state.config.seed ^ EVAL_SEED_SALT, state.config.stochastic_init);
    let mut returns = vec![0.0; episodes];
    let mut tape = ActorTape::new();
    let mut nobs = vec![0.0; episodes * od];
    // Each environment's first episode only: it ends at its time-out or at its first
    // termination (the batch resets it inside the step; what follows is another episode).
    let mut running = vec![true; episodes];
    for _ in 0..steps {
        state.obs_rms.normalize(&env.observations(), &mut nobs);
        let actions = state.actor.forward(&nobs, None, &mut tape).to_vec();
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

/// Overlays the learning curves of `paths` (each a run folder or a folder of seed folders),
/// under `title`.
pub fn plot_runs(paths: &[PathBuf], title: &str, out: &Path) -> Result<(), RunError> {
    let groups = paths.iter().map(|p| load_group(p)).collect::<Result<Vec<_>, _>>().map_err(RunError::Plot)?;
    plot_learning_curves(&groups, title, XAxis::EnvSteps, out).map_err(RunError::Plot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::snu_humanoid::SnuHumanoid;
    use crate::sim::mass::BuiltinMass;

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
        let mut env = BatchedEnv::new(task(), 1, state.config.seed ^ EVAL_SEED_SALT, state.config.stochastic_init);
        let (mut total, mut steps) = (0.0, 0);
        let mut tape = ActorTape::new();
        let mut nobs = vec![0.0; env.task().obs_dim()];
        loop {
            state.obs_rms.normalize(&env.observations(), &mut nobs);
            let out = env.step(&state.actor.forward(&nobs, None, &mut tape).to_vec());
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
