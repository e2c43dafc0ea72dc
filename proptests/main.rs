//! The property-test suite: one module per layer, named after it. Run with `cargo test`.
//! `PROPTEST_CASES` raises the number of cases of every property (default 256).

mod envs;
mod estimators;
mod loss;
mod probe;
mod mjcf;
mod scalar;
mod sim_local;
mod toys;
mod nn;
mod train;
mod audit;
mod locomotion;
mod linalg;
mod sim_dynamics;
mod spatial;
mod snu;
mod sim_step;
mod sim_mujoco;
mod cartpole_articulated;
