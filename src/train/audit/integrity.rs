//! The integrity checks of `shac audit`: the checkpoint, the config and the provenance record
//! of a run folder.

use std::path::Path;

use crate::train::config::TrainConfig;
use crate::train::run;
use crate::train::trainer::TrainerState;

/// The run's checkpoint, read and verified; with what was verified.
pub fn checkpoint(dir: &Path) -> Result<(TrainerState, String), String> {
    let state = run::load_checkpoint(dir).map_err(|e| e.to_string())?;
    let detail = format!("{} read, epoch {}", dir.join(crate::train::checkpoint::FILE_NAME).display(), state.learner.epoch);
    Ok((state, detail))
}

/// `config.toml` parses and equals the checkpoint's configuration.
pub fn config(dir: &Path, saved: Option<&TrainConfig>) -> Result<String, String> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cfg: TrainConfig = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    match saved {
        Some(s) if *s != cfg => Err(format!("{} differs from the configuration inside the checkpoint", path.display())),
        Some(_) => Ok(format!("{} equals the checkpoint's configuration", path.display())),
        None => Ok(format!("{} parses", path.display())),
    }
}

/// `provenance.json` is present and parses.
pub fn provenance(dir: &Path) -> Result<String, String> {
    let path = dir.join("provenance.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str::<serde_json::Value>(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(format!("{} present", path.display()))
}
