//! Checkpoint files: how a run's [`TrainerState`] is written, hashed, read back and checked.
//!
//! `checkpoint.json` is one JSON object,
//!
//! ```text
//! {"format":"shac-checkpoint","version":1,"sha256":"<64 hex>","config_sha256":"<64 hex>","state":{…}}
//! ```
//!
//! - `sha256` is the SHA-256 (FIPS 180-4) of the exact bytes of the `state` value as they stand
//!   in the file, so that any changed byte of the state (a flipped digit) is detected;
//! - `config_sha256` is the SHA-256 of the run's `config.toml` as it was written at the start,
//!   carried from checkpoint to checkpoint, so that [`verify`] can tell that file was edited
//!   ([`verify`] also checks that the file parses to the state's configuration). It is the
//!   file's hash, not that of the configuration re-serialised, so a run whose `config.toml` an
//!   older build wrote (without keys added since, which take their defaults) still verifies
//!   and resumes;
//! - `state` is the [`TrainerState`].
//!
//! [`save`] refuses a state that [`check_state`] refuses (a NaN anywhere, say: JSON has no
//! infinity, and serde_json would write `null`), writes to a temporary file of a unique name
//! beside the target, syncs it, reads it back through [`load_verified`], and only then renames
//! it over the previous checkpoint and syncs the folder. The previous good checkpoint thus stays
//! until the new one is on disk, synced and verified; a crash at any point leaves one of the two
//! whole.
//!
//! [`load_verified`] checks, in order: the file reads whole (else [`CheckpointError::Truncated`]),
//! its envelope, the hash ([`CheckpointError::HashMismatch`]), the state's JSON against the
//! types (the error names the field's path), and every field against the configuration
//! ([`check_state`]: shapes, the epoch against the budget, counters, finiteness).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::value::RawValue;
use sha2::{Digest, Sha256};

use super::atomic::write_atomic_checked;
use super::config::{ConfigError, TrainConfig};
use super::metrics::{EpochMetrics, REWARD_WINDOW};
use super::trainer::{Learner, TrainerState};
use crate::envs::rng::RngSnapshot;
use crate::envs::Task;
use crate::nn::{Adam, NnError};

/// The checkpoint's file name in a run folder.
pub const FILE_NAME: &str = "checkpoint.json";
/// The resolved configuration's file name in a run folder.
pub const CONFIG_FILE: &str = "config.toml";
/// The `format` tag of a checkpoint.
pub const FORMAT: &str = "shac-checkpoint";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

/// The lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The text of `config.toml` for `config` (what [`CheckpointError::ConfigEdited`] compares).
pub fn config_text(config: &TrainConfig) -> String {
    toml::to_string(config).expect("a TrainConfig serialises to TOML")
}

/// A field of a state that does not fit its configuration, its task, or the range of its values.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// The configuration stored in the state is itself invalid.
    #[error("learner.config: {0}")]
    Config(#[from] ConfigError),
    /// A vector or network of the wrong size.
    #[error("`{field}` has {found} entries where the configuration needs {expected}")]
    Shape {
        /// The field's path in the state, as in the JSON (`learner.actor_opt.m`).
        field: String,
        /// What the configuration (or task) implies.
        expected: usize,
        /// What the state holds.
        found: usize,
    },
    /// The next epoch lies beyond the configured number of epochs.
    #[error("`learner.epoch` is {epoch}, past the configured budget of {epochs} epochs")]
    EpochPastBudget {
        /// The state's next epoch.
        epoch: usize,
        /// The configuration's `epochs`.
        epochs: usize,
    },
    /// A NaN or infinite number (or a value outside its range, such as a negative variance).
    #[error("`{field}` is {value}, {reason}")]
    BadValue {
        /// The field's path (with the entry's index).
        field: String,
        /// The value, printed.
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// Any other inconsistency between fields.
    #[error("`{field}` {reason}")]
    Invalid {
        /// The field's path.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// Why a checkpoint was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file ends before its JSON does.
    #[error("checkpoint {path} is truncated (its {len} bytes end inside the JSON): it was cut short; restore it from a copy, or start a new run")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Its length in bytes.
        len: usize,
    },
    /// Not a checkpoint of this format, or JSON that does not fit the types.
    #[error("checkpoint {path} is not a valid shac checkpoint: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What was found, with the field's path, line and column.
        message: String,
    },
    /// A format version this build cannot read.
    #[error("checkpoint {path} has format version {found}; this build of shac reads version {VERSION}")]
    Version {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
    },
    /// The state's bytes do not hash to the recorded sha256.
    #[error("checkpoint {path} fails its integrity check: its state hashes to sha256 {actual}, but the file records {recorded}; the file was changed or damaged after it was written. Restore it from a copy, or start a new run")]
    HashMismatch {
        /// The file.
        path: PathBuf,
        /// The hash in the file.
        recorded: String,
        /// The hash of the state's bytes.
        actual: String,
    },
    /// `config.toml` beside the checkpoint is not the configuration the checkpoint was made with.
    #[error("{config} was edited after the run started (its sha256 is {actual}, checkpoint {path} records {recorded}); a run continues with the configuration it started with: restore the file, or start a new run with --config")]
    ConfigEdited {
        /// The checkpoint.
        path: PathBuf,
        /// The config file.
        config: PathBuf,
        /// The hash in the checkpoint.
        recorded: String,
        /// The hash of the file now.
        actual: String,
    },
    /// `config.toml` hashes as recorded but does not parse to the checkpoint's configuration.
    #[error("{config} does not match the configuration inside checkpoint {path}: {reason}")]
    ConfigMismatch {
        /// The checkpoint.
        path: PathBuf,
        /// The config file.
        config: PathBuf,
        /// What differs, or why the file does not parse.
        reason: String,
    },
    /// A field does not fit the configuration, the task or its range.
    #[error("checkpoint {path}: {source}")]
    State {
        /// The file.
        path: PathBuf,
        /// The field and what is wrong.
        source: StateError,
    },
}

/// The envelope as read: the state's bytes are kept raw, for the hash.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope<'a> {
    format: String,
    version: u32,
    sha256: String,
    config_sha256: String,
    #[serde(borrow)]
    state: &'a RawValue,
}

/// A checkpoint that passed [`load_verified`].
#[derive(Clone, Debug)]
pub struct Verified {
    /// The state.
    pub state: TrainerState,
    /// The sha256 of the state's bytes (recorded and recomputed, equal).
    pub sha256: String,
    /// The sha256 of the `config.toml` the run started with.
    pub config_sha256: String,
}

/// The bytes of the checkpoint file for `state` of the run whose `config.toml` hashes to
/// `config_sha256`.
fn encode(state: &TrainerState, config_sha256: &str) -> Vec<u8> {
    let payload = serde_json::to_vec(state).expect("a checked state serialises");
    let head = format!(
        r#"{{"format":"{FORMAT}","version":{VERSION},"sha256":"{}","config_sha256":"{config_sha256}","state":"#,
        sha256_hex(&payload),
    );
    let mut bytes = head.into_bytes();
    bytes.extend_from_slice(&payload);
    bytes.extend_from_slice(b"}\n");
    bytes
}

/// Parses and verifies checkpoint `bytes` (named `path` in errors): envelope, hash, types and
/// [`check_state`].
pub fn decode(bytes: &[u8], path: &Path) -> Result<Verified, CheckpointError> {
    let malformed = |message: String| CheckpointError::Malformed { path: path.into(), message };
    let json_err = |e: serde_json::Error| match e.classify() {
        serde_json::error::Category::Eof => CheckpointError::Truncated { path: path.into(), len: bytes.len() },
        _ => malformed(e.to_string()),
    };
    let env: Envelope = serde_json::from_slice(bytes).map_err(json_err)?;
    if env.format != FORMAT {
        return Err(malformed(format!("`format` is {:?}, expected {FORMAT:?}", env.format)));
    }
    if env.version != VERSION {
        return Err(CheckpointError::Version { path: path.into(), found: env.version });
    }
    let actual = sha256_hex(env.state.get().as_bytes());
    if actual != env.sha256 {
        return Err(CheckpointError::HashMismatch { path: path.into(), recorded: env.sha256, actual });
    }
    let mut de = serde_json::Deserializer::from_str(env.state.get());
    let state: TrainerState = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| malformed(format!("field `state.{}`: {}", e.path(), e.inner())))?;
    check_state(&state).map_err(|source| CheckpointError::State { path: path.into(), source })?;
    Ok(Verified { state, sha256: actual, config_sha256: env.config_sha256 })
}

/// Reads and verifies the checkpoint file at `path` (see [`decode`]).
pub fn load_verified(path: &Path) -> Result<Verified, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.into(), source })?;
    decode(&bytes, path)
}

/// Verifies the run folder `dir`: its checkpoint ([`load_verified`]) and that its `config.toml`
/// is the one the checkpoint was made with (the hash recorded, and the state's configuration
/// once parsed). What `--resume`, `eval`, `render` and `audit` read.
pub fn verify(dir: &Path) -> Result<Verified, CheckpointError> {
    let path = dir.join(FILE_NAME);
    let verified = load_verified(&path)?;
    let config = dir.join(CONFIG_FILE);
    let text = std::fs::read(&config).map_err(|source| CheckpointError::Io { path: config.clone(), source })?;
    let actual = sha256_hex(&text);
    if actual != verified.config_sha256 {
        return Err(CheckpointError::ConfigEdited { path, config, recorded: verified.config_sha256, actual });
    }
    let mismatch = |reason: String| CheckpointError::ConfigMismatch { path: path.clone(), config: config.clone(), reason };
    let text = std::str::from_utf8(&text).map_err(|e| mismatch(e.to_string()))?;
    let parsed: TrainConfig = toml::from_str(text).map_err(|e| mismatch(e.to_string()))?;
    if parsed != verified.state.learner.config {
        return Err(mismatch("the file parses to a different configuration".into()));
    }
    Ok(verified)
}

/// Saves `state` as the checkpoint `path` of the run whose `config.toml` hashes to
/// `config_sha256` (see the module doc): refused, with the previous checkpoint untouched, if the
/// state does not pass [`check_state`] or does not read back.
pub fn save(path: &Path, state: &TrainerState, config_sha256: &str) -> Result<Verified, CheckpointError> {
    check_state(state).map_err(|source| CheckpointError::State { path: path.into(), source })?;
    let mut verified = None;
    let check = |bytes: &[u8]| {
        verified = Some(decode(bytes, path)?);
        Ok(())
    };
    write_atomic_checked(path, &encode(state, config_sha256), check, |source| CheckpointError::Io { path: path.into(), source })?;
    Ok(verified.expect("set by the check"))
}

fn shape(field: &str, expected: usize, found: usize) -> Result<(), StateError> {
    if expected == found { Ok(()) } else { Err(StateError::Shape { field: field.into(), expected, found }) }
}

fn invalid(field: &str, reason: impl Into<String>) -> StateError {
    StateError::Invalid { field: field.into(), reason: reason.into() }
}

/// Maps an optimiser's or normaliser's own check to the state's field `prefix`.
fn nn_field(prefix: &str) -> impl Fn(NnError) -> StateError + '_ {
    move |e| match e {
        NnError::StateLength { what, expected, found } => StateError::Shape { field: format!("{prefix}.{what}"), expected, found },
        NnError::BadEntry { what, index, value, reason } => {
            StateError::BadValue { field: format!("{prefix}.{what}[{index}]"), value: value.to_string(), reason: reason.to_string() }
        }
        e => invalid(prefix, e.to_string()),
    }
}

/// The first non-finite entry of `values`, as an error naming `field[index]`.
fn finite(field: &str, values: impl IntoIterator<Item = f64>) -> Result<(), StateError> {
    match values.into_iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(StateError::BadValue { field: format!("{field}[{i}]"), value: v.to_string(), reason: "not finite".into() }),
        None => Ok(()),
    }
}

/// The numbers of one metrics row, by column name.
fn row_numbers(m: &EpochMetrics) -> [(&'static str, Option<f64>); 10] {
    [
        ("wall_seconds", Some(m.wall_seconds)),
        ("episode_reward", m.episode_reward),
        ("actor_loss", Some(m.actor_loss)),
        ("critic_loss", Some(m.critic_loss)),
        ("grad_norm", Some(m.grad_norm)),
        ("alpha", m.alpha),
        ("sigma0_sq", m.sigma0_sq),
        ("sigma1_sq", m.sigma1_sq),
        ("bias_norm", m.bias_norm),
        ("policy_sigma", Some(m.policy_sigma)),
    ]
}

/// Every number of the learner and of `rows` is finite (what the trainer checks after each
/// epoch, and what a checkpoint must satisfy: JSON cannot hold NaN or ±∞).
pub fn check_finite(l: &Learner, rows: &[EpochMetrics]) -> Result<(), StateError> {
    finite("learner.actor.params", l.actor.params().iter().copied())?;
    finite("learner.critic.params", l.critic.params().iter().copied())?;
    finite("learner.target_critic.params", l.target_critic.params().iter().copied())?;
    finite("learner.tracker.running", l.tracker.running.iter().copied())?;
    finite("learner.tracker.finished", l.tracker.finished.iter().copied())?;
    for (field, opt) in [("learner.actor_opt", &l.actor_opt), ("learner.critic_opt", &l.critic_opt)] {
        opt.check(opt.len()).map_err(nn_field(field))?;
    }
    l.obs_rms.check(l.obs_rms.dim()).map_err(nn_field("learner.obs_rms"))?;
    if !(l.wall_seconds.is_finite() && l.wall_seconds >= 0.0) {
        return Err(StateError::BadValue { field: "learner.wall_seconds".into(), value: l.wall_seconds.to_string(), reason: "not a finite, non-negative number".into() });
    }
    for m in rows {
        for (name, v) in row_numbers(m) {
            finite(&format!("metrics[{}].{name}", m.epoch), v)?;
        }
    }
    Ok(())
}

fn check_opt(field: &str, opt: &Adam, n: usize, steps: u64, betas: [f64; 2]) -> Result<(), StateError> {
    opt.check(n).map_err(nn_field(field))?;
    if opt.steps() != steps {
        return Err(invalid(&format!("{field}.step"), format!("is {}, but the epoch implies {steps} optimiser steps", opt.steps())));
    }
    if [opt.config.beta1, opt.config.beta2] != betas || !(opt.config.eps > 0.0 && opt.config.lr.is_finite()) {
        return Err(invalid(&format!("{field}.config"), format!("{:?} does not match the configuration's betas {betas:?}", opt.config)));
    }
    Ok(())
}

fn check_rng(field: &str, rng: &RngSnapshot) -> Result<(), StateError> {
    match rng.word_pos.parse::<u128>() {
        Ok(_) => Ok(()),
        Err(_) => Err(invalid(&format!("{field}.word_pos"), format!("is {:?}, not a whole number", rng.word_pos))),
    }
}

/// Checks every field of `s` against its configuration, whatever the task: a valid config; the
/// epoch within the budget; counters that agree with the epoch (env steps N·h per epoch, one
/// actor step and `critic_iterations`·`num_batch` critic steps per epoch, one metrics row per
/// epoch, in order); networks of the configured widths on one observation width; optimiser
/// moments and normaliser of their networks' sizes; one tracker entry, episode counter and
/// random stream per environment; every number finite.
pub fn check_state(s: &TrainerState) -> Result<(), StateError> {
    let l = &s.learner;
    let c = &l.config;
    c.validate()?;
    if l.epoch > c.epochs {
        return Err(StateError::EpochPastBudget { epoch: l.epoch, epochs: c.epochs });
    }
    shape("metrics", l.epoch, s.metrics.len())?;
    if let Some((i, m)) = s.metrics.iter().enumerate().find(|(i, m)| m.epoch != *i) {
        return Err(invalid(&format!("metrics[{i}].epoch"), format!("is {}, expected {i}", m.epoch)));
    }
    let n = c.num_envs;
    let per_epoch = (n as u64) * (c.horizon as u64);
    if Some(l.env_steps) != per_epoch.checked_mul(l.epoch as u64) {
        return Err(invalid("learner.env_steps", format!("is {}, but {} epochs of {n} × {} steps make {}", l.env_steps, l.epoch, c.horizon, per_epoch.saturating_mul(l.epoch as u64))));
    }
    if let Some((i, m)) = s.metrics.iter().enumerate().find(|(i, m)| m.env_steps != per_epoch * (*i as u64 + 1)) {
        return Err(invalid(&format!("metrics[{i}].env_steps"), format!("is {}, expected {}", m.env_steps, per_epoch * (i as u64 + 1))));
    }
    let od = l.actor.obs_dim();
    let hidden = |w: &[usize]| w[1..w.len() - 1].to_vec();
    for (field, net, want) in [
        ("learner.actor.mlp.widths", l.actor.mlp().widths(), &c.actor_hidden),
        ("learner.critic.mlp.widths", l.critic.mlp().widths(), &c.critic_hidden),
        ("learner.target_critic.mlp.widths", l.target_critic.mlp().widths(), &c.critic_hidden),
    ] {
        if &hidden(net) != want || net[0] != od {
            return Err(invalid(field, format!("is {net:?}, but the configuration's hidden widths are {want:?} on {od} observations")));
        }
    }
    let epochs = l.epoch as u64;
    check_opt("learner.actor_opt", &l.actor_opt, l.actor.num_params(), epochs, c.betas)?;
    let critic_steps = epochs * (c.critic_iterations as u64) * (c.num_batch as u64);
    check_opt("learner.critic_opt", &l.critic_opt, l.critic.num_params(), critic_steps, c.betas)?;
    l.obs_rms.check(od).map_err(nn_field("learner.obs_rms"))?;
    shape("learner.tracker.running", n, l.tracker.running.len())?;
    if l.tracker.finished.len() > REWARD_WINDOW {
        return Err(invalid("learner.tracker.finished", format!("holds {} returns, at most {REWARD_WINDOW} are kept", l.tracker.finished.len())));
    }
    shape("envs.progress", n, s.envs.progress.len())?;
    shape("envs.rngs", n, s.envs.rngs.len())?;
    if s.envs.states.is_empty() || !s.envs.states.len().is_multiple_of(n) {
        return Err(invalid("envs.states", format!("has {} entries, not a positive multiple of num_envs = {n}", s.envs.states.len())));
    }
    finite("envs.states", s.envs.states.iter().copied())?;
    check_rng("rng", &s.rng)?;
    for (i, r) in s.envs.rngs.iter().enumerate() {
        check_rng(&format!("envs.rngs[{i}]"), r)?;
    }
    check_finite(l, &s.metrics)
}

/// Checks `s` against the task it will run on: observation and action widths, state width,
/// and every episode counter below the episode length.
pub fn check_task<K: Task>(s: &TrainerState, task: &K) -> Result<(), StateError> {
    let l = &s.learner;
    let n = l.config.num_envs;
    shape("learner.actor (observation width)", task.obs_dim(), l.actor.obs_dim())?;
    shape("learner.actor (action width)", task.act_dim(), l.actor.act_dim())?;
    shape("envs.states", n * task.state_dim(), s.envs.states.len())?;
    let len = task.episode_length();
    if let Some((i, p)) = s.envs.progress.iter().enumerate().find(|(_, p)| **p > len) {
        return Err(StateError::BadValue { field: format!("envs.progress[{i}]"), value: p.to_string(), reason: format!("past the episode length {len} of {}", task.name()) });
    }
    Ok(())
}
