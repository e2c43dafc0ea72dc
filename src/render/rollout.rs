//! `shac render`: a run's deterministic policy tanh(μ(norm(o))) rolled out for one episode (live
//! normaliser statistics, as `shac eval`), drawn as an animated GIF.

use std::path::Path;

use super::gif::{write_gif, GifOptions, RenderError};
use crate::envs::locomotion::env::{LocomotionEnv, LocomotionError};
use crate::envs::locomotion::Locomotion;
use crate::envs::{BatchedEnv, CartPole, Task};
use crate::nn::actor::ActorTape;
use crate::sim::model::Model;
use crate::train::run::{load_checkpoint, RunError};
use crate::train::trainer::TrainerState;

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
        state[..self.task().dims().0].to_vec()
    }
    fn follow_root(&self) -> bool {
        true
    }
}

/// Why a run could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderRunError {
    /// The run could not be loaded.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The GIF could not be drawn or written.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The run's task has no scene.
    #[error("task {0:?} cannot be rendered (available: cartpole, hopper, cheetah, ant, humanoid)")]
    UnknownTask(String),
    /// The task's model could not be built.
    #[error(transparent)]
    Task(#[from] LocomotionError),
}

/// Control steps per GIF frame: 3 steps of 1/60 s, i.e. 20 frames per simulated second.
const STEPS_PER_FRAME: usize = 3;
/// Seed salt of the rendered episode's start state (distinct from training and evaluation).
const RENDER_SEED_SALT: u64 = 0x9e1d_e7a1;

/// Renders one episode of the run in `dir` into `out`; returns the number of control steps
/// drawn (the episode ends at the time-out or at its first termination).
pub fn render_run(dir: &Path, out: &Path) -> Result<usize, RenderRunError> {
    let state = load_checkpoint(dir)?;
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let env = state.config.env.as_str();
    if env == "cartpole" {
        return render_task(CartPole, &state, &name, out);
    }
    match Locomotion::from_name(env) {
        Some(task) => render_task(LocomotionEnv::new(task)?, &state, &name, out),
        None => Err(RenderRunError::UnknownTask(env.to_string())),
    }
}

/// Rolls out `task` under the run's deterministic policy and writes the GIF.
pub fn render_task<K: Scene>(task: K, state: &TrainerState, name: &str, out: &Path) -> Result<usize, RenderRunError> {
    let model = task.scene_model();
    let follow_root = task.follow_root();
    let title = format!("{} {}", task.name(), name);
    let steps = task.episode_length();
    let od = task.obs_dim();
    let mut env = BatchedEnv::new(task, 1, state.config.seed ^ RENDER_SEED_SALT, state.config.stochastic_init);
    let mut tape = ActorTape::new();
    let mut nobs = vec![0.0; od];
    let mut frames = vec![env.task().scene_q(env.states())];
    let mut drawn = 0;
    for t in 0..steps {
        state.obs_rms.normalize(&env.observations(), &mut nobs);
        let actions = state.actor.forward(&nobs, None, &mut tape).to_vec();
        let before = env.states().to_vec();
        let out = env.step(&actions);
        drawn = t + 1;
        if out.done(0) {
            // The state was reset inside the step; the episode ends here (last frame: the
            // state the final step started from).
            frames.push(env.task().scene_q(&before));
            break;
        }
        if drawn % STEPS_PER_FRAME == 0 {
            frames.push(env.task().scene_q(env.states()));
        }
    }
    let opts = GifOptions {
        width: 480,
        height: 270,
        frame_delay_ms: (1000.0 * STEPS_PER_FRAME as f64 / 60.0).round() as u32,
        follow_root,
        seconds_per_frame: STEPS_PER_FRAME as f64 / 60.0,
        title,
    };
    write_gif(&model, &frames, out, &opts)?;
    Ok(drawn)
}
