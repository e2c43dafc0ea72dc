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
//! - [`rng`]: per-environment random streams and their checkpoint snapshots.

pub mod action;
pub mod batch;
pub mod cartpole;
pub mod locomotion;
pub mod registry;
pub mod rng;
pub mod scene;
pub mod snu_humanoid;
pub mod task;

pub use batch::{BatchSnapshot, BatchedEnv, StepOutput};
pub use cartpole::CartPole;
pub use task::{Rollout, StepCotangents, Task};

/// The self-checks of this module for `shac check`: three chained CartPole steps (dynamics,
/// observation, reward) and their reverse, against both oracles.
pub fn selfchecks() -> Vec<shac_oracles::NamedCheck> {
    use rand::RngExt;
    vec![shac_oracles::NamedCheck {
        name: "envs: CartPole 3-step rollout (state, observation, reward) VJP",
        run: |rng, opts| {
            let f = Rollout { task: &CartPole, steps: 3 };
            // Random states (cart within its limits, any pole angle) and actions inside the clip.
            let x = vec![
                rng.random_range(-3.5..3.5),
                rng.random_range(-7.0..7.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(-0.95..0.95),
                rng.random_range(-0.95..0.95),
                rng.random_range(-0.95..0.95),
            ];
            shac_oracles::check::dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, rng, opts)
        },
    }]
}
