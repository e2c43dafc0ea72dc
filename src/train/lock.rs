//! The run-folder lock: an exclusive advisory lock (`flock(2)` on Unix, `LockFileEx` on Windows,
//! through the standard library's `File::try_lock`) on `RUN/.shac.lock`, held for as long as a
//! process trains in the folder. The file holds the holder's process id, so that a second trainer
//! can say who holds it. The operating system drops the lock when the holder exits, however it
//! exits (`kill -9` included), so a stale lock file is never in the way.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name in a run folder.
pub const LOCK_FILE: &str = ".shac.lock";

/// Why the lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("run folder {dir} is in use by another shac process (pid {pid}); wait for it to finish or stop it, or use another --out")]
    Held {
        /// The run folder.
        dir: PathBuf,
        /// The holder's pid, as its lock file records it ("unknown" if unreadable).
        pid: String,
    },
    /// The lock file could not be opened or written.
    #[error("cannot lock run folder {dir}: {source}")]
    Io {
        /// The run folder.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// The held lock; dropping it releases the lock.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

impl RunLock {
    /// Takes the lock of the existing folder `dir` without waiting, and records this process's
    /// pid in it.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        let io = |source| LockError::Io { dir: dir.to_path_buf(), source };
        let mut file = OpenOptions::new().read(true).write(true).create(true).truncate(false).open(dir.join(LOCK_FILE)).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut pid = String::new();
                let _ = file.read_to_string(&mut pid);
                let pid = if pid.trim().is_empty() { "unknown".to_string() } else { pid.trim().to_string() };
                return Err(LockError::Held { dir: dir.to_path_buf(), pid });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).and_then(|()| file.seek(SeekFrom::Start(0))).map_err(io)?;
        write!(file, "{}", std::process::id()).and_then(|()| file.sync_all()).map_err(io)?;
        Ok(RunLock { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second lock of a held folder is refused with the holder's pid; once the first is
    /// dropped, the folder can be locked again.
    #[test]
    fn second_lock_is_refused_with_the_holders_pid() {
        let dir = std::env::temp_dir().join(format!("shac-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = RunLock::acquire(&dir).unwrap();
        let err = RunLock::acquire(&dir).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains(&dir.display().to_string()) && msg.contains(&format!("pid {}", std::process::id())), "{msg}");
        drop(first);
        RunLock::acquire(&dir).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
