//! # shac: short-horizon actor-critic through a differentiable simulator, every gradient checked
//!
//! The crate is built in layers, each depending only on those below it:
//!
//! | module | what it holds |
//! |---|---|
//! | [`scalar`] | the `Real` trait that `f64` and dual numbers satisfy |
//! | [`spatial`] | 6-D motion and force vectors, transforms, inertias (Featherstone), with adjoints |
//! | [`linalg`] | Cholesky factor and solve (dense, and tree-sparse for mass matrices), with adjoints |
//! | [`sim`] | the articulated-body simulator: model, loaders, kinematics, dynamics, the step |
//! | [`nn`] | layers, MLP, actor, critic, Adam, the observation normaliser |
//! | [`envs`] | the `Task` trait, `BatchedEnv`, the tasks and their registry |
//! | [`loss`] | L₀, L_λ, the blend and the TD(λ) targets |
//! | [`estimators`] | FoBG, ZoBG, cGSG, AoBG and the α rule |
//! | [`toys`] | the estimators' toy problems |
//! | [`train`] | configs, the SHAC window and loop, critic fit, audit, checkpoints, metrics, plots |
//! | [`render`], [`probe`] | GIFs of a policy; `shac probe` |
//! | [`selfcheck`] | the registry of every layer's gradient checks, which `shac check` runs |
//!
//! What each layer may import, one epoch's data flow and the simulator's stages:
//! `docs/architecture.md`.
//!
//! Every differentiable piece is a pair: a forward function generic over [`scalar::Real`], and
//! a hand-written adjoint (VJP) on `f64`. The `shac-oracles` crate judges each pair with
//! dual numbers and finite differences; see `proptests/` for the property suite.

pub mod scalar;
pub mod envs;
pub mod estimators;
pub mod linalg;
pub mod loss;
pub mod probe;
pub mod probe_rollout;
pub mod nn;
pub mod render;
pub mod spatial;
pub mod summary;
pub mod sweep;
pub mod selfcheck;
pub mod sim;
pub mod toys;
pub mod train;
