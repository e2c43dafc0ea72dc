//! How a task's state is drawn: the model whose shapes `shac render` draws, the model
//! configuration q of a state, the control step, and the muscles' activations.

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
    /// The duration of one control step (s).
    fn control_step(&self) -> f64;
    /// The activation α ∈ [0, 1] of each muscle of [`Scene::scene_model`] during the control
    /// step that reached `next_state` under `action`; empty for a task without muscles.
    fn muscle_activations(&self, next_state: &[f64], action: &[f64]) -> Vec<f64> {
        let _ = (next_state, action);
        Vec::new()
    }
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
    fn control_step(&self) -> f64 {
        super::cartpole::DT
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
    fn control_step(&self) -> f64 {
        super::locomotion::DT
    }
}

/// A muscle humanoid state [q, q̇] (and, with activation dynamics, the activations a) is drawn
/// at its q on the task's MASS model (boxes), its muscles at their activations.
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
    fn control_step(&self) -> f64 {
        super::snu_humanoid::DT
    }
    /// With activation dynamics (Hill) the next state ends with the activations the step ran
    /// with; without, α = 0.5·clip(u, −1, 1) + 0.5 of the action.
    fn muscle_activations(&self, next_state: &[f64], action: &[f64]) -> Vec<f64> {
        let model = self.simulator().model();
        if M::ACTIVATION_STATE {
            next_state[model.nq + model.nv..].to_vec()
        } else {
            super::snu_humanoid::muscle_activations(action)
        }
    }
}
