//! Frames of a rollout drawn into an animated GIF: the ground line with tick marks every
//! 0.5 m (so that motion shows when the camera follows the body), each shape's side-view
//! silhouette filled in its link's colour, and a caption.

use std::path::Path;

use plotters::prelude::*;

use super::error::RenderError;
use super::project::{silhouettes, Silhouette};
use crate::sim::model::Model;

/// Drawing options.
#[derive(Clone, Debug)]
pub struct GifOptions {
    /// Image size in pixels.
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// Delay between frames (ms; GIF stores centiseconds).
    pub frame_delay_ms: u32,
    /// Keep the first link (the root) horizontally centred; otherwise a fixed camera spans
    /// every frame.
    pub follow_root: bool,
    /// Simulated seconds per frame, for the caption's clock.
    pub seconds_per_frame: f64,
    /// Caption prefix, e.g. the task and run name.
    pub title: String,
}

/// Fill colours, cycled by link index.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws one frame per configuration in `frames` (each a q of `model`) into the GIF `out`.
pub fn write_gif(model: &Model, frames: &[Vec<f64>], out: &Path, opts: &GifOptions) -> Result<(), RenderError> {
    if frames.is_empty() {
        return Err(RenderError::Empty);
    }
    let mut scenes = Vec::with_capacity(frames.len());
    for (frame, q) in frames.iter().enumerate() {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(RenderError::NonFinite { episode: 0, frame });
        }
        scenes.push(silhouettes(model, q).map_err(|source| RenderError::State { episode: 0, frame, source })?);
    }
    // Scene extent over all frames (with radii), for a camera that does not zoom.
    let (mut xmin, mut xmax, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for s in scenes.iter().flatten() {
        let pts: Vec<(f64, f64, f64)> = match &s.1 {
            Silhouette::Disc { centre, radius } => vec![(centre.0, centre.1, *radius)],
            Silhouette::Polygon(p) => p.iter().map(|&(x, z)| (x, z, 0.0)).collect(),
        };
        for (x, z, r) in pts {
            xmin = xmin.min(x - r);
            xmax = xmax.max(x + r);
            zmax = zmax.max(z + r);
        }
    }
    let (zlo, zhi) = (-0.2, zmax + 0.3);
    let scale = opts.height as f64 / (zhi - zlo); // pixels per metre
    let half_view = 0.5 * opts.width as f64 / scale;
    let write_err = |e: &dyn std::fmt::Display| RenderError::Write { path: out.to_path_buf(), reason: e.to_string() };
    crate::train::plot::register_font();
    let root = BitMapBackend::gif(out, (opts.width, opts.height), opts.frame_delay_ms).map_err(|e| write_err(&e))?.into_drawing_area();
    for (k, scene) in scenes.iter().enumerate() {
        let centre = if opts.follow_root { root_x(model, &frames[k]) } else { 0.5 * (xmin + xmax) };
        let px = |x: f64, z: f64| (((x - centre + half_view) * scale) as i32, ((zhi - z) * scale) as i32);
        root.fill(&WHITE).map_err(|e| write_err(&e))?;
        let ground = px(0.0, 0.0).1;
        root.draw(&Rectangle::new([(0, ground), (opts.width as i32, opts.height as i32)], RGBColor(225, 225, 225).filled()))
            .map_err(|e| write_err(&e))?;
        let first_tick = ((centre - half_view) / 0.5).floor() as i64;
        for t in first_tick..=first_tick + (4.0 * half_view) as i64 + 2 {
            let (x, _) = px(t as f64 * 0.5, 0.0);
            root.draw(&PathElement::new(vec![(x, ground), (x, ground + 6)], BLACK)).map_err(|e| write_err(&e))?;
        }
        root.draw(&PathElement::new(vec![(0, ground), (opts.width as i32, ground)], BLACK.stroke_width(2)))
            .map_err(|e| write_err(&e))?;
        for (link, s) in scene {
            let style = PALETTE[link % PALETTE.len()].filled();
            match s {
                Silhouette::Disc { centre, radius } => {
                    root.draw(&Circle::new(px(centre.0, centre.1), ((radius * scale).round() as i32).max(1), style))
                }
                Silhouette::Polygon(p) => root.draw(&Polygon::new(p.iter().map(|&(x, z)| px(x, z)).collect::<Vec<_>>(), style)),
            }
            .map_err(|e| write_err(&e))?;
        }
        let caption = format!("{}  t = {:.2} s", opts.title, k as f64 * opts.seconds_per_frame);
        root.draw(&Text::new(caption, (8, 8), ("sans-serif", 16).into_font().color(&BLACK))).map_err(|e| write_err(&e))?;
        root.present().map_err(|e| write_err(&e))?;
    }
    Ok(())
}

/// World x of the first link's origin.
fn root_x(model: &Model, q: &[f64]) -> f64 {
    let mut kin = crate::sim::kinematics::Kinematics::<f64>::new(model);
    // The frame was already projected successfully, so kinematics cannot fail here.
    match crate::sim::kinematics::forward_kinematics(model, q, &mut kin) {
        Ok(()) => kin.pose[0].pos.x,
        Err(_) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A three-frame cart-pole GIF is written and starts with the GIF89a signature.
    #[test]
    fn writes_an_animated_gif() {
        let model = crate::sim::mjcf::BuiltinModel::Cartpole.load().unwrap();
        let dir = std::env::temp_dir().join(format!("shac-render-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("cartpole.gif");
        let frames = vec![vec![0.0, 0.0], vec![0.5, 1.0], vec![1.0, 3.0]];
        let opts = GifOptions { width: 160, height: 120, frame_delay_ms: 50, follow_root: false, seconds_per_frame: 0.05, title: "test".into() };
        write_gif(&model, &frames, &out, &opts).unwrap();
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(&bytes[..6], b"GIF89a");
        assert!(matches!(write_gif(&model, &[], &out, &opts), Err(RenderError::Empty)));
        assert!(matches!(write_gif(&model, &[vec![f64::NAN, 0.0]], &out, &opts), Err(RenderError::NonFinite { frame: 0, .. })));
        assert!(matches!(write_gif(&model, &[vec![0.0]], &out, &opts), Err(RenderError::State { frame: 0, .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
