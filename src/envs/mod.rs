//! Batched differentiable environments.
//!
//! - [`task`]: one environment as pure functions (a forward step generic over the scalar, and
//!   its hand-written reverse), the [`Task`] trait.
//! - [`batch`]: N environments stepped in parallel, with terminated/truncated, reset inside the
//!   step and explosion flags, the [`BatchedEnv`].
//! - [`cartpole`]: CartPole swing-up in closed form.
//! - [`locomotion`], [`snu_humanoid`]: the simulator's tasks.
//! - [`registry`]: every task by name, built from a run's configuration.
//! - [`scene`]: how a task's state is drawn.
//! - [`check`]: the oracle adaptors ([`check::StepChain`]: K steps as one function) and this
//!   layer's `shac check` entries.
//! - [`rng`]: per-environment random streams and their checkpoint snapshots.

pub mod action;
pub mod batch;
pub mod cartpole;
pub mod check;
pub mod locomotion;
pub mod lockstep;
pub mod registry;
pub mod rng;
pub mod scene;
pub mod snu_humanoid;
pub mod task;

pub use batch::{BatchSnapshot, BatchedEnv, StepOutput};
pub use cartpole::CartPole;
pub use task::{StepCotangents, StepVjpJob, Task, LANES};
