//! Atomic file writes: write a temporary file of a unique name beside the target, sync it, check
//! it, then rename it over the target and sync the folder, so that a reader (or a resumed run)
//! never sees a half-written file, and two writers never share a temporary file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A temporary file name beside `path`, unique to this process and call:
/// `.NAME.PID.N.tmp`.
fn temp_name(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Writes `bytes` to `path` atomically. `check` runs on the synced temporary file's bytes as
/// read back, before the rename; if it (or any I/O, mapped by `io`) fails, the temporary file
/// is removed and `path` is left as it was.
pub fn write_atomic_checked<E>(
    path: &Path,
    bytes: &[u8],
    check: impl FnOnce(&[u8]) -> Result<(), E>,
    io: impl Fn(std::io::Error) -> E,
) -> Result<(), E> {
    let tmp = temp_name(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(&io)?;
        f.write_all(bytes).map_err(&io)?;
        f.sync_all().map_err(&io)?;
        drop(f);
        check(&std::fs::read(&tmp).map_err(&io)?)?;
        std::fs::rename(&tmp, path).map_err(&io)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::File::open(dir).and_then(|d| d.sync_all()).map_err(&io)?;
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically, with no check of the written bytes.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_checked(path, bytes, |_| Ok(()), |e| e)
}
