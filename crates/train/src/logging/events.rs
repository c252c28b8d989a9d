//! Reads TensorBoard event files back: the scalars that tensorboard-rs (or TensorFlow) wrote.
//!
//! In: an `events.out.tfevents.*` file or a folder searched recursively for them. Out:
//! [`ScalarEvent`]s sorted by `(tag, step)`, or a typed error naming the file and the byte
//! offset of the bad record.
//!
//! An event file is a sequence of TFRecords ([`super::tfrecord`], both checksums verified),
//! each holding one `Event` protobuf (`event_proto.rs`). Scalars that TF2 writers store
//! as tensors (`Value.tensor`) are not read.

use std::path::{Path, PathBuf};

use super::event_proto::Event;
use super::tfrecord::Records;
use super::{LogError, io_error};

/// One scalar read from an event file.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarEvent {
    /// The scalar's tag, e.g. `"train/loss"`.
    pub tag: String,
    /// The step it was logged at.
    pub step: i64,
    /// Its value, as stored (TensorBoard keeps `f32`).
    pub value: f32,
    /// When it was written, in seconds since the Unix epoch.
    pub wall_time: f64,
}

/// File names TensorBoard reads as event files start with this.
pub const EVENT_FILE_PREFIX: &str = "events.out.tfevents.";

/// Reads every scalar of the event file `path`, or of all event files under the folder `path`
/// (recursively), sorted by `(tag, step)`; entries with equal tag and step keep file order.
pub fn read_scalars(path: &Path) -> Result<Vec<ScalarEvent>, LogError> {
    let files = if path.is_dir() {
        event_files(path)?
    } else {
        vec![path.to_path_buf()]
    };
    let mut scalars = Vec::new();
    for file in files {
        let bytes = std::fs::read(&file).map_err(io_error("read", &file))?;
        for record in Records::new(&bytes, &file) {
            let (offset, data) = record?;
            let event = Event::decode(data).map_err(|source| LogError::Protobuf {
                path: file.clone(),
                offset,
                source,
            })?;
            scalars.extend(event.scalars.into_iter().map(|(tag, value)| ScalarEvent {
                tag,
                step: event.step,
                value,
                wall_time: event.wall_time,
            }));
        }
    }
    scalars.sort_by(|a, b| a.tag.cmp(&b.tag).then(a.step.cmp(&b.step)));
    Ok(scalars)
}

/// The event files under `dir` (recursively), sorted by path; empty if `dir` does not exist.
pub fn event_files(dir: &Path) -> Result<Vec<PathBuf>, LogError> {
    let mut found = Vec::new();
    if dir.exists() {
        collect_event_files(dir, &mut found)?;
    }
    found.sort();
    Ok(found)
}

fn collect_event_files(dir: &Path, found: &mut Vec<PathBuf>) -> Result<(), LogError> {
    for entry in std::fs::read_dir(dir).map_err(io_error("list", dir))? {
        let path = entry.map_err(io_error("list", dir))?.path();
        if path.is_dir() {
            collect_event_files(&path, found)?;
        } else if path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(EVENT_FILE_PREFIX))
        {
            found.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::tfrecord::encode_record;
    use tensorboard_rs::summary_writer::SummaryWriter;

    fn write_with_tensorboard_rs(dir: &Path) -> Vec<(String, i64, f32)> {
        let mut writer = SummaryWriter::new(dir);
        let mut written = Vec::new();
        for step in 0..6usize {
            let loss = 2.0f32 / (step as f32 + 1.0);
            let lr = -1.5e-7f32 * step as f32;
            writer.add_scalar("train/loss", loss, step);
            writer.add_scalar("a/lr", lr, step);
            written.push(("train/loss".to_string(), step as i64, loss));
            written.push(("a/lr".to_string(), step as i64, lr));
        }
        drop(writer); // tensorboard-rs completes the file only when dropped.
        written.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
        written
    }

    #[test]
    fn reads_back_what_tensorboard_rs_wrote() {
        let dir = tempfile::tempdir().unwrap();
        let before = super::super::unix_seconds();
        let written = write_with_tensorboard_rs(dir.path());
        let after = super::super::unix_seconds();
        let read = read_scalars(dir.path()).unwrap();
        let read_triples: Vec<_> = read
            .iter()
            .map(|s| (s.tag.clone(), s.step, s.value))
            .collect();
        assert_eq!(read_triples, written);
        assert!(
            read.iter()
                .all(|s| s.wall_time >= before - 1.0 && s.wall_time <= after + 1.0)
        );
        let file = event_files(dir.path()).unwrap().remove(0);
        assert_eq!(
            read_scalars(&file).unwrap(),
            read,
            "a file path reads the same as its folder"
        );
    }

    fn one_event_file() -> (tempfile::TempDir, PathBuf, Vec<u8>) {
        let dir = tempfile::tempdir().unwrap();
        write_with_tensorboard_rs(dir.path());
        let file = event_files(dir.path()).unwrap().remove(0);
        let bytes = std::fs::read(&file).unwrap();
        (dir, file, bytes)
    }

    #[test]
    fn a_flipped_byte_is_a_checksum_error() {
        let (_dir, file, bytes) = one_event_file();
        let first_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let second = 12 + first_len + 4;
        for (at, part) in [
            (second + 14, "data"),
            (second + 1, "length"),
            (second + 9, "length"),
        ] {
            let mut corrupt = bytes.clone();
            corrupt[at] ^= 0x20;
            std::fs::write(&file, &corrupt).unwrap();
            match read_scalars(&file) {
                Err(LogError::Checksum {
                    offset, part: got, ..
                }) => {
                    assert_eq!((offset, got), (second as u64, part), "byte {at}");
                }
                other => panic!("byte {at}: expected a checksum error, got {other:?}"),
            }
        }
    }

    #[test]
    fn a_truncated_file_is_an_error_naming_it() {
        let (_dir, file, bytes) = one_event_file();
        for cut in [bytes.len() - 1, bytes.len() - 6, 5] {
            std::fs::write(&file, &bytes[..cut]).unwrap();
            let err = read_scalars(&file).unwrap_err();
            assert!(
                matches!(err, LogError::Truncated { .. }),
                "cut at {cut}: {err:?}"
            );
            assert!(
                err.to_string().contains(&file.display().to_string()),
                "{err}"
            );
        }
    }

    #[test]
    fn event_files_are_found_recursively_and_other_files_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let nested = dir.path().join("resume").join("deeper");
        std::fs::create_dir_all(&nested).unwrap();
        let mut record = Vec::new();
        encode_record(b"", &mut record);
        for path in [
            dir.path().join("events.out.tfevents.2.b"),
            nested.join("events.out.tfevents.1.a"),
        ] {
            std::fs::write(path, &record).unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), b"not an event file").unwrap();
        let found = event_files(dir.path()).unwrap();
        assert_eq!(
            found,
            [
                dir.path().join("events.out.tfevents.2.b"),
                nested.join("events.out.tfevents.1.a")
            ]
        );
        assert!(read_scalars(dir.path()).unwrap().is_empty());
        assert!(event_files(&dir.path().join("missing")).unwrap().is_empty());
    }
}
