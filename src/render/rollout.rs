//! `shac render`: a run's deterministic policy tanh(μ(norm(o))) rolled out for one episode (live
//! normaliser statistics, as `shac eval`), drawn as an animated GIF.

use std::path::Path;

use super::gif::{write_gif, GifOptions, RenderError};
use crate::envs::registry::{build, TaskError, TaskVisitor};
use crate::envs::scene::Scene;
use crate::envs::BatchedEnv;
use crate::nn::actor::ActorTape;
use crate::train::run::{load_checkpoint, RunError};
use crate::train::trainer::TrainerState;

/// Why a run could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderRunError {
    /// The run could not be loaded.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The GIF could not be drawn or written.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The run's task could not be built.
    #[error(transparent)]
    Task(#[from] TaskError),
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
    let config = &state.learner.config;
    let render = Render { state: &state, name: &name, out, path: dir.join(crate::train::checkpoint::FILE_NAME) };
    build(&config.env, &config.snu_options(), render)?
}

/// Renders the run's deterministic policy on its task.
struct Render<'a> {
    state: &'a TrainerState,
    name: &'a str,
    out: &'a Path,
    path: std::path::PathBuf,
}

impl TaskVisitor for Render<'_> {
    type Output = Result<usize, RenderRunError>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        let path = self.path;
        crate::train::checkpoint::check_task(self.state, &task).map_err(|source| RunError::Task { path, source })?;
        render_task(task, self.state, self.name, self.out)
    }
}

/// Rolls out `task` under the run's deterministic policy and writes the GIF.
pub fn render_task<K: Scene>(task: K, state: &TrainerState, name: &str, out: &Path) -> Result<usize, RenderRunError> {
    let model = task.scene_model();
    let follow_root = task.follow_root();
    let title = format!("{} {}", task.name(), name);
    let steps = task.episode_length();
    let od = task.obs_dim();
    let mut env = BatchedEnv::new(task, 1, state.learner.config.seed ^ RENDER_SEED_SALT, state.learner.config.stochastic_init);
    let mut tape = ActorTape::new();
    let mut nobs = vec![0.0; od];
    let mut frames = vec![env.task().scene_q(env.states())];
    let mut drawn = 0;
    for t in 0..steps {
        state.learner.obs_rms.normalize(&env.observations(), &mut nobs);
        let actions = state.learner.actor.forward(&nobs, None, &mut tape).to_vec();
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
