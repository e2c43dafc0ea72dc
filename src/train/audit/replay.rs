//! `shac check --replay FILE`: re-runs the failed audit of an `audit_failure_<epoch>.json`
//! alone, with the harness's full report (the per-coordinate drill-down of
//! `shac_oracles::check`), against the recorded training-path gradient. A disagreement beyond
//! the exact tolerance is weighed against the window's rounding floor, as the in-run audit
//! weighs it ([`super::rounding_floor`]).

use std::fmt::Write as _;
use std::path::Path;

use shac_oracles::check::{dot_product_test, DotOptions};

use super::{rounding_floor, within_floor, AuditFailure, F32_FLOOR_FACTOR, F32_GRADIENT_TOL};
use crate::envs::registry::{self, TaskVisitor};
use crate::envs::scene::Scene;
use crate::train::window_check::WindowLoss;

/// What a replay found.
pub struct Replay {
    /// The report, one block per direction and one for the critic.
    pub text: String,
    /// Whether every check passed this time (a reproduced failure is `false`).
    pub passed: bool,
}

/// Reads a failure file.
pub fn load(path: &Path) -> Result<AuditFailure, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: not an audit failure file: {e}", path.display()))
}

struct Rerun<'a> {
    failure: &'a AuditFailure,
    opts: DotOptions,
}

impl TaskVisitor for Rerun<'_> {
    type Output = Replay;
    fn visit<K: Scene + 'static>(self, task: K) -> Replay {
        let f = self.failure;
        let mut text = String::new();
        let mut passed = true;
        let r = &f.record;
        let _ = writeln!(text, "audit of epoch {} ({} {}), environments {:?}, window h = {}", r.epoch, r.task, r.algo, r.envs, f.window.horizon);
        let theta = f.window.actor.params();
        if theta.len() > self.opts.drill_down_limit {
            let _ = writeln!(text, "(θ has {} coordinates, above the drill-down limit {}: summary numbers only)", theta.len(), self.opts.drill_down_limit);
        }
        let loss = WindowLoss { task: &task, window: &f.window };
        let vjp = |_: &[f64], yb: &[f64]| f.gradient.iter().map(|g| g * yb[0]).collect::<Vec<f64>>();
        for (k, u) in f.directions.iter().enumerate() {
            let outcome = dot_product_test(&loss, vjp, theta, u, &[1.0], &self.opts);
            passed &= report(&mut text, &format!("actor direction {k}"), outcome, |dual| rounding_floor(&loss, theta, u, dual));
        }
        let c = &f.critic;
        if !c.gradient.is_empty() {
            let vjp = |_: &[f64], yb: &[f64]| c.gradient.iter().map(|g| g * yb[0]).collect::<Vec<f64>>();
            let outcome = dot_product_test(c, vjp, c.critic.params(), &c.direction, &[1.0], &self.opts);
            let floor = |dual| rounding_floor(c, c.critic.params(), &c.direction, dual);
            passed &= report(&mut text, &format!("critic minibatch ({} rows)", c.targets.len()), outcome, floor);
        }
        if !c.fit_gradient.is_empty() {
            let p = c.precision_check();
            let verdict = if p.passed { "ok   " } else { "FAIL " };
            let _ = writeln!(text, "{verdict}critic minibatch in f32: ‖g₃₂ − g₆₄‖/‖g₆₄‖ = {:.2e} (tolerance {:.1e} + {F32_FLOOR_FACTOR} × f32 rounding floor {:.2e})", p.gap, F32_GRADIENT_TOL, p.floor);
            passed &= p.passed;
        }
        Replay { text, passed }
    }
}

/// Appends one check's outcome; returns whether the adjoint agreed with the dual numbers
/// within the exact tolerance plus the rounding floor that `floor(dual)` measures (only for a
/// disagreement beyond the exact tolerance).
fn report(text: &mut String, what: &str, outcome: Result<shac_oracles::check::DotProductReport, shac_oracles::check::CheckFailure>, floor: impl FnOnce(f64) -> f64) -> bool {
    use shac_oracles::check::FailureKind;
    match outcome {
        Ok(r) => {
            let _ = writeln!(text, "ok    {what}: adjoint {:+.12e}, dual {:+.12e}, fd {:+.12e} ± {:.2e}", r.adjoint, r.dual, r.fd, r.fd_error);
            true
        }
        Err(e) if e.kind == FailureKind::DualVsFiniteDifference => {
            let _ = writeln!(text, "ok    {what} (adjoint = dual; the finite difference parts from both, a measurement)\n{e}");
            true
        }
        Err(e) => {
            let Some(r) = e.report.as_ref().filter(|_| e.kind == FailureKind::AdjointVsDual) else {
                let _ = writeln!(text, "FAIL  {what}\n{e}");
                return false;
            };
            let (gap, floor) = ((r.adjoint - r.dual).abs(), floor(r.dual));
            let within = within_floor(r, floor);
            let verdict = if within { "ok   " } else { "FAIL " };
            let _ = writeln!(
                text,
                "{verdict} {what}: |adjoint − dual| = {gap:.3e} is above the exact tolerance {:.3e} but {} the window's rounding floor {floor:.3e} (how far 1-ulp perturbations of the parameters move the dual numbers)\n{e}",
                r.exact_tol,
                if within { "within" } else { "above" }
            );
            within
        }
    }
}

/// Re-runs the failure file at `path` with the harness's default options.
pub fn replay(path: &Path) -> Result<Replay, String> {
    let failure = load(path)?;
    let cfg = &failure.config;
    registry::build(&cfg.env, &cfg.snu_options(), Rerun { failure: &failure, opts: DotOptions::default() }).map_err(|e| format!("{}: {e}", path.display()))
}

/// `shac check --replay FILE`: prints the replay; exit status 1 when a check fails (the failure
/// is reproduced) or the file cannot be read, 0 when every check passes.
pub fn main(path: &Path) -> std::process::ExitCode {
    match replay(path) {
        Ok(r) => {
            print!("{}", r.text);
            println!("{}", if r.passed { "every check passed" } else { "the failure is reproduced" });
            if r.passed { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
