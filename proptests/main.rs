//! The property-test suite: one module per layer, named after it. Run with `cargo test`.
//! `PROPTEST_CASES` raises the number of cases of every property (default 256).

mod envs;
mod estimators;
mod linalg;
mod loss;
mod mjcf;
mod nn;
mod probe;
mod scalar;
mod snu;
mod sim_local;
mod toys;
mod sim_dynamics;
mod spatial;
mod train;
mod sim_step;
mod sim_mujoco;
