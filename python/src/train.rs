//! `shac.train(…)`: `shac train` from Python. The configuration is resolved as the command line
//! resolves it (the shipped `configs/<env>_<algo>.toml` or a config file, then `seed`, `epochs`
//! and the overrides), and the run is [`shac::train::run::train`] itself: progress bar, run
//! folder, metrics, checkpoint and learning curve.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use pyo3::exceptions::{PyFileExistsError, PyOSError};
use pyo3::prelude::*;
use shac::envs::registry::TaskError;
use shac::train::config::{Algo, ConfigError, TrainConfig};
use shac::train::presets::preset;
use shac::train::run::{self, RunError, TrainOptions};

use crate::errors::{file_not_found, value_error, TrainingError};

/// The configuration of `env` × `algo` (or of the file `config`) with `overrides`
/// (`key=value`, the value in TOML) applied and validated.
pub fn resolve(env: &str, algo: &str, config: Option<&Path>, overrides: &[String]) -> PyResult<TrainConfig> {
    let cfg = match config {
        Some(path) => TrainConfig::load(path, overrides),
        None => {
            let a: Algo = toml::Value::String(algo.to_string())
                .try_into()
                .map_err(|_| value_error(format!("unknown algo {algo:?} (shac, shac-td, aobg-theo, aobg-emp, zobg-theo, zobg-emp)")))?;
            if !shac::envs::registry::TASK_NAMES.contains(&env) {
                return Err(value_error(TaskError::Unknown(env.to_string()).to_string()));
            }
            let text = preset(env, a).ok_or_else(|| value_error(format!("no shipped config for env {env:?} with algo {algo:?}; pass config=PATH")))?;
            TrainConfig::from_toml(text, Path::new(&format!("configs/{env}_{}.toml", algo.replace('-', "_"))), overrides)
        }
    };
    cfg.map_err(config_error)
}

/// [`resolve`] with the shipped config (what `shac.make` uses).
pub fn resolve_config(env: &str, algo: &str, overrides: &[String]) -> PyResult<TrainConfig> {
    resolve(env, algo, None, overrides)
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
        RunError::Exists(_) => PyFileExistsError::new_err(e.to_string()),
        other => TrainingError::new_err(other.to_string()),
    }
}

/// Trains a fresh run in `out`; returns the last epoch's metrics row as JSON (`None` if no
/// epoch ran). The GIL is released while it trains.
#[pyfunction]
#[pyo3(signature = (env, algo, out, seed=None, epochs=None, overrides=Vec::new(), config=None, progress=true, stop_after=None))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    env: &str,
    algo: &str,
    out: PathBuf,
    seed: Option<u64>,
    epochs: Option<usize>,
    overrides: Vec<String>,
    config: Option<PathBuf>,
    progress: bool,
    stop_after: Option<usize>,
) -> PyResult<Option<String>> {
    let mut all = overrides;
    all.extend(seed.map(|s| format!("seed={s}")));
    all.extend(epochs.map(|e| format!("epochs={e}")));
    let cfg = resolve(env, algo, config.as_deref(), &all)?;
    let opts = TrainOptions { stop_after, progress };
    let state = py.detach(|| run::train(cfg, &out, &opts)).map_err(run_error)?;
    Ok(state.metrics.last().map(|row| serde_json::to_string(row).expect("a metrics row serialises")))
}
