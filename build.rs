//! Embeds what provenance records about the build: the git commit and whether the work tree
//! was dirty ("unknown" outside git), the rustc version and the target triple.

use std::process::Command;

fn run(cmd: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(cmd).args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = run("git", &["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    // `--no-optional-locks`: a plain `git status` refreshes the index's stat cache and writes
    // `.git/index`, which this script watches, so the next build would run it again and
    // recompile the crate for nothing.
    let status = ["--no-optional-locks", "status", "--porcelain", "--untracked-files=no"];
    let dirty = match run("git", &status) {
        Some(s) => (!s.is_empty()).to_string(),
        None => "unknown".into(),
    };
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = run(&rustc, &["--version"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=SHAC_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=SHAC_GIT_DIRTY={dirty}");
    println!("cargo:rustc-env=SHAC_RUSTC_VERSION={version}");
    println!("cargo:rustc-env=SHAC_TARGET={}", std::env::var("TARGET").unwrap_or_default());
    // Re-run when the commit, the index or a source file changes (the dirty flag follows edits).
    if let Some(dir) = run("git", &["rev-parse", "--git-dir"]) {
        for f in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={dir}/{f}");
        }
    }
    if let Some(common) = run("git", &["rev-parse", "--git-common-dir"]) {
        println!("cargo:rerun-if-changed={common}/refs/heads");
    }
    for p in ["src", "configs", "models", "Cargo.toml", "build.rs"] {
        println!("cargo:rerun-if-changed={p}");
    }
}
