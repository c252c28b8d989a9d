//! Atomic file writes: write a temporary file next to the target, sync it, rename it over the
//! target. A reader sees the old file or the new one, never half of one; a crash leaves at
//! most a stray `.<name>.<pid>.<n>.tmp` file, never a truncated target.
//!
//! [`write_atomic`] syncs the data to disk before the rename (a crash cannot leave an empty
//! file that looks complete); [`write_atomic_with`] with [`WriteOptions::no_sync`] skips that
//! for files that are redrawn often and cost nothing to lose (the loss plot).
//! A failed write (disk
//! full, read-only folder) removes its temporary file and leaves the old target as it was.
//! Failpoints `atomic.write`, `atomic.mid-write`, `atomic.before-rename` (see
//! [`crate::failpoint`]) let tests kill the process or fail the write at each stage.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::failpoint;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// `<dir>/.<name>.<pid>.<n>.tmp`: in the target's directory (so the rename is atomic), unique
/// per call and process.
pub fn temp_path(path: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// How [`write_atomic_with`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    /// Sync the temporary file to disk before the rename (on by default).
    pub sync: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { sync: true }
    }
}

impl WriteOptions {
    /// Atomic against readers and crashes of the process, but not synced to disk: after a
    /// power loss the file may be old or empty. For outputs that are rewritten often.
    pub fn no_sync() -> Self {
        WriteOptions { sync: false }
    }
}

/// Writes `bytes` to `path` atomically and synced to disk, creating the parent folder if
/// needed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, bytes, WriteOptions::default())
}

/// [`write_atomic`] with [`WriteOptions`] (e.g. without the fsync).
pub fn write_atomic_with(path: &Path, bytes: &[u8], options: WriteOptions) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = temp_path(path);
    let result = (|| {
        failpoint::hit("atomic.write", path)?;
        let mut f = std::fs::File::create(&tmp)?;
        let half = bytes.len() / 2;
        f.write_all(&bytes[..half])?;
        if let Err(e) = failpoint::hit("atomic.mid-write", path) {
            // An injected full disk: the write stops half-way, as a real one would.
            let _ = f.sync_all();
            return Err(e);
        }
        f.write_all(&bytes[half..])?;
        if options.sync {
            f.sync_all()?;
        }
        failpoint::hit("atomic.before-rename", path)?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("sub/out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
        write_atomic_with(&p, b"three", WriteOptions::no_sync()).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"three");
        assert_eq!(std::fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.txt");
        write_atomic(&p, b"old").unwrap();
        // A directory in the way of the rename target makes the rename fail.
        let blocked = d.path().join("dir");
        std::fs::create_dir(&blocked).unwrap();
        std::fs::write(blocked.join("x"), b"").unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 2);
    }

    #[test]
    fn an_injected_full_disk_keeps_the_old_file_and_leaves_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.txt");
        write_atomic(&p, b"old").unwrap();
        for spec in [
            "atomic.write:enospc",
            "atomic.mid-write:enospc",
            "atomic.before-rename:erofs",
        ] {
            let err = failpoint::with(spec, || write_atomic(&p, b"new contents")).unwrap_err();
            assert!(err.raw_os_error().is_some(), "{spec}: {err}");
            assert_eq!(std::fs::read(&p).unwrap(), b"old", "{spec}");
            assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1, "{spec}");
        }
    }
}
