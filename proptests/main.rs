//! The property-test suite, one integration-test binary. Run with `cargo test`;
//! `PROPTEST_CASES` raises the number of cases of every property (default 256).
//!
//! Modules, from the bottom layer up (most are named after the layer they test; the simulator's
//! tests are split by what they exercise, and the tasks' by task):
//!
//! | module | what it tests |
//! |---|---|
//! | `scalar` | constants and real parts on f64 and dual numbers |
//! | `spatial`, `linalg` | spatial algebra; Cholesky factor and solve, with adjoints |
//! | `sim_local` | joint forces, ground contact, integrator, muscles: the per-body primitives |
//! | `sim_dynamics` | kinematics, mass matrix, bias forces and forward dynamics on random trees |
//! | `sim_step` | wrench assembly, one substep, a whole control step and their adjoints |
//! | `sim_mujoco` | the simulator against MuJoCo's numbers (`fixtures/mujoco`) |
//! | `mjcf` | the MJCF loader |
//! | `nn` | layers, MLP, actor, critic, Adam, normaliser |
//! | `envs`, `cartpole_articulated` | CartPole's step and reverse; its closed form against the simulator |
//! | `locomotion`, `snu` | the locomotion tasks; the muscle humanoid |
//! | `loss` | L₀, L_λ, the blend, the TD(λ) targets |
//! | `estimators`, `toys` | the gradient estimators and their toy problems |
//! | `train` | configuration, metrics, plots, the SHAC window and the estimators in it |
//! | `audit` | the in-run gradient audit: a planted wrong adjoint is caught and replayed, audits pass on every task, leave training unchanged |
//! | `runs` | run folders: the lock, hashed and validated checkpoints, interrupts, configs completed from presets |
//! | `probe` | `shac probe` end to end through the binary |
//!
//! Tests that compare against the original authors' files (not in the repository) are skipped
//! where those are absent, saying so (`shac_oracles::external`).

mod scalar;

mod linalg;
mod spatial;

mod sim_dynamics;
mod sim_local;
mod sim_mujoco;
mod sim_step;
mod lanes;

mod mjcf;

mod nn;

mod cartpole_articulated;
mod envs;
mod locomotion;
mod snu;

mod loss;

mod estimators;
mod toys;

mod train;
mod audit;
mod runs;

mod probe;
