//! Tests against files that are not part of the repository: the original authors' model files
//! (DiffRL's MJCF assets, the MASS skeleton and muscles of SNU's human), which some comparison
//! tests read when they are present.
//!
//! The folder is `$SHAC_REFERENCE_ASSETS` if set, else `shared/assets` beside the repository
//! (`<workspace>/../shared/assets`). A test that finds its files missing prints that it was
//! skipped and why, straight to the terminal (past the test harness's output capture), and
//! returns without asserting anything; every such test has a twin on files of our own under
//! `fixtures/` or `models/` that always runs.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The environment variable naming the folder of reference files.
pub const REFERENCE_ASSETS_VAR: &str = "SHAC_REFERENCE_ASSETS";

/// The folder `sub` of the reference files, if every one of `files` is in it; otherwise None,
/// after printing `skipped: <test> needs <files> in <folder> (…)` to stderr.
///
/// `manifest_dir` is the calling crate's `env!("CARGO_MANIFEST_DIR")`.
pub fn reference_files(manifest_dir: &str, sub: &str, files: &[&str], test: &str) -> Option<PathBuf> {
    let root = match std::env::var_os(REFERENCE_ASSETS_VAR) {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(manifest_dir).join("../shared/assets"),
    };
    let dir = root.join(sub);
    let missing: Vec<&str> = files.iter().copied().filter(|f| !dir.join(f).is_file()).collect();
    if missing.is_empty() {
        return Some(dir);
    }
    // Written to the stderr handle directly: `eprintln!` would be captured and shown only on
    // failure.
    let _ = writeln!(
        std::io::stderr(),
        "skipped: {test} needs the reference file(s) {} in {} (not part of the repository; set \
         {REFERENCE_ASSETS_VAR} to a folder holding {sub}/)",
        missing.join(", "),
        dir.display(),
    );
    None
}
