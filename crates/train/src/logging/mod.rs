//! Training logs: TensorBoard scalars, a JSONL log and a loss-curve PNG in the run folder.
//!
//! In: the trainer's scalars (`step`, a kind such as `"train"` or `"valid"`, named `f64`
//! values). Out, inside the run folder:
//! - `log.jsonl` ([`JSONL_FILE`]): one JSON object per [`ScalarLog::record`] call,
//!   `{"step":..,"kind":..,"time":<unix seconds>,"<name>":<value>,..}`, written and flushed to
//!   the OS line by line, so a crashed run keeps everything it logged. JSON has no NaN or
//!   infinity: non-finite values are written as `null`.
//! - `tensorboard/` ([`TENSORBOARD_DIR`]): tensorboard-rs event files with one scalar per
//!   value, tagged `"<kind>/<name>"`. TensorBoard stores `f32`; non-finite values (also finite
//!   `f64` beyond the `f32` range) are left out there.
//! - `loss.png` ([`PLOT_FILE`]), drawn with plotters by [`plot_losses`] ([`plot_run`] for a run folder) from [`Series`]
//!   (see [`Series::from_records`] to build them from `log.jsonl`).
//!
//! Resuming at step `k` ([`ScalarLog::create`] with `resume_from = Some(k)`) makes both logs
//! read as if the run had never stopped: lines and events with a step greater than `k` (logged
//! after the checkpoint the run resumes from) are removed, each file rewritten atomically, and
//! new entries are appended. [`read_scalars`] reads the TensorBoard files back (tests
//! and `dyad` checks use it); [`read_jsonl`] reads the JSONL log.
//!
//! Files: `scalar_log.rs` is the facade over the two sinks, `jsonl.rs` and `tensorboard.rs`
//! (tensorboard-rs and its quirks). `events.rs` reads event files back through `tfrecord.rs`
//! (framing, tensorboard-rs's CRC-32C) and `event_proto.rs` (tensorboard-proto's `Event`). `plot.rs` draws the
//! `series.rs` data with plotters, at the ticks of `axis.rs`.

mod axis;
mod event_proto;
mod events;
mod jsonl;
mod plot;
mod scalar_log;
mod series;
mod tensorboard;
mod tfrecord;

use std::path::{Path, PathBuf};

use dyad_fs::atomic::{WriteOptions, write_atomic_with};

pub use events::{ScalarEvent, read_scalars};
pub use jsonl::read_jsonl;
pub use plot::{plot_losses, plot_run, render_svg};
pub use scalar_log::ScalarLog;
pub use series::{PALETTE, Series};

/// File name of the JSONL log inside the run folder.
pub const JSONL_FILE: &str = "log.jsonl";
/// Folder of the TensorBoard event files inside the run folder (point `tensorboard --logdir`
/// at it, or at a folder of run folders).
pub const TENSORBOARD_DIR: &str = "tensorboard";
/// File name of the loss-curve plot inside the run folder.
pub const PLOT_FILE: &str = "loss.png";

/// Everything that can go wrong while writing or reading the logs.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A file-system operation failed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done ("create", "read", "rename to", ...).
        action: &'static str,
        /// The file or folder it was done to.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A TFRecord ends inside a record (a crash or a copy in progress cut the file).
    #[error(
        "{}: the record at byte {offset} is cut off ({detail}); the file is incomplete (was \
         the writer still running or did it crash?)",
        path.display()
    )]
    Truncated {
        /// The event file.
        path: PathBuf,
        /// Byte offset of the record's start.
        offset: u64,
        /// Which part is missing.
        detail: &'static str,
    },
    /// A TFRecord checksum does not match: the file is corrupt.
    #[error(
        "{}: the {part} checksum of the record at byte {offset} does not match; the file is \
         corrupt, restore or delete it",
        path.display()
    )]
    Checksum {
        /// The event file.
        path: PathBuf,
        /// Byte offset of the record's start.
        offset: u64,
        /// `"length"` or `"data"`.
        part: &'static str,
    },
    /// A record passed its checksums but is not a valid `Event` protobuf.
    #[error("{}: the event at byte {offset} is not a valid Event message: {source}", path.display())]
    Protobuf {
        /// The event file.
        path: PathBuf,
        /// Byte offset of the record's start.
        offset: u64,
        /// What the decoder found.
        #[source]
        source: protobuf::ProtobufError,
    },
    /// A line of a JSONL log is not what the log writes.
    #[error("{}, line {line}: {reason}; fix or delete that line", path.display())]
    Jsonl {
        /// The JSONL file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A kind, tag or value name cannot be logged.
    #[error("cannot log under the name {name:?}: {reason}")]
    InvalidName {
        /// The offending name.
        name: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// TensorBoard stores steps as `i64`.
    #[error("step {step} does not fit TensorBoard's signed 64-bit step")]
    StepTooLarge {
        /// The offending step.
        step: u64,
    },
    /// A fresh log would mix with the logs of an earlier run.
    #[error(
        "{} already exists; resume that run (resume_from) or start in an empty run folder",
        path.display()
    )]
    AlreadyExists {
        /// The existing log file.
        path: PathBuf,
    },
    /// tensorboard-rs panicked (it panics on I/O errors); its own message is on stderr.
    #[error(
        "the TensorBoard writer for {} failed ({message}); TensorBoard logging is off for the \
         rest of this run, {JSONL_FILE} is still written",
        dir.display()
    )]
    TensorBoard {
        /// The TensorBoard folder.
        dir: PathBuf,
        /// The panic message.
        message: String,
    },
    /// plotters could not draw the plot (a font or backend error).
    #[error("cannot draw the plot {}: {source}", path.display())]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// plotters' error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The PNG encoder failed.
    #[error("cannot encode the plot {}: {source}", path.display())]
    Png {
        /// The PNG file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: png::EncodingError,
    },
}

/// Shorthand for building [`LogError::Io`] in `map_err`.
pub(crate) fn io_error(
    action: &'static str,
    path: &Path,
) -> impl FnOnce(std::io::Error) -> LogError {
    let path = path.to_path_buf();
    move |source| LogError::Io {
        action,
        path,
        source,
    }
}

/// Replaces `path` with `bytes` through [`dyad_fs::atomic`]: readers see the old or the new
/// file, never a mix. With `sync_to_disk` the data is synced before the rename (the log
/// rewrites of a resume want that; the plot, redrawn after every validation, skips the
/// milliseconds it costs).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8], sync_to_disk: bool) -> Result<(), LogError> {
    let options = if sync_to_disk {
        WriteOptions::default()
    } else {
        WriteOptions::no_sync()
    };
    write_atomic_with(path, bytes, options).map_err(io_error("write", path))
}

/// Seconds since the Unix epoch, as `f64` (the clock TensorBoard's `wall_time` uses too).
pub(crate) fn unix_seconds() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_the_file_whole() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        write_atomic(&path, b"first", true).unwrap();
        write_atomic(&path, b"second", false).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // A directory in the way of the target: the error names the file.
        let blocked = dir.path().join("blocked");
        std::fs::create_dir_all(blocked.join("inside")).unwrap();
        let err = write_atomic(&blocked, b"", true).unwrap_err();
        assert!(err.to_string().contains("blocked"), "{err}");
    }
}
