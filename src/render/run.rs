//! `shac render RUN --out FILE`: a run's deterministic policy recorded for K episodes
//! ([`record_episodes`]) and written in the format the file's extension names: `.html`, the
//! interactive 3-D viewer ([`super::html`]); `.gif`, the animated side view ([`super::gif`]).

use std::path::Path;

use super::error::RenderError;
use super::gif::{write_gif, GifOptions};
use super::html::{write_html, PageInfo};
use super::trajectory::{record_episodes, RecordedTrajectory};
use crate::envs::registry::{build, TaskError, TaskVisitor};
use crate::envs::scene::Scene;
use crate::train::run::{check_output_file, load_checkpoint, RunError};
use crate::train::trainer::TrainerState;

/// Why a run could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderRunError {
    /// The run could not be loaded.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The trajectory could not be drawn or written.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The run's task could not be built.
    #[error(transparent)]
    Task(#[from] TaskError),
    /// The request itself is invalid.
    #[error("{path}: {reason}")]
    Request {
        /// The output file.
        path: std::path::PathBuf,
        /// Why.
        reason: String,
    },
}

/// The output format, from the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.html`: the self-contained 3-D viewer.
    Html,
    /// `.gif`: the animated side view.
    Gif,
}

impl Format {
    /// The format `out`'s extension names (case-insensitive).
    pub fn of(out: &Path) -> Option<Format> {
        [Format::Html, Format::Gif].into_iter().find(|f| out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case(f.extension())))
    }
    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Html => "html",
            Format::Gif => "gif",
        }
    }
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// Control steps of each episode.
    pub steps: Vec<usize>,
    /// Each episode's return.
    pub returns: Vec<f64>,
}

impl Rendered {
    /// One line: each episode's control steps and return.
    pub fn summary(&self) -> String {
        let each: Vec<String> = self.steps.iter().zip(&self.returns).map(|(s, r)| format!("{s} control steps, return {r:.1}")).collect();
        each.join("; ")
    }
}

/// Control steps per GIF frame: 3 steps of 1/60 s, i.e. 20 frames per simulated second.
const STEPS_PER_GIF_FRAME: usize = 3;

/// Records `episodes` episodes of the run in `dir` and writes them into `out` (format by
/// extension; a GIF shows one episode).
pub fn render_run(dir: &Path, out: &Path, episodes: usize) -> Result<Rendered, RenderRunError> {
    let request = |reason: &str| RenderRunError::Request { path: out.to_path_buf(), reason: reason.into() };
    let format = match Format::of(out) {
        Some(format) => format,
        None if out.is_dir() => return Err(request("is a folder; give a file name ending in .html or .gif, e.g. walk.html inside it")),
        None => return Err(request("unknown output format: the file name must end in .html or .gif")),
    };
    if episodes == 0 {
        return Err(request("--episodes must be at least 1"));
    }
    if format == Format::Gif && episodes > 1 {
        return Err(request("a GIF shows one episode; write .html for --episodes above 1"));
    }
    check_output_file(out, format.extension())?;
    let state = load_checkpoint(dir)?;
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let config = &state.learner.config;
    let render = Render { state: &state, name: &name, out, format, episodes, checkpoint: dir.join(crate::train::checkpoint::FILE_NAME) };
    build(&config.env, &config.snu_options(), render)?
}

/// Renders the run's deterministic policy on its task.
struct Render<'a> {
    state: &'a TrainerState,
    name: &'a str,
    out: &'a Path,
    format: Format,
    episodes: usize,
    /// The checkpoint file, for errors.
    checkpoint: std::path::PathBuf,
}

impl TaskVisitor for Render<'_> {
    type Output = Result<Rendered, RenderRunError>;
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output {
        let path = self.checkpoint;
        crate::train::checkpoint::check_task(self.state, &task).map_err(|source| RunError::Task { path, source })?;
        let model = task.scene_model();
        let (task_name, follow_root) = (task.name(), task.follow_root());
        let trajectory = record_episodes(task, self.state, self.episodes);
        match self.format {
            Format::Html => {
                write_html(&model, &trajectory, &PageInfo { task: task_name, run: self.name, follow_root }, self.out)?;
            }
            Format::Gif => {
                let title = format!("{task_name} {}", self.name);
                write_gif(&model, &gif_frames(&trajectory), self.out, &gif_options(&trajectory, follow_root, title))?;
            }
        }
        let episodes = &trajectory.episodes;
        Ok(Rendered { steps: episodes.iter().map(|e| e.steps).collect(), returns: episodes.iter().map(|e| e.returns.last().copied().unwrap_or(0.0)).collect() })
    }
}

/// The first episode's frames every [`STEPS_PER_GIF_FRAME`] steps, and its last frame.
fn gif_frames(trajectory: &RecordedTrajectory) -> Vec<Vec<f64>> {
    let episode = &trajectory.episodes[0];
    let last = episode.steps;
    (0..=last).filter(|f| f % STEPS_PER_GIF_FRAME == 0 || *f == last).map(|f| episode.configurations[f].clone()).collect()
}

fn gif_options(trajectory: &RecordedTrajectory, follow_root: bool, title: String) -> GifOptions {
    let seconds_per_frame = STEPS_PER_GIF_FRAME as f64 * trajectory.control_step;
    GifOptions {
        width: 480,
        height: 270,
        frame_delay_ms: (1000.0 * seconds_per_frame).round() as u32,
        follow_root,
        seconds_per_frame,
        title,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_follows_the_extension() {
        assert_eq!(Format::of(Path::new("walk.html")), Some(Format::Html));
        assert_eq!(Format::of(Path::new("a/WALK.HTML")), Some(Format::Html));
        assert_eq!(Format::of(Path::new("walk.gif")), Some(Format::Gif));
        assert_eq!(Format::of(Path::new("walk.png")), None);
        assert_eq!(Format::of(Path::new("walk")), None);
    }

    /// Bad requests are refused before the run is read, naming the file.
    #[test]
    fn bad_requests_name_the_file() {
        let dir = Path::new("no/such/run");
        for (out, episodes, needle) in [("w.png", 1, "unknown output format"), ("w.html", 0, "at least 1"), ("w.gif", 2, "one episode")] {
            let err = render_run(dir, Path::new(out), episodes).unwrap_err();
            assert!(matches!(err, RenderRunError::Request { .. }), "{err}");
            let text = err.to_string();
            assert!(text.starts_with(out) && text.contains(needle), "{text}");
        }
    }
}
