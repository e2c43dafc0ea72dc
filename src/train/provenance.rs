//! `provenance.json`: which code, machine, configuration and model files produced a run.
//!
//! ```text
//! {"config": {…}, "config_sha256": "…", "model_files": [{"name": "models/ant.xml", "sha256": "…"}],
//!  "seed": 0,
//!  "sessions": [{"kind": "start", "start_time": "2026-12-15T17:00:00Z",
//!                "build": {"crate_version", "git_commit", "git_dirty", "rustc", "target"},
//!                "host": {"cpu", "threads"},
//!                "end": {"end_time", "wall_seconds", "epochs_done", "status", "final_metrics"}}]}
//! ```
//!
//! [`write_start`] writes the file when a run starts and adds a session (`kind: "resume"`) each
//! time it is resumed; [`write_end`] fills the current session's `end` when the invocation ends,
//! whether the run finished, stopped (`--stop-after`), was interrupted (SIGINT/SIGTERM) or failed.
//! The build fields are embedded at compile time by `build.rs` ("unknown" outside git).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::atomic::write_atomic;
use super::checkpoint::{config_text, sha256_hex};
use super::config::TrainConfig;
use super::metrics::EpochMetrics;
use crate::envs::registry::TaskKind;
use crate::sim::mass_format::BuiltinMass;

/// The file's name in a run folder.
pub const FILE_NAME: &str = "provenance.json";

/// The build that ran a session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Build {
    /// The crate's version (Cargo.toml).
    pub crate_version: String,
    /// The git commit the binary was built from, or "unknown".
    pub git_commit: String,
    /// "true" if tracked files differed from that commit at build time, "false", or "unknown".
    pub git_dirty: String,
    /// `rustc --version` of the compiler.
    pub rustc: String,
    /// The target triple.
    pub target: String,
}

impl Build {
    /// This binary's build.
    pub fn current() -> Self {
        Build {
            crate_version: env!("CARGO_PKG_VERSION").into(),
            git_commit: env!("SHAC_GIT_COMMIT").into(),
            git_dirty: env!("SHAC_GIT_DIRTY").into(),
            rustc: env!("SHAC_RUSTC_VERSION").into(),
            target: env!("SHAC_TARGET").into(),
        }
    }
}

/// The machine that ran a session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Host {
    /// The CPU's model name (`/proc/cpuinfo`), or "unknown".
    pub cpu: String,
    /// rayon's worker threads.
    pub threads: usize,
}

impl Host {
    /// This machine, now.
    pub fn current() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().to_string()))
            .unwrap_or_else(|| "unknown".into());
        Host { cpu, threads: rayon::current_num_threads() }
    }
}

/// How a session ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct End {
    /// UTC, RFC 3339.
    pub end_time: String,
    /// The run's training seconds so far.
    pub wall_seconds: f64,
    /// Epochs completed (the run's, not the session's).
    pub epochs_done: usize,
    /// `finished`, `stopped`, `interrupted` or `failed: <reason>`.
    pub status: String,
    /// The last completed epoch's metrics.
    pub final_metrics: Option<EpochMetrics>,
}

/// One invocation of `shac train` on the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Session {
    /// `start` or `resume`.
    pub kind: String,
    /// UTC, RFC 3339.
    pub start_time: String,
    /// The binary.
    pub build: Build,
    /// The machine.
    pub host: Host,
    /// Filled when the session ends.
    pub end: Option<End>,
}

/// A model file a run loads, by name and content hash.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// The file (`models/…` for the files embedded in the binary).
    pub name: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
}

/// The content of `provenance.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The resolved configuration.
    pub config: TrainConfig,
    /// SHA-256 of `config.toml` (the configuration's TOML text).
    pub config_sha256: String,
    /// Every model file loaded to build the task (none for CartPole's closed form).
    pub model_files: Vec<ModelFile>,
    /// The run seed (networks, policy noise, environment streams are all derived from it).
    pub seed: u64,
    /// The start, then every resume.
    pub sessions: Vec<Session>,
}

/// Why provenance could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ProvenanceError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not valid provenance JSON.
    #[error("{path} is not valid provenance: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// serde_json's message.
        message: String,
    },
}

fn now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// The model files the task of `config` loads, with their hashes.
pub fn model_files(config: &TrainConfig) -> Result<Vec<ModelFile>, ProvenanceError> {
    let file = |name: String, bytes: &[u8]| ModelFile { name, sha256: sha256_hex(bytes) };
    if let Some(TaskKind::Locomotion(task)) = TaskKind::from_name(&config.env) {
        let m = task.builtin();
        return Ok(vec![file(format!("models/{}", m.file_name()), m.xml().as_bytes())]);
    }
    if config.env != "snu_humanoid" {
        return Ok(Vec::new());
    }
    match &config.assets {
        None => {
            let (texts, names) = (BuiltinMass::SnuLower.xml(), BuiltinMass::SnuLower.file_names());
            Ok(vec![file(names.0.into(), texts.0.as_bytes()), file(names.1.into(), texts.1.as_bytes())])
        }
        Some(dir) => ["human.xml", "muscle284.xml"]
            .iter()
            .map(|f| {
                let path = Path::new(dir).join(f);
                let bytes = std::fs::read(&path).map_err(|source| ProvenanceError::Io { path: path.clone(), source })?;
                Ok(file(path.display().to_string(), &bytes))
            })
            .collect(),
    }
}

/// Reads `dir/provenance.json`.
pub fn read(dir: &Path) -> Result<Provenance, ProvenanceError> {
    let path = dir.join(FILE_NAME);
    let text = std::fs::read_to_string(&path).map_err(|source| ProvenanceError::Io { path: path.clone(), source })?;
    serde_json::from_str(&text).map_err(|e| ProvenanceError::Malformed { path, message: e.to_string() })
}

fn write(dir: &Path, p: &Provenance) -> Result<(), ProvenanceError> {
    let path = dir.join(FILE_NAME);
    let json = serde_json::to_vec_pretty(p).expect("provenance serialises");
    write_atomic(&path, &json).map_err(|source| ProvenanceError::Io { path, source })
}

/// Records the start of a session: a fresh run (`resume` false) writes the file anew; a resume
/// adds a session to it (or writes it anew if it is missing).
pub fn write_start(dir: &Path, config: &TrainConfig, resume: bool) -> Result<Provenance, ProvenanceError> {
    let session = Session { kind: if resume { "resume" } else { "start" }.into(), start_time: now(), build: Build::current(), host: Host::current(), end: None };
    let mut p = match resume.then(|| read(dir)) {
        Some(Ok(p)) => p,
        _ => Provenance {
            config: config.clone(),
            config_sha256: sha256_hex(config_text(config).as_bytes()),
            model_files: model_files(config)?,
            seed: config.seed,
            sessions: Vec::new(),
        },
    };
    p.sessions.push(session);
    write(dir, &p)?;
    Ok(p)
}

/// Records the end of the current session: `status`, the run's epochs and wall time so far, and
/// its last metrics row.
pub fn write_end(dir: &Path, status: &str, epochs_done: usize, wall_seconds: f64, last: Option<&EpochMetrics>) -> Result<(), ProvenanceError> {
    let mut p = read(dir)?;
    let end = End { end_time: now(), wall_seconds, epochs_done, status: status.into(), final_metrics: last.cloned() };
    if let Some(s) = p.sessions.last_mut() {
        s.end = Some(end);
    }
    write(dir, &p)
}
