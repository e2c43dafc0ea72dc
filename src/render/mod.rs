//! Drawing a run's policy: `shac render RUN --out FILE.html|FILE.gif`.
//!
//! - [`trajectory`]: the recorded trajectory, K episodes of the run's deterministic policy, one
//!   frame (model configuration q, accumulated return, muscle activations) per control step;
//! - [`html`]: the interactive 3-D viewer, one self-contained HTML page with three.js
//!   (vendored in `assets/three/`) and the trajectory embedded (docs/rendering.md);
//! - [`project`] and [`gif`]: the side view, an orthographic projection of every shape onto the
//!   x–z plane drawn into an animated GIF (pure Rust, plotters' GIF backend);
//! - [`run`]: the command, choosing the format by the file's extension.
//!
//! A frame is one configuration q of a [`Model`](crate::sim::model::Model); the link poses come
//! from the simulator's forward kinematics, so whatever the simulator moves is what is drawn.

pub mod error;
pub mod gif;
pub mod html;
pub mod project;
pub mod run;
pub mod trajectory;

pub use error::RenderError;
pub use gif::{write_gif, GifOptions};
pub use run::{render_run, Format, RenderRunError, Rendered};
