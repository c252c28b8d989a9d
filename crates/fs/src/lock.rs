//! One writer per folder: an OS file lock on `<folder>/dyad.lock`.
//!
//! In: a folder (created if missing) and what is taking it (e.g. `dyad train`). Out: a
//! [`FolderLock`] held until it is dropped or the process ends, however it ends: the OS
//! releases the lock of a killed process, so a run killed with SIGKILL can be resumed at once.
//! A second process that asks for the same folder gets [`LockError::Busy`], which names the
//! holder: the lock file holds the holder's pid and command line (rewritten by each holder;
//! the file itself stays, since deleting it would let two processes lock two different files).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside a locked folder.
pub const LOCK_FILE: &str = "dyad.lock";

/// Tries, 50 ms apart, before a held lock is reported as busy.
const BUSY_TRIES: usize = 20;

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "{} is in use by another dyad process ({holder}); wait for it to end or stop it, then run this again",
        path.display()
    )]
    Busy { path: PathBuf, holder: String },
    #[error("cannot lock {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A held folder lock; dropping it releases the lock.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    _file: File,
}

impl FolderLock {
    /// Locks `folder` for `what` (e.g. `dyad train`), or says who holds it.
    pub fn acquire(folder: &Path, what: &str) -> Result<FolderLock, LockError> {
        let path = folder.join(LOCK_FILE);
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(folder).map_err(io)?;
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        // A lock held only by a child being spawned (fork shares the open file until exec
        // closes it) goes within milliseconds: a few tries before calling it busy.
        let mut result = file.try_lock();
        for _ in 0..BUSY_TRIES {
            if !matches!(result, Err(TryLockError::WouldBlock)) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
            result = file.try_lock();
        }
        match result {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = text.trim();
                return Err(LockError::Busy {
                    path: folder.to_path_buf(),
                    holder: if holder.is_empty() {
                        "holder unknown: it has not written its pid yet".into()
                    } else {
                        holder.to_string()
                    },
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let command: Vec<String> = std::env::args().collect();
        let note = format!(
            "pid {}: {what}: {}\n",
            std::process::id(),
            command.join(" ")
        );
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        file.write_all(note.as_bytes()).map_err(io)?;
        Ok(FolderLock { path, _file: file })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_first_and_works_after_release() {
        let d = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(d.path(), "dyad train").unwrap();
        // A second open file description conflicts even inside one process.
        let err = FolderLock::acquire(d.path(), "dyad sweep").unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, LockError::Busy { .. }), "{text}");
        assert!(
            text.contains(&format!("pid {}: dyad train", std::process::id())),
            "{text}"
        );
        drop(first);
        let again = FolderLock::acquire(d.path(), "dyad sweep").unwrap();
        assert!(again.path().is_file());
    }
}
