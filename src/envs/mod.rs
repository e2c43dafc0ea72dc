//! Batched differentiable environments.
//!
//! - [`task`]: one environment as pure functions (a forward step generic over the scalar, and
//!   its hand-written reverse), the [`Task`] trait.
//! - [`batch`]: N environments stepped in parallel, with terminated/truncated, reset inside the
//!   step and explosion flags, the [`BatchedEnv`].
//! - [`cartpole`]: CartPole swing-up in closed form.
//! - [`rng`]: per-environment random streams and their checkpoint snapshots.

pub mod batch;
pub mod cartpole;
pub mod rng;
pub mod task;

pub use batch::{BatchSnapshot, BatchedEnv, StepOutput};
pub use cartpole::CartPole;
pub use task::{Rollout, StepCotangents, Task};
