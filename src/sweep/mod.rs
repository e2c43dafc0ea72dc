//! `shac sweep`: tasks × algos × seeds as ordinary run folders `DIR/<task>_<algo>_s<seed>/`,
//! run locally (`--jobs N` at a time) or by a Slurm job array (`--emit slurm`).
//!
//! Every run is a plain `shac train` (or `shac train --resume`) subprocess, so a sweep folder is
//! a folder of runs like any other: `shac summarise DIR`, `shac plot`, `shac eval` read it.
//! Re-running a sweep skips the finished runs and resumes the unfinished ones from their
//! checkpoints (bit-identical to an uninterrupted run), which is also what makes Slurm's
//! `--requeue` safe.

pub mod cli;
pub mod local;
pub mod slurm;
pub mod spec;

use std::path::Path;

pub use spec::{resume_args, RunSpec, SpecError, SweepSpec};

use crate::train::checkpoint::{self, FILE_NAME as CHECKPOINT};

/// The file a finished run's deterministic evaluation is written to (`shac eval --json`).
pub const EVAL_FILE: &str = "eval.json";

/// Where a run folder stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunStatus {
    /// No checkpoint: the run starts (again) from scratch.
    Fresh,
    /// A checkpoint before the last epoch: the run resumes from it.
    Unfinished {
        /// The next epoch to run.
        epoch: usize,
    },
    /// Every configured epoch has run.
    Finished,
}

/// The status of the run folder `dir` from its checkpoint (if any), read and verified as a
/// resume would read it.
///
/// Errors: a checkpoint that cannot be read or does not verify, named with the reason.
pub fn run_status(dir: &Path) -> Result<RunStatus, String> {
    let path = dir.join(CHECKPOINT);
    if !path.is_file() {
        return Ok(RunStatus::Fresh);
    }
    let state = checkpoint::load_verified(&path).map_err(|e| e.to_string())?.state;
    let (epoch, epochs) = (state.learner.epoch, state.learner.config.epochs);
    Ok(if epoch >= epochs { RunStatus::Finished } else { RunStatus::Unfinished { epoch } })
}

/// The `shac` arguments that bring the run `run` in `dir` forward from `status`: a fresh
/// `train`, a `train --resume`, or nothing when it is finished.
pub fn next_command(run: &RunSpec, dir: &Path, status: RunStatus) -> Option<Vec<String>> {
    match status {
        RunStatus::Fresh => Some(run.train_args(dir)),
        RunStatus::Unfinished { .. } => Some(resume_args(dir)),
        RunStatus::Finished => None,
    }
}
