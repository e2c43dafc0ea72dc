//! How a task's state is drawn: the model whose shapes `shac render` projects, and the model
//! configuration q of a state.

use super::locomotion::env::LocomotionEnv;
use super::snu_humanoid::SnuHumanoid;
use super::{CartPole, Task};
use crate::sim::model::Model;
use crate::sim::muscle::MuscleModel;

/// A task whose state can be drawn as a configuration of a model.
pub trait Scene: Task {
    /// The model whose shapes are drawn.
    fn scene_model(&self) -> Model;
    /// The model configuration q of a task state.
    fn scene_q(&self, state: &[f64]) -> Vec<f64>;
    /// Whether the camera follows the root (walkers) or stays fixed (CartPole).
    fn follow_root(&self) -> bool;
}

/// CartPole's state (x, θ, ẋ, θ̇) is q = (x, θ) of `models/cartpole.xml` (cart slide along x,
/// pole hinge about y pointing up at θ = 0: the same convention as `envs::cartpole`).
impl Scene for CartPole {
    fn scene_model(&self) -> Model {
        // The shipped file is covered by the mjcf tests, so loading it cannot fail.
        crate::sim::mjcf::BuiltinModel::Cartpole.load().expect("models/cartpole.xml loads")
    }
    fn scene_q(&self, state: &[f64]) -> Vec<f64> {
        state[..2].to_vec()
    }
    fn follow_root(&self) -> bool {
        false
    }
}

/// A locomotion state [q, q̇, a] is drawn at its q on the task's model (with the ground).
impl Scene for LocomotionEnv {
    fn scene_model(&self) -> Model {
        self.simulator().model().clone()
    }
    fn scene_q(&self, state: &[f64]) -> Vec<f64> {
        state[..self.task().dims().nq].to_vec()
    }
    fn follow_root(&self) -> bool {
        true
    }
}

/// A muscle humanoid state [q, q̇] is drawn at its q on the task's MASS model (boxes).
impl<M: MuscleModel + Send + Sync> Scene for SnuHumanoid<M> {
    fn scene_model(&self) -> Model {
        self.simulator().model().clone()
    }
    fn scene_q(&self, state: &[f64]) -> Vec<f64> {
        state[..self.simulator().model().nq].to_vec()
    }
    fn follow_root(&self) -> bool {
        true
    }
}
