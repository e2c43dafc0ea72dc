//! `audit.png`: the audit's two relative errors against the epoch on a log scale, with the
//! tolerance of the adjoint-against-dual check.

use std::path::Path;

use plotters::prelude::*;

use super::AuditRecord;
use crate::train::plot::register_font;

/// The smallest relative error drawn: an exact agreement (0) is drawn here.
const FLOOR: f64 = 1e-18;

/// Draws `records` into a 1024×640 PNG at `out`, titled `title`.
pub fn plot_audit(records: &[AuditRecord], title: &str, out: &Path) -> Result<(), String> {
    register_font();
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", out.display());
    let x1 = records.iter().map(|r| r.epoch).max().unwrap_or(1).max(1) as f64;
    let tol = records.first().map_or(1e-9, |r| r.tolerance);
    let ys = records.iter().flat_map(|r| [r.rel_err_dual, r.rel_err_fd, r.critic.check.rel_err_dual]).map(|v| v.max(FLOOR));
    let (y0, y1) = ys.fold((tol, tol), |(a, b), v| (a.min(v), b.max(v)));
    let root = BitMapBackend::new(out, (1024, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x1 * 1.02, (y0 / 3.0..y1 * 3.0).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("relative error (of |J·u| + Σ|∇L·u|)")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    type Series = (&'static str, RGBColor, fn(&AuditRecord) -> f64);
    let series: [Series; 3] = [
        ("actor: adjoint vs dual", BLUE, |r| r.rel_err_dual),
        ("actor: adjoint vs finite difference", RED, |r| r.rel_err_fd),
        ("critic: adjoint vs dual", GREEN, |r| r.critic.check.rel_err_dual),
    ];
    for (label, color, value) in series {
        let pts: Vec<(f64, f64)> = records.iter().map(|r| (r.epoch as f64, value(r).max(FLOOR))).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled()))).map_err(|e| err(&e))?;
    }
    chart
        .draw_series(LineSeries::new([(0.0, tol), (x1 * 1.02, tol)], BLACK.stroke_width(1)))
        .map_err(|e| err(&e))?
        .label("tolerance of adjoint vs dual")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}
