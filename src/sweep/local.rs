//! A sweep on this machine: the runs as `shac` subprocesses, `jobs` at a time.

use std::collections::VecDeque;
use std::fs::OpenOptions;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;

use super::{next_command, run_status, RunSpec, RunStatus, SweepSpec, EVAL_FILE};

/// What happened to one run of a local sweep.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// It was already finished (and evaluated, if the spec asks): nothing ran.
    Skipped,
    /// It ran (fresh or resumed) and finished.
    Ran,
    /// `shac` failed; the message names the command and the log.
    Failed(String),
}

/// Options of a local sweep.
#[derive(Clone, Debug)]
pub struct LocalOptions {
    /// Runs at a time (≥ 1).
    pub jobs: usize,
    /// rayon threads per run (`RAYON_NUM_THREADS`; results do not depend on it).
    pub threads_per_run: usize,
    /// The `shac` binary to call.
    pub shac: PathBuf,
}

/// Runs every one of `runs` (of `spec`) under `out` that is not finished, `opts.jobs` at a time;
/// each run's output goes to `out/<run>/train.log`. Returns each run's name and outcome, in
/// order.
pub fn run_local(spec: &SweepSpec, runs: &[RunSpec], out: &Path, opts: &LocalOptions) -> Result<Vec<(String, Outcome)>, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let queue = Mutex::new(runs.iter().enumerate().collect::<VecDeque<_>>());
    let results = Mutex::new(vec![Outcome::Skipped; runs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1) {
            scope.spawn(|| loop {
                let Some((i, run)) = queue.lock().expect("no worker panics").pop_front() else { break };
                let outcome = advance(run, &out.join(&run.name), spec.eval_episodes, opts);
                results.lock().expect("no worker panics")[i] = outcome;
            });
        }
    });
    let results = results.into_inner().expect("no worker panics");
    Ok(runs.iter().map(|r| r.name.clone()).zip(results).collect())
}

/// Brings one run to its end: train or resume unless finished, then evaluate if asked.
fn advance(run: &RunSpec, dir: &Path, eval_episodes: Option<usize>, opts: &LocalOptions) -> Outcome {
    let status = match run_status(dir) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e),
    };
    let needs_eval = eval_episodes.is_some() && !dir.join(EVAL_FILE).is_file();
    if status == RunStatus::Finished && !needs_eval {
        return Outcome::Skipped;
    }
    if let Err(e) = std::fs::create_dir_all(dir) {
        return Outcome::Failed(format!("{}: {e}", dir.display()));
    }
    if let Some(args) = next_command(run, dir, status) {
        if let Err(e) = call(opts, &args, dir, None) {
            return Outcome::Failed(e);
        }
    }
    if let Some(k) = eval_episodes {
        let args = ["eval".to_string(), dir.display().to_string(), "--episodes".into(), k.to_string(), "--json".into()];
        if let Err(e) = call(opts, &args, dir, Some(&dir.join(EVAL_FILE))) {
            return Outcome::Failed(e);
        }
    }
    Outcome::Ran
}

/// Runs `shac ARGS`, appending its output to `dir/train.log` (stdout to `stdout_to` if given,
/// written atomically).
fn call(opts: &LocalOptions, args: &[String], dir: &Path, stdout_to: Option<&Path>) -> Result<(), String> {
    let log_path = dir.join("train.log");
    let log = OpenOptions::new().create(true).append(true).open(&log_path).map_err(|e| format!("{}: {e}", log_path.display()))?;
    let err_log = log.try_clone().map_err(|e| format!("{}: {e}", log_path.display()))?;
    let mut cmd = Command::new(&opts.shac);
    cmd.args(args).env("RAYON_NUM_THREADS", opts.threads_per_run.to_string()).stderr(Stdio::from(err_log));
    let described = format!("shac {}", args.join(" "));
    let status = match stdout_to {
        None => cmd.stdout(Stdio::from(log)).status().map_err(|e| format!("{described}: {e}"))?,
        Some(path) => {
            let out = cmd.output().map_err(|e| format!("{described}: {e}"))?;
            if out.status.success() {
                crate::train::atomic::write_atomic(path, &out.stdout).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            out.status
        }
    };
    if status.success() {
        Ok(())
    } else {
        Err(format!("`{described}` failed ({status}); see {}", log_path.display()))
    }
}
