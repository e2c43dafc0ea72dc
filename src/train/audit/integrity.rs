//! The integrity checks of `shac audit`: the checkpoint, the config and the provenance record
//! of a run folder.

use std::path::Path;

use crate::train::config::TrainConfig;
use crate::train::{checkpoint, provenance};
use crate::train::trainer::TrainerState;

/// The run's checkpoint, read and verified; with what was verified.
pub fn checkpoint(dir: &Path) -> Result<(TrainerState, String), String> {
    let path = dir.join(checkpoint::FILE_NAME);
    let v = checkpoint::load_verified(&path).map_err(|e| e.to_string())?;
    let detail = format!("{} read, sha256 {} verified, epoch {}", path.display(), v.sha256, v.state.learner.epoch);
    Ok((v.state, detail))
}

/// `config.toml` parses, equals the checkpoint's configuration, and its SHA-256 is the one
/// `provenance.json` recorded.
pub fn config(dir: &Path, saved: Option<&TrainConfig>) -> Result<String, String> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cfg: TrainConfig = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if saved.is_some_and(|s| *s != cfg) {
        return Err(format!("{} differs from the configuration inside the checkpoint", path.display()));
    }
    let sha = checkpoint::sha256_hex(text.as_bytes());
    match provenance::read(dir) {
        Ok(p) if p.config_sha256 != sha => Err(format!("{}: sha256 {sha}, provenance.json recorded {}", path.display(), p.config_sha256)),
        Ok(_) => Ok(format!("{} sha256 {} as recorded, equals the checkpoint's configuration", path.display(), &sha[..12])),
        Err(_) => Ok(format!("{} equals the checkpoint's configuration (no provenance to hash against)", path.display())),
    }
}

/// `provenance.json` is present and valid.
pub fn provenance(dir: &Path) -> Result<String, String> {
    let p = provenance::read(dir).map_err(|e| e.to_string())?;
    Ok(format!("present: seed {}, {} model files, {} sessions", p.seed, p.model_files.len(), p.sessions.len()))
}
