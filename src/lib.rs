//! # shac: short-horizon actor-critic through a differentiable simulator, every gradient checked
//!
//! The crate is built in layers, each depending only on those below it:
//!
//! | module | what it holds |
//! |---|---|
//! | [`scalar`] | the `Real` trait that `f64` and dual numbers satisfy |
//! | [`spatial`] | 6-D motion and force vectors, transforms, inertias (Featherstone), with adjoints |
//! | [`linalg`] | Cholesky factor and solve (dense, and tree-sparse for mass matrices), with adjoints |
//! | [`sim`] | the articulated-body simulator: model, kinematics, dynamics, builder |
//! | [`selfcheck`] | the registry of gradient checks that `shac check` runs |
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
