//! Training runs: configuration, metrics, plots (and, with the networks and losses, the SHAC
//! loop, checkpoints and evaluation).

pub mod check;
pub mod config;
pub mod metrics;
pub mod plot;

pub use config::{Algo, AlphaEpsilon, ConfigError, TrainConfig};
pub mod atomic;
pub mod checkpoint;
pub mod lock;
pub mod provenance;
pub mod audit;
pub mod presets;
pub mod critic_fit;
pub mod phase;
pub mod rollout;
pub mod trainer;

pub use trainer::{Learner, Trainer, TrainerState, TrainError};
pub mod run;
pub mod variants;
pub mod window_check;
