//! `shac sweep`: tasks × algos × seeds as ordinary run folders `DIR/<task>_<algo>_s<seed>/`,
//! run locally (`--jobs N` at a time) or by a Slurm job array (`--emit slurm`).
//!
//! Every run is a plain `shac train` (or `shac train --resume`) subprocess, so a sweep folder is
//! a folder of runs like any other: `shac summarise DIR`, `shac plot`, `shac eval` read it.
//! Re-running a sweep skips the finished runs and resumes the unfinished ones from their
//! checkpoints (bit-identical to an uninterrupted run), which is also what makes Slurm's
//! `--requeue` safe.
//!
//! A run folder holds the checkpoint, and that stays on the machine that ran it. What a study
//! keeps is each finished run's evidence, collected into a results folder
//! (`scripts/collect-evidence.sh`: `config.toml`, `metrics.csv`, `eval.json`, the audits). With
//! `--collected RESULTS` a sweep leaves out every run whose evidence is there
//! ([`is_collected`]), so on a new machine it redoes only what the results lack.

pub mod cli;
pub mod local;
pub mod slurm;
pub mod spec;

use std::path::Path;

use crate::train::TrainConfig;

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

/// Whether `results/<run>/` holds the finished run's evidence: a `config.toml` that trains the
/// very run this sweep gives (equal but for [`crate::train::config::BOOKKEEPING_KEYS`]), a
/// `metrics.csv` through its last epoch, and the `eval.json` if the sweep evaluates
/// (`needs_eval`).
///
/// Errors: a collected `config.toml` or `metrics.csv` that cannot be read, named with the reason
/// (never silently "not collected", which would train the run again beside its evidence).
pub fn is_collected(run: &RunSpec, results: &Path, needs_eval: bool) -> Result<bool, String> {
    let dir = results.join(&run.name);
    let (config_path, metrics_path) = (dir.join("config.toml"), dir.join("metrics.csv"));
    if !config_path.is_file() || !metrics_path.is_file() || (needs_eval && !dir.join(EVAL_FILE).is_file()) {
        return Ok(false);
    }
    let text = std::fs::read_to_string(&config_path).map_err(|e| format!("{}: {e}", config_path.display()))?;
    let collected = TrainConfig::from_toml(&text, &config_path, &[]).map_err(|e| e.to_string())?;
    let wanted = run.config()?;
    if let Some(key) = collected.first_difference_in_results(&wanted) {
        return Err(format!("{}: not the configuration this sweep gives run {} (`{key}` differs)", config_path.display(), run.name));
    }
    let rows = crate::summary::read_curve(&metrics_path)?;
    Ok(rows.last().is_some_and(|r| r.epoch + 1 >= wanted.epochs))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run counts as collected only with its own configuration, every epoch's metrics and,
    /// when the sweep evaluates, its evaluation; a collected folder with another configuration
    /// is an error naming the file.
    #[test]
    fn collected_needs_the_same_config_every_epoch_and_the_eval() {
        let spec = SweepSpec::parse("tasks = [\"cartpole\"]\nalgos = [\"shac\"]\nseeds = [0, 1]\nepochs = 3\n", Path::new("s")).unwrap();
        let runs = spec.runs();
        let root = std::env::temp_dir().join(format!("shac-collected-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let write = |run: &RunSpec, epochs: usize, config: &TrainConfig| {
            let dir = root.join(&run.name);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("config.toml"), toml::to_string(config).unwrap()).unwrap();
            let rows: Vec<_> = (0..epochs).map(|e| crate::train::metrics::EpochMetrics { epoch: e, ..Default::default() }).collect();
            crate::train::metrics::rewrite(&dir, &rows).unwrap();
        };
        assert!(!is_collected(&runs[0], &root, false).unwrap());
        write(&runs[0], 2, &runs[0].config().unwrap());
        assert!(!is_collected(&runs[0], &root, false).unwrap(), "an epoch short");
        write(&runs[0], 3, &runs[0].config().unwrap());
        assert!(is_collected(&runs[0], &root, false).unwrap());
        assert!(!is_collected(&runs[0], &root, true).unwrap(), "no eval.json");
        std::fs::write(root.join(&runs[0].name).join(EVAL_FILE), "{}").unwrap();
        assert!(is_collected(&runs[0], &root, true).unwrap());
        let mut bookkeeping = runs[1].config().unwrap();
        (bookkeeping.audit_every, bookkeeping.save_interval) = (bookkeeping.audit_every + 7, 1);
        write(&runs[1], 3, &bookkeeping);
        assert!(is_collected(&runs[1], &root, false).unwrap(), "audit and checkpoint cadence do not change a run");
        write(&runs[1], 3, &runs[0].config().unwrap());
        let err = is_collected(&runs[1], &root, false).unwrap_err();
        assert!(err.contains("cartpole_shac_s1/config.toml") && err.contains("(`seed` differs)"), "{err}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
