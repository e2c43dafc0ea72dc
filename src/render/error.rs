//! What can go wrong while drawing a recorded trajectory.

use std::path::PathBuf;

/// Why a trajectory could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No frames to draw.
    #[error("nothing to render: the trajectory has no frames")]
    Empty,
    /// A frame does not fit the model.
    #[error("episode {episode}, frame {frame}: {source}")]
    State {
        /// The episode index.
        episode: usize,
        /// The frame index.
        frame: usize,
        /// Why.
        source: crate::sim::state::StateError,
    },
    /// A configuration is not finite, so it cannot be drawn.
    #[error("episode {episode}, frame {frame}: the configuration has non-finite entries")]
    NonFinite {
        /// The episode index.
        episode: usize,
        /// The frame index.
        frame: usize,
    },
    /// The file could not be written.
    #[error("{path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}
