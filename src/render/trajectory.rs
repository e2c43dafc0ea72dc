//! A recorded trajectory: K episodes of a task under a run's deterministic policy
//! tanh(μ(norm(o))) (live normaliser statistics, as `shac eval`), one frame per control step,
//! ready to be drawn.

use crate::envs::scene::Scene;
use crate::envs::BatchedEnv;
use crate::nn::actor::ActorTape;
use crate::train::trainer::TrainerState;

/// Seed salt of the rendered episodes' start states (distinct from training and evaluation).
const RENDER_SEED_SALT: u64 = 0x9e1d_e7a1;

/// One recorded episode. Frame f is the state after f control steps; an episode that ended
/// before the longest one holds its last frame to the end, so every episode of a
/// [`RecordedTrajectory`] has the same number of frames.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedEpisode {
    /// The model configuration q of each frame ([`Scene::scene_q`]).
    pub configurations: Vec<Vec<f64>>,
    /// The return accumulated up to each frame: Σ_{t<f} r_t (undiscounted).
    pub returns: Vec<f64>,
    /// Each muscle's activation α during the step that starts at each frame (the last frame
    /// repeats the last step's); empty lists for a task without muscles.
    pub activations: Vec<Vec<f64>>,
    /// Control steps taken before the episode ended.
    pub steps: usize,
    /// Whether it ended by failure (the task's termination), not by the time-out.
    pub terminated: bool,
}

/// K episodes recorded side by side, with the control step they were taken at.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedTrajectory {
    /// The episodes, each with the same number of frames.
    pub episodes: Vec<RecordedEpisode>,
    /// Duration of one control step, i.e. of one frame (s).
    pub control_step: f64,
}

impl RecordedTrajectory {
    /// Frames per episode (the longest episode's steps + 1).
    pub fn frames(&self) -> usize {
        self.episodes.first().map_or(0, |e| e.configurations.len())
    }
}

/// Rolls out `episodes` environments of `task` under the deterministic policy of `state`, each
/// for its first episode (to its time-out or its first termination), and records them.
/// The final frame of an episode is the state its last step reached (before the reset), unless
/// that step was invalid (non-finite), in which case it is the state the step started from.
pub fn record_episodes<K: Scene>(task: K, state: &TrainerState, episodes: usize) -> RecordedTrajectory {
    let (sd, od, ad) = (task.state_dim(), task.obs_dim(), task.act_dim());
    let (length, control_step) = (task.episode_length(), task.control_step());
    let config = &state.learner.config;
    let mut env = BatchedEnv::new(task, episodes, config.seed ^ RENDER_SEED_SALT, config.stochastic_init);
    let mut recorded: Vec<RecordedEpisode> = env
        .states()
        .chunks(sd)
        .map(|s| RecordedEpisode {
            configurations: vec![env.task().scene_q(s)],
            returns: vec![0.0],
            activations: Vec::new(),
            steps: 0,
            terminated: false,
        })
        .collect();
    let mut running = vec![true; episodes];
    let mut tape = ActorTape::new();
    let mut nobs = vec![0.0; episodes * od];
    for _ in 0..length {
        state.learner.obs_rms.normalize(&env.observations(), &mut nobs);
        let actions = state.learner.actor.forward(&nobs, None, &mut tape).to_vec();
        let before = env.states().to_vec();
        let out = env.step(&actions);
        for (i, episode) in recorded.iter_mut().enumerate() {
            if !running[i] {
                continue;
            }
            let action = &actions[i * ad..(i + 1) * ad];
            let next = if !out.done(i) {
                env.states()[i * sd..(i + 1) * sd].to_vec()
            } else if out.invalid[i] {
                before[i * sd..(i + 1) * sd].to_vec()
            } else {
                // The batch has reset this environment; its dynamics are deterministic, so the
                // state the step reached is recomputed from the state it started from.
                env.task().dynamics(&before[i * sd..(i + 1) * sd], action)
            };
            episode.activations.push(env.task().muscle_activations(&next, action));
            episode.configurations.push(env.task().scene_q(&next));
            episode.returns.push(episode.returns.last().copied().unwrap_or(0.0) + out.rewards[i]);
            episode.steps += 1;
            if out.done(i) {
                running[i] = false;
                episode.terminated = out.terminated[i];
            }
        }
        if !running.contains(&true) {
            break;
        }
    }
    let frames = recorded.iter().map(|e| e.configurations.len()).max().unwrap_or(1);
    for episode in &mut recorded {
        let last = episode.activations.last().cloned().unwrap_or_default();
        episode.activations.resize(frames, last);
        let (q, r) = (episode.configurations[episode.configurations.len() - 1].clone(), episode.returns[episode.returns.len() - 1]);
        episode.configurations.resize(frames, q);
        episode.returns.resize(frames, r);
    }
    RecordedTrajectory { episodes: recorded, control_step }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::snu_humanoid::{SnuHumanoid, TERMINATION_HEIGHT};
    use crate::envs::Task;
    use crate::sim::mass_format::BuiltinMass;
    use crate::train::config::TrainConfig;
    use crate::train::trainer::Trainer;

    /// Two episodes of an untrained muscle humanoid, which falls long before the time-out:
    /// each ends terminated with its last frame the fallen state (below the termination
    /// height, not the reset start), frames are padded to the longer episode, returns
    /// accumulate, and every step carries one activation in [0, 1] per muscle.
    #[test]
    fn records_each_episode_to_its_fall() {
        let task = || SnuHumanoid::new(&BuiltinMass::SnuLower.load().unwrap()).unwrap();
        let text = crate::train::presets::preset("snu_humanoid", crate::train::Algo::Shac).unwrap();
        let config = TrainConfig::from_toml(text, std::path::Path::new("snu"), &["actor_hidden=[8]".into()]).unwrap();
        let state = Trainer::new(task(), config).unwrap().state();
        let muscles = task().scene_model().muscles.len();
        let trajectory = record_episodes(task(), &state, 2);
        assert_eq!(trajectory.control_step, task().control_step());
        let frames = trajectory.frames();
        assert_eq!(frames, trajectory.episodes.iter().map(|e| e.steps).max().unwrap() + 1);
        for episode in &trajectory.episodes {
            assert!(episode.terminated && episode.steps < task().episode_length());
            assert_eq!((episode.configurations.len(), episode.returns.len(), episode.activations.len()), (frames, frames, frames));
            let fallen = &episode.configurations[episode.steps];
            assert!(fallen[2] < TERMINATION_HEIGHT, "last frame's pelvis height {} is not a fall", fallen[2]);
            assert!(episode.configurations[frames - 1] == *fallen, "padding repeats the last frame");
            assert_eq!(episode.returns[0], 0.0);
            assert!(episode.returns[1..].iter().all(|r| r.is_finite()));
            assert!(episode.activations.iter().all(|a| a.len() == muscles && a.iter().all(|x| (0.0..=1.0).contains(x))));
        }
    }
}
