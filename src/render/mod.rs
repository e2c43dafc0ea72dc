//! Animated GIFs of rollouts, in pure Rust (plotters' GIF backend, the embedded DejaVu font).
//!
//! - [`project`]: the side view, an orthographic projection of every shape onto the x–z plane
//!   (spheres → discs, capsules → stadiums, boxes → the convex hull of their corners);
//! - [`gif`]: drawing frames (ground, shapes, caption) into an animated GIF;
//! - [`rollout`]: `shac render`, a run's deterministic policy rolled out and drawn.
//!
//! A frame is one configuration q of a [`Model`](crate::sim::model::Model); the link poses come
//! from the simulator's forward kinematics, so whatever the simulator moves is what is drawn.

pub mod gif;
pub mod project;
pub mod rollout;

pub use gif::{write_gif, GifOptions, RenderError};
pub use rollout::{render_run, RenderRunError};
