//! Learning curves: episode reward against environment steps (or all simulated steps, or wall
//! time: [`XAxis`]), one line per group of runs with a mean ± std band across its seeds. Text uses DejaVu Sans embedded in the binary
//! (`assets/fonts/DejaVuSans.ttf`, Bitstream Vera licence, see `LICENSE-DejaVu.txt`), so plots
//! need no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;

use super::metrics::read_rewards;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the embedded font as "sans-serif" (once); plots and GIFs call it before drawing text.
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // The embedded file is a valid TrueType font; failure here is a build defect.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the embedded DejaVu Sans does not parse: the build is broken");
        }
    });
}

/// One curve: a label and, per seed, its (epoch, x, reward) rows.
pub struct CurveGroup {
    /// Legend label.
    pub label: String,
    /// One entry per seed: (epoch, x, reward) with x on the plot's [`XAxis`].
    pub runs: Vec<Vec<(usize, f64, f64)>>,
}

/// The quantity on a learning curve's x axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum XAxis {
    /// Control steps of the training rollouts (`env_steps`).
    EnvSteps,
    /// Every simulated control step (`sim_steps`), the estimators' extra windows included.
    SimSteps,
    /// Training wall time in seconds.
    WallSeconds,
}

impl XAxis {
    /// The axis label.
    pub fn description(self) -> &'static str {
        match self {
            XAxis::EnvSteps => "environment steps (training rollouts)",
            XAxis::SimSteps => "simulated steps (all rollouts)",
            XAxis::WallSeconds => "wall time (minutes)",
        }
    }

    fn tick(self, x: f64) -> String {
        match self {
            XAxis::EnvSteps | XAxis::SimSteps => format!("{:.2}M", x / 1e6),
            XAxis::WallSeconds => format!("{:.0}", x / 60.0),
        }
    }
}

/// The run folders a path names: the path itself if it holds `metrics.csv`, else its
/// sub-folders that do (one per seed), sorted by name.
pub fn run_folders(path: &Path) -> Result<Vec<PathBuf>, String> {
    if path.join("metrics.csv").is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut dirs: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("metrics.csv").is_file()).collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(format!("{}: no metrics.csv in it or in its sub-folders", path.display()));
    }
    Ok(dirs)
}

/// Reads a group from a run folder or a folder of seed folders.
pub fn load_group(path: &Path) -> Result<CurveGroup, String> {
    let runs = run_folders(path)?
        .iter()
        .map(|d| read_rewards(&d.join("metrics.csv")).map(|rows| rows.into_iter().map(|(e, s, r)| (e, s as f64, r)).collect()))
        .collect::<Result<_, _>>()?;
    let label = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string());
    Ok(CurveGroup { label, runs })
}

/// Per epoch present in every seed: (x, mean, std) with x the seeds' mean x (the same for
/// steps; wall times differ) and std the sample standard deviation over seeds (0 for one seed).
pub fn mean_std(group: &CurveGroup) -> Vec<(f64, f64, f64)> {
    let Some(first) = group.runs.first() else { return vec![] };
    let mut out = Vec::new();
    for &(epoch, _, _) in first {
        let rows: Vec<(f64, f64)> =
            group.runs.iter().filter_map(|r| r.iter().find(|row| row.0 == epoch).map(|row| (row.1, row.2))).collect();
        if rows.len() != group.runs.len() {
            continue;
        }
        let n = rows.len() as f64;
        let x = rows.iter().map(|r| r.0).sum::<f64>() / n;
        let mean = rows.iter().map(|r| r.1).sum::<f64>() / n;
        let var = if rows.len() > 1 { rows.iter().map(|r| (r.1 - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
        out.push((x, mean, var.sqrt()));
    }
    out
}

/// Draws the groups into a 1024×640 PNG at `out`, x on `axis`.
pub fn plot_learning_curves(groups: &[CurveGroup], title: &str, axis: XAxis, out: &Path) -> Result<(), String> {
    register_font();
    let curves: Vec<_> = groups.iter().map(mean_std).collect();
    let pts = curves.iter().flatten();
    let (mut x1, mut y0, mut y1) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, m, s) in pts {
        x1 = x1.max(x);
        y0 = y0.min(m - s);
        y1 = y1.max(m + s);
    }
    if !y0.is_finite() {
        (y0, y1) = (-1.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", out.display());
    let root = BitMapBackend::new(out, (1024, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(0.0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(axis.description())
        .x_label_formatter(&|x| axis.tick(*x))
        .y_desc("episode reward (mean of last 100)")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, (g, c)) in groups.iter().zip(&curves).enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if g.runs.len() > 1 {
            let band: Vec<(f64, f64)> =
                c.iter().map(|p| (p.0, p.1 + p.2)).chain(c.iter().rev().map(|p| (p.0, p.1 - p.2))).collect();
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled()))).map_err(|e| err(&e))?;
        }
        let label = format!("{} (n={})", g.label, g.runs.len());
        chart
            .draw_series(LineSeries::new(c.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}
