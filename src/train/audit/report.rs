//! `shac audit RUN [RUN ...]`: the evidence a run folder carries, checked.
//!
//! Per run: the checkpoint's and the config's integrity, the provenance record, the metrics rows
//! (in order, no gaps, equal to the checkpoint's), and every audit record (present for every
//! audited epoch, passed, no failure file). Writes `audit_report.md` and `audit.png` into the
//! run folder; the summary fits on one screen.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::plot::plot_audit;
use super::{due, AuditRecord, AUDIT_LOG};
use super::integrity;
use crate::train::metrics::{EpochMetrics, CSV_COLUMNS};
use crate::train::trainer::TrainerState;

/// One integrity check and its outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    /// What was checked.
    pub name: String,
    /// Whether it holds.
    pub ok: bool,
    /// What was found.
    pub detail: String,
}

/// A worst value and the epoch it occurred at.
#[derive(Clone, Debug, Serialize)]
pub struct Worst {
    /// The value.
    pub value: f64,
    /// The epoch.
    pub epoch: usize,
}

/// The audit of one run folder.
#[derive(Clone, Debug, Serialize)]
pub struct RunAudit {
    /// The folder.
    pub run: PathBuf,
    /// Task and variant, when the checkpoint could be read.
    pub task: Option<String>,
    /// The variant.
    pub algo: Option<String>,
    /// Epochs in `metrics.csv`.
    pub epochs: usize,
    /// Audit records.
    pub audits: usize,
    /// The worst actor |adjoint − dual| / magnitude.
    pub worst_rel_err_dual: Option<Worst>,
    /// The worst actor |adjoint − fd| / magnitude.
    pub worst_rel_err_fd: Option<Worst>,
    /// The worst critic |adjoint − dual| / magnitude.
    pub worst_critic_rel_err_dual: Option<Worst>,
    /// The tolerance of the adjoint-against-dual checks.
    pub tolerance: Option<f64>,
    /// Epochs whose audit failed.
    pub failures: Vec<usize>,
    /// Epochs whose actor check passed beyond the exact tolerance, within the window's rounding
    /// floor (`train::audit::rounding_floor`).
    pub within_floor: Vec<usize>,
    /// The integrity checks.
    pub checks: Vec<Check>,
    /// Every check holds and every audit passed.
    pub passed: bool,
}

fn check(name: &str, outcome: Result<String, String>) -> Check {
    match outcome {
        Ok(detail) => Check { name: name.into(), ok: true, detail },
        Err(detail) => Check { name: name.into(), ok: false, detail },
    }
}

/// The epochs of `metrics.csv` and its rows as [`EpochMetrics::csv_row`] writes them.
fn metrics_rows(dir: &Path) -> Result<Vec<(usize, String)>, String> {
    let path = dir.join("metrics.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header = CSV_COLUMNS.join(",");
    if lines.next() != Some(header.as_str()) {
        return Err(format!("{}: the header is not {header}", path.display()));
    }
    lines
        .enumerate()
        .map(|(k, l)| {
            let epoch = l.split(',').next().and_then(|e| e.parse().ok()).ok_or_else(|| format!("{}:{}: no epoch", path.display(), k + 2))?;
            Ok((epoch, l.to_string()))
        })
        .collect()
}

/// Rows 0, 1, 2, … in order; the first `saved` equal to the checkpoint's metrics (wall time
/// aside, which the file rounds).
fn check_metrics(rows: &[(usize, String)], saved: Option<&[EpochMetrics]>) -> Result<String, String> {
    if let Some(k) = rows.iter().enumerate().position(|(k, (e, _))| *e != k) {
        return Err(format!("row {} holds epoch {} (expected {k}): rows out of order or missing", k + 1, rows[k].0));
    }
    let Some(saved) = saved else { return Ok(format!("{} rows, epochs 0–{} in order", rows.len(), rows.len().saturating_sub(1))) };
    if rows.len() < saved.len() {
        return Err(format!("{} rows, but the checkpoint holds {} epochs", rows.len(), saved.len()));
    }
    let strip = |row: &str| row.split(',').enumerate().filter(|(i, _)| *i != 2).map(|(_, c)| c.to_string()).collect::<Vec<_>>();
    if let Some(m) = saved.iter().zip(rows).find(|(m, (_, row))| strip(&m.csv_row()) != strip(row)) {
        return Err(format!("epoch {}: metrics.csv differs from the checkpoint's record", m.0.epoch));
    }
    Ok(format!("{} rows, epochs 0–{} in order, equal to the checkpoint's {}", rows.len(), rows.len().saturating_sub(1), saved.len()))
}

fn read_records(dir: &Path) -> Result<Vec<AuditRecord>, String> {
    let path = dir.join(AUDIT_LOG);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    text.lines().enumerate().map(|(k, l)| serde_json::from_str(l).map_err(|e| format!("{}:{}: {e}", path.display(), k + 1))).collect()
}

/// The audit records against the epochs that were due (`every`, `epochs` of the config, `done`
/// rows) and the metrics' audit columns.
fn check_records(records: &[AuditRecord], every: usize, epochs: usize, rows: &[(usize, String)]) -> Result<String, String> {
    let expected: Vec<usize> = (0..rows.len()).filter(|&e| due(e, epochs, every)).collect();
    let found: Vec<usize> = records.iter().map(|r| r.epoch).collect();
    // A run stopped by a failed audit logs that audit for an epoch without a metrics row.
    let complete = found.len() >= expected.len() && found[..expected.len()] == expected[..];
    if !complete || found.len() > expected.len() + 1 {
        return Err(format!("audits at epochs {found:?}, expected {expected:?} (audit_every = {every})"));
    }
    let csv_col = |row: &str, name: &str| {
        let c = CSV_COLUMNS.iter().position(|h| *h == name).expect("a known column");
        row.split(',').nth(c).unwrap_or("").to_string()
    };
    for r in records.iter().filter(|r| r.epoch < rows.len()) {
        let row = &rows[r.epoch].1;
        if csv_col(row, "audit_rel_err_dual") != format!("{:e}", r.rel_err_dual) || csv_col(row, "audit_rel_err_fd") != format!("{:e}", r.rel_err_fd) {
            return Err(format!("epoch {}: metrics.csv's audit columns differ from audit.jsonl", r.epoch));
        }
    }
    Ok(format!("{} records for the {} audited epochs", records.len(), expected.len()))
}

fn worst(records: &[AuditRecord], key: fn(&AuditRecord) -> f64) -> Option<Worst> {
    records.iter().map(|r| Worst { value: key(r), epoch: r.epoch }).max_by(|a, b| a.value.total_cmp(&b.value))
}

/// Audits the run folder `dir` (module doc), writing `audit_report.md` and `audit.png` into it.
pub fn audit_run(dir: &Path) -> RunAudit {
    let mut checks = Vec::new();
    let state: Option<TrainerState> = match integrity::checkpoint(dir) {
        Ok((s, detail)) => {
            checks.push(check("checkpoint", Ok(detail)));
            Some(s)
        }
        Err(e) => {
            checks.push(check("checkpoint", Err(e)));
            None
        }
    };
    checks.push(check("config", integrity::config(dir, state.as_ref().map(|s| &s.learner.config))));
    checks.push(check("provenance", integrity::provenance(dir)));
    let rows = metrics_rows(dir);
    checks.push(check("metrics", rows.as_ref().map_err(Clone::clone).and_then(|r| check_metrics(r, state.as_ref().map(|s| &s.metrics[..])))));
    let rows = rows.unwrap_or_default();
    let records = read_records(dir);
    let recs = records.clone().unwrap_or_default();
    let audits = match (&records, &state) {
        (Err(e), _) => Err(e.clone()),
        (Ok(r), Some(s)) => check_records(r, s.learner.config.audit_every, s.learner.config.epochs, &rows),
        (Ok(_), None) => Err("cannot tell which epochs were due without the checkpoint".into()),
    };
    checks.push(check("audit records", audits));
    let mut failures: Vec<usize> = recs.iter().filter(|r| !r.passed).map(|r| r.epoch).collect();
    let failure_files: Vec<String> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with("audit_failure_")).collect())
        .unwrap_or_default();
    for f in &failure_files {
        if let Some(e) = f.trim_start_matches("audit_failure_").trim_end_matches(".json").parse().ok().filter(|e| !failures.contains(e)) {
            failures.push(e);
        }
    }
    failures.sort_unstable();
    let passed = checks.iter().all(|c| c.ok) && failures.is_empty();
    let audit = RunAudit {
        run: dir.to_path_buf(),
        task: state.as_ref().map(|s| s.learner.config.env.clone()),
        algo: state.as_ref().map(|s| s.learner.config.algo.name().to_string()),
        epochs: rows.len(),
        audits: recs.len(),
        worst_rel_err_dual: worst(&recs, |r| r.rel_err_dual),
        worst_rel_err_fd: worst(&recs, |r| r.rel_err_fd),
        worst_critic_rel_err_dual: worst(&recs, |r| r.critic.check.rel_err_dual),
        tolerance: recs.first().map(|r| r.tolerance),
        within_floor: recs.iter().filter(|r| r.passed && r.rel_err_dual > r.tolerance).map(|r| r.epoch).collect(),
        failures,
        checks,
        passed,
    };
    let mut md = summary(&audit);
    md = format!("# Audit of {}\n\n```\n{md}```\n\n{}", dir.display(), records_table(&recs));
    let written = std::fs::write(dir.join("audit_report.md"), md).map_err(|e| e.to_string());
    let title = format!("gradient audit: {} {}", audit.task.as_deref().unwrap_or("?"), audit.algo.as_deref().unwrap_or("?"));
    let plotted = if recs.is_empty() { Ok(()) } else { plot_audit(&recs, &title, &dir.join("audit.png")) };
    let mut audit = audit;
    if let Err(e) = written.and(plotted) {
        audit.checks.push(Check { name: "report files".into(), ok: false, detail: e });
        audit.passed = false;
    }
    audit
}

fn fmt_worst(w: &Option<Worst>) -> String {
    w.as_ref().map_or("–".into(), |w| format!("{:.2e} (epoch {})", w.value, w.epoch))
}

/// The one-screen summary of a run's audit.
pub fn summary(a: &RunAudit) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}: {} {}, {} epochs", a.run.display(), a.task.as_deref().unwrap_or("?"), a.algo.as_deref().unwrap_or("?"), a.epochs);
    for c in &a.checks {
        let _ = writeln!(s, "  {} {:<14} {}", if c.ok { "ok  " } else { "FAIL" }, c.name, c.detail);
    }
    let tol = a.tolerance.map_or("–".into(), |t| format!("{t:.0e}"));
    let _ = writeln!(s, "  audits: {}   failures: {}", a.audits, if a.failures.is_empty() { "none".into() } else { format!("epochs {:?}", a.failures) });
    let _ = writeln!(s, "  worst rel_err_dual  {}   (tolerance {tol})", fmt_worst(&a.worst_rel_err_dual));
    if !a.within_floor.is_empty() {
        let _ = writeln!(s, "  beyond the tolerance but within the window's rounding floor: epochs {:?}", a.within_floor);
    }
    let _ = writeln!(s, "  worst rel_err_fd    {}   (a measurement)", fmt_worst(&a.worst_rel_err_fd));
    let _ = writeln!(s, "  worst critic rel_err_dual {}", fmt_worst(&a.worst_critic_rel_err_dual));
    let _ = writeln!(s, "  {}", if a.passed { "PASSED" } else { "FAILED" });
    s
}

fn records_table(records: &[AuditRecord]) -> String {
    let mut s = String::from("| epoch | envs | rel_err_dual | rel_err_fd | critic rel_err_dual | passed | seconds |\n|---:|---|---:|---:|---:|---|---:|\n");
    for r in records {
        let _ = writeln!(s, "| {} | {:?} | {:.2e} | {:.2e} | {:.2e} | {} | {:.2} |", r.epoch, r.envs, r.rel_err_dual, r.rel_err_fd, r.critic.check.rel_err_dual, r.passed, r.seconds);
    }
    s
}

/// `shac audit RUN [RUN ...]`: prints each run's summary (or all of them as one JSON array);
/// exit status 0 only when every run passes.
pub fn main(runs: &[PathBuf], json: bool) -> std::process::ExitCode {
    let audits: Vec<RunAudit> = runs.iter().map(|r| audit_run(r)).collect();
    if json {
        match serde_json::to_string_pretty(&audits) {
            Ok(s) => println!("{s}"),
            Err(e) => eprintln!("error: {e}"),
        }
    } else {
        for a in &audits {
            print!("{}", summary(a));
        }
    }
    if audits.iter().all(|a| a.passed) { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
}
