//! `shac.train(…)`: `shac train` from Python. The configuration is resolved as the command line
//! resolves it (the shipped `configs/<env>_<algo>.toml` or a config file, then `seed`, `epochs`
//! and the overrides), and the run is [`shac::train::run::train`] itself: progress bar, run
//! folder, metrics, checkpoint and learning curve.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use pyo3::exceptions::{PyFileExistsError, PyOSError};
use pyo3::prelude::*;
use shac::train::config::{Algo, ConfigError, TrainConfig};
use shac::train::run::{self, RunError, TrainOptions};

use crate::errors::{file_not_found, value_error, TrainingError};

/// The configuration as `shac train` resolves it: the file `config` (then `env` and `algo`
/// must not be given), or the shipped preset of `env` × `algo` (default cartpole × shac);
/// then `overrides` (`key=value`, the value in TOML), validated.
pub fn resolve(env: Option<&str>, algo: Option<&str>, config: Option<&Path>, overrides: &[String]) -> PyResult<TrainConfig> {
    let cfg = match config {
        Some(path) => {
            if env.is_some() || algo.is_some() {
                return Err(value_error("env and algo choose a shipped preset, and config replaces it; put `env` and `algo` in the file (or pass them as overrides)"));
            }
            TrainConfig::load(path, overrides)
        }
        None => {
            let (env, algo) = (env.unwrap_or("cartpole"), algo.unwrap_or("shac"));
            let _: Algo = toml::Value::String(algo.to_string())
                .try_into()
                .map_err(|_| value_error(format!("unknown algo {algo:?}; choose one of shac, shac-td, aobg-theo, aobg-emp, zobg-theo, zobg-emp")))?;
            let text = format!("env = {}\nalgo = {}\n", toml::Value::String(env.into()), toml::Value::String(algo.into()));
            TrainConfig::from_toml(&text, Path::new("env/algo"), overrides)
        }
    };
    cfg.map_err(config_error)
}

/// [`resolve`] with the shipped preset of `env` × `algo` (what `shac.make` uses).
pub fn resolve_config(env: &str, algo: &str, overrides: &[String]) -> PyResult<TrainConfig> {
    resolve(Some(env), Some(algo), None, overrides)
}

fn config_error(e: ConfigError) -> PyErr {
    match &e {
        ConfigError::Read { source, .. } if source.kind() == ErrorKind::NotFound => file_not_found(e.to_string()),
        _ => value_error(e.to_string()),
    }
}

fn run_error(e: RunError) -> PyErr {
    match e {
        RunError::Config(c) => config_error(c),
        RunError::Io { ref source, .. } if source.kind() == ErrorKind::NotFound => file_not_found(e.to_string()),
        RunError::Io { .. } => PyOSError::new_err(e.to_string()),
        RunError::Exists(_) | RunError::NotEmpty(_) => PyFileExistsError::new_err(e.to_string()),
        other => TrainingError::new_err(other.to_string()),
    }
}

/// Trains a fresh run in `out`; returns the last epoch's metrics row as JSON (`None` if no
/// epoch ran). The GIL is released while it trains.
#[pyfunction]
#[pyo3(signature = (env, algo, out, seed=None, epochs=None, overrides=Vec::new(), config=None, progress=true, stop_after=None, force=false))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    env: Option<&str>,
    algo: Option<&str>,
    out: PathBuf,
    seed: Option<u64>,
    epochs: Option<usize>,
    overrides: Vec<String>,
    config: Option<PathBuf>,
    progress: bool,
    stop_after: Option<usize>,
    force: bool,
) -> PyResult<Option<String>> {
    let mut all = overrides;
    all.extend(seed.map(|s| format!("seed={s}")));
    all.extend(epochs.map(|e| format!("epochs={e}")));
    let cfg = resolve(env, algo, config.as_deref(), &all)?;
    let opts = TrainOptions { stop_after, progress, force, ..TrainOptions::default() };
    let state = py.detach(|| run::train(cfg, &out, &opts)).map_err(run_error)?;
    Ok(state.metrics.last().map(|row| serde_json::to_string(row).expect("a metrics row serialises")))
}
