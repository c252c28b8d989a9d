//! The TensorBoard sink: scalars through tensorboard-rs 0.5.9 into `run/tensorboard/`.
//!
//! In: `(tag, step, f64)`. Out: `events.out.tfevents.<unix seconds>.<host>.<pid>.0` files that
//! TensorBoard reads (and [`super::events::read_scalars`] reads back).
//!
//! What tensorboard-rs does and how this wrapper copes (see `shared/BURN_NOTES.md`):
//! - Only `add_scalar(tag, f32, usize)` is used; most other methods panic (`unimplemented!`).
//!   Values are narrowed to `f32`; non-finite ones (and finite `f64` beyond `f32`) are skipped.
//! - It writes in a background thread; `flush` only sends a request. Dropping the writer joins
//!   the thread, so [`TensorBoardSink::close`] (or drop) is what completes the file.
//! - It panics instead of returning errors (folder or file cannot be created, disk full). The
//!   folder is created and probed here first, with typed errors; a later panic is caught and
//!   turned into [`LogError::TensorBoard`] once, after which TensorBoard logging is off and
//!   the JSONL log goes on.
//! - The file name holds only the second, host and pid, and the file is opened with
//!   truncation: two writers opened in the same second by one process on one folder clobber
//!   each other. A resumed run writes into the same folder (so TensorBoard shows one run with
//!   one continuous curve), and `open` first waits, at most about a second, until the clock
//!   has left every second that an existing event file there is stamped with.
//! - On resume, events with a step above the resume step are removed from the earlier files
//!   (each rewritten atomically; a record cut off by a crash at the end is dropped too), so
//!   the old run's steps after its checkpoint do not show up next to the new ones.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use dyad_fs::failpoint;
use tensorboard_rs::summary_writer::SummaryWriter;

use super::event_proto::Event;
use super::events::{EVENT_FILE_PREFIX, event_files};
use super::tfrecord::{Records, encode_record};
use super::{LogError, io_error, write_atomic};

/// Writes scalars into one TensorBoard folder.
pub struct TensorBoardSink {
    dir: PathBuf,
    /// `None` after tensorboard-rs failed.
    writer: Option<SummaryWriter>,
}

impl TensorBoardSink {
    /// Opens a writer on `dir` (created if missing). With `resume_from = Some(step)` the event
    /// files already there first lose every event past `step`; with `None` they are kept as
    /// they are (a fresh [`super::ScalarLog`] refuses a folder that has any).
    pub fn open(dir: &Path, resume_from: Option<u64>) -> Result<Self, LogError> {
        std::fs::create_dir_all(dir).map_err(io_error("create the TensorBoard folder", dir))?;
        // tensorboard-rs panics if it cannot create its file; find that out with a typed error.
        let probe = dir.join(".write-probe");
        std::fs::write(&probe, b"").map_err(io_error("write into", dir))?;
        std::fs::remove_file(&probe).map_err(io_error("remove", &probe))?;
        if let Some(step) = resume_from {
            for file in event_files(dir)? {
                keep_until(&file, step)?;
            }
        }
        wait_for_unused_second(dir)?;
        let writer =
            catch_unwind(|| SummaryWriter::new(dir)).map_err(|panic| LogError::TensorBoard {
                dir: dir.to_path_buf(),
                message: panic_message(panic.as_ref()),
            })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            writer: Some(writer),
        })
    }

    /// Adds the scalar `tag` at `step`; non-finite values (after narrowing to `f32`) are
    /// skipped. Steps above `usize::MAX` are skipped on 32-bit targets; the caller checks the
    /// `i64` range TensorBoard stores.
    ///
    /// Failpoint `log.tensorboard-append` (path: the folder joined with the tag, so that
    /// `log.tensorboard-append@train/lr:3` is the third `train/lr`) stops it before the scalar is
    /// handed to the writer thread: an abort there is a kill with events in flight, an
    /// injected error is [`LogError::Io`] (a real full disk is a tensorboard-rs panic,
    /// [`LogError::TensorBoard`]).
    pub fn scalar(&mut self, tag: &str, step: u64, value: f64) -> Result<(), LogError> {
        if failpoint::enabled() {
            failpoint::hit("log.tensorboard-append", &self.dir.join(tag))
                .map_err(io_error("append to", &self.dir))?;
        }
        let narrowed = value as f32;
        let (Some(writer), true, Ok(step)) = (
            self.writer.as_mut(),
            narrowed.is_finite(),
            usize::try_from(step),
        ) else {
            return Ok(());
        };
        let added = catch_unwind(AssertUnwindSafe(|| writer.add_scalar(tag, narrowed, step)));
        added.map_err(|panic| self.fail(panic.as_ref()))
    }

    /// Asks the writer thread to flush; returns without waiting for it.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        let flushed = catch_unwind(AssertUnwindSafe(|| writer.flush()));
        flushed.map_err(|panic| self.fail(panic.as_ref()))
    }

    /// Closes the writer and waits until the event file is complete.
    pub fn close(mut self) -> Result<(), LogError> {
        let Some(writer) = self.writer.take() else {
            return Ok(());
        };
        catch_unwind(AssertUnwindSafe(|| drop(writer))).map_err(|panic| self.fail(panic.as_ref()))
    }

    /// The TensorBoard folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Turns the sink off after a tensorboard-rs panic. The broken writer is forgotten, not
    /// dropped: its `Drop` would panic again on the dead thread's channel.
    fn fail(&mut self, panic: &(dyn std::any::Any + Send)) -> LogError {
        if let Some(writer) = self.writer.take() {
            std::mem::forget(writer);
        }
        LogError::TensorBoard {
            dir: self.dir.clone(),
            message: panic_message(panic),
        }
    }
}

impl Drop for TensorBoardSink {
    fn drop(&mut self) {
        if let Some(writer) = self.writer.take() {
            // Completes the file; a failure here has nowhere to go but stderr, where
            // tensorboard-rs's panic message already is.
            let _ = catch_unwind(AssertUnwindSafe(|| drop(writer)));
        }
    }
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    let text = panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned());
    format!(
        "tensorboard-rs panicked: {}",
        text.unwrap_or_else(|| "no message".to_string())
    )
}

/// Sleeps until the current Unix second is not the stamp of any event file in `dir`, so that
/// the new writer's file name cannot be an existing one.
fn wait_for_unused_second(dir: &Path) -> Result<(), LogError> {
    let files = event_files(dir)?;
    loop {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let stamp = format!("{EVENT_FILE_PREFIX}{:010}.", now.as_secs());
        let taken = files.iter().any(|f| {
            f.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&stamp))
        });
        if !taken {
            return Ok(());
        }
        std::thread::sleep(
            Duration::from_nanos(1_000_000_000 - u64::from(now.subsec_nanos()))
                + Duration::from_millis(1),
        );
    }
}

/// Rewrites the event file `path` without the events whose step is above `last_step` and
/// without a record cut off at the end; leaves it untouched when nothing goes.
fn keep_until(path: &Path, last_step: u64) -> Result<(), LogError> {
    let bytes = std::fs::read(path).map_err(io_error("read", path))?;
    let mut kept = Vec::with_capacity(bytes.len());
    let mut changed = false;
    for record in Records::new(&bytes, path) {
        let (offset, data) = match record {
            Ok(record) => record,
            Err(LogError::Truncated { .. }) => {
                changed = true;
                break;
            }
            Err(err) => return Err(err),
        };
        let event = Event::decode(data).map_err(|source| LogError::Protobuf {
            path: path.to_path_buf(),
            offset,
            source,
        })?;
        if u64::try_from(event.step).is_ok_and(|step| step > last_step) {
            changed = true;
        } else {
            encode_record(data, &mut kept);
        }
    }
    if changed {
        write_atomic(path, &kept, true)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::events::read_scalars;

    fn steps_of(dir: &Path) -> Vec<i64> {
        read_scalars(dir).unwrap().iter().map(|s| s.step).collect()
    }

    #[test]
    fn resume_drops_later_events_and_a_cut_off_tail() {
        let dir = tempfile::tempdir().unwrap();
        let mut sink = TensorBoardSink::open(dir.path(), None).unwrap();
        for step in 1..=6 {
            sink.scalar("train/loss", step, 1.0 / step as f64).unwrap();
        }
        sink.close().unwrap();
        let file = event_files(dir.path()).unwrap().remove(0);
        let mut bytes = std::fs::read(&file).unwrap();
        bytes.truncate(bytes.len() - 3); // the crash cut the record of step 6
        std::fs::write(&file, &bytes).unwrap();

        let mut sink = TensorBoardSink::open(dir.path(), Some(3)).unwrap();
        assert_eq!(
            steps_of(dir.path()),
            [1, 2, 3],
            "the old file was cut at the resume step"
        );
        for step in 4..=5 {
            sink.scalar("train/loss", step, 1.0 / step as f64).unwrap();
        }
        sink.close().unwrap();
        assert_eq!(steps_of(dir.path()), [1, 2, 3, 4, 5]);
        let files = event_files(dir.path()).unwrap();
        assert_eq!(
            files.len(),
            2,
            "the resumed writer did not clobber the first file"
        );
        let first = std::fs::read(&files[0]).unwrap();
        let version = Records::new(&first, &files[0]).next().unwrap().unwrap().1;
        assert_eq!(
            Event::decode(version).unwrap().file_version.as_deref(),
            Some("brain.Event:2")
        );
    }

    #[test]
    fn non_finite_and_f32_overflowing_values_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let mut sink = TensorBoardSink::open(dir.path(), None).unwrap();
        for (step, value) in [(1, f64::NAN), (2, 1e300), (3, f64::INFINITY), (4, 0.5)] {
            sink.scalar("x", step, value).unwrap();
        }
        sink.close().unwrap();
        assert_eq!(steps_of(dir.path()), [4]);
    }

    #[test]
    fn an_unusable_folder_is_a_typed_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("tensorboard");
        std::fs::write(&blocker, b"a file where the folder should be").unwrap();
        let err = TensorBoardSink::open(&blocker, None).err().unwrap();
        assert!(matches!(err, LogError::Io { .. }), "{err}");
        assert!(err.to_string().contains("tensorboard"), "{err}");
    }

    #[test]
    fn a_corrupt_earlier_file_stops_the_resume_with_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let mut sink = TensorBoardSink::open(dir.path(), None).unwrap();
        sink.scalar("x", 1, 1.0).unwrap();
        sink.close().unwrap();
        let file = event_files(dir.path()).unwrap().remove(0);
        let mut bytes = std::fs::read(&file).unwrap();
        let last = bytes.len() - 6;
        bytes[last] ^= 1;
        std::fs::write(&file, &bytes).unwrap();
        let err = TensorBoardSink::open(dir.path(), Some(0)).err().unwrap();
        assert!(matches!(err, LogError::Checksum { .. }), "{err}");
        assert!(
            err.to_string().contains(&file.display().to_string()),
            "{err}"
        );
    }
}
