//! [`ScalarLog`], the facade the trainer logs through: one call reaches both the JSONL log and
//! TensorBoard (see the module docs of [`super`] for the files and the resume rules).
//!
//! In: `(step, kind, [(name, value)])` or `(tag, step, value)`. Out: a `log.jsonl` line and
//! TensorBoard scalars in the run folder.

use std::path::Path;

use super::jsonl::JsonlWriter;
use super::tensorboard::TensorBoardSink;
use super::{JSONL_FILE, LogError, TENSORBOARD_DIR, events, io_error};

/// The trainer's scalar log: one call writes the JSONL log and TensorBoard.
///
/// One `ScalarLog` per run folder at a time. Call [`ScalarLog::finish`] at the end of the run:
/// it waits until tensorboard-rs has written everything (its `flush` does not wait).
pub struct ScalarLog {
    jsonl: JsonlWriter,
    tensorboard: TensorBoardSink,
}

impl ScalarLog {
    /// Opens the logs of the run in `run_dir` (created if missing).
    ///
    /// `resume_from = None` starts fresh and refuses a run folder that already holds
    /// `log.jsonl` or event files ([`LogError::AlreadyExists`]); nothing is created then.
    /// `resume_from = Some(k)` keeps what the earlier run logged up to step `k`, drops later
    /// steps from both logs and appends from there (see the module docs and
    /// [`TensorBoardSink::open`] for how the event files are kept apart).
    pub fn create(run_dir: &Path, resume_from: Option<u64>) -> Result<Self, LogError> {
        std::fs::create_dir_all(run_dir).map_err(io_error("create the run folder", run_dir))?;
        let jsonl_path = run_dir.join(JSONL_FILE);
        let tensorboard_dir = run_dir.join(TENSORBOARD_DIR);
        if resume_from.is_none() {
            // Check both sinks before creating either, so a refusal leaves nothing behind.
            if jsonl_path.exists() {
                return Err(LogError::AlreadyExists { path: jsonl_path });
            }
            if let Some(path) = events::event_files(&tensorboard_dir)?.into_iter().next() {
                return Err(LogError::AlreadyExists { path });
            }
        }
        let jsonl = JsonlWriter::create(&jsonl_path, resume_from)?;
        let tensorboard = TensorBoardSink::open(&tensorboard_dir, resume_from)?;
        Ok(Self { jsonl, tensorboard })
    }

    /// What opening the logs repaired for a resume (see [`JsonlWriter::notes`]).
    pub fn notes(&self) -> &[String] {
        self.jsonl.notes()
    }

    /// Logs one scalar: a JSONL line `{"step":..,"kind":"scalar","time":..,"<tag>":value}` and
    /// the TensorBoard scalar `tag`.
    pub fn scalar(&mut self, tag: &str, step: u64, value: f64) -> Result<(), LogError> {
        check_step(step)?;
        self.jsonl.write(step, "scalar", &[(tag, value)])?;
        self.tensorboard.scalar(tag, step, value)
    }

    /// Logs named values of one kind at `step`: one JSONL line with all of them, and one
    /// TensorBoard scalar `"<kind>/<name>"` per value. Names must be non-empty, unique in the
    /// call and not `step`, `kind` or `time`.
    pub fn record(
        &mut self,
        step: u64,
        kind: &str,
        values: &[(&str, f64)],
    ) -> Result<(), LogError> {
        check_step(step)?;
        self.jsonl.write(step, kind, values)?;
        for (name, value) in values {
            self.tensorboard
                .scalar(&format!("{kind}/{name}"), step, *value)?;
        }
        Ok(())
    }

    /// Asks tensorboard-rs to flush (it does so in its thread, without waiting). The JSONL log
    /// needs no flush: every line is written to the OS as it is logged.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.tensorboard.flush()
    }

    /// Ends the run's logging: waits until the event file is complete and syncs `log.jsonl`
    /// to disk.
    pub fn finish(self) -> Result<(), LogError> {
        let Self { jsonl, tensorboard } = self;
        let closed = tensorboard.close();
        jsonl.sync()?;
        closed
    }

    /// Path of the JSONL log.
    pub fn jsonl_path(&self) -> &Path {
        self.jsonl.path()
    }

    /// Folder of the TensorBoard event files.
    pub fn tensorboard_dir(&self) -> &Path {
        self.tensorboard.dir()
    }
}

/// TensorBoard keeps steps as `i64`; refuse larger ones before either sink writes.
fn check_step(step: u64) -> Result<(), LogError> {
    if i64::try_from(step).is_err() {
        return Err(LogError::StepTooLarge { step });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logging::{read_jsonl, read_scalars, unix_seconds};

    fn jsonl_steps(log: &Path) -> Vec<(u64, String)> {
        let lines = read_jsonl(&log.join(JSONL_FILE)).unwrap();
        lines
            .iter()
            .map(|v| {
                (
                    v["step"].as_u64().unwrap(),
                    v["kind"].as_str().unwrap().to_string(),
                )
            })
            .collect()
    }

    fn tensorboard_steps(log: &Path, tag: &str) -> Vec<i64> {
        let scalars = read_scalars(&log.join(TENSORBOARD_DIR)).unwrap();
        scalars
            .iter()
            .filter(|s| s.tag == tag)
            .map(|s| s.step)
            .collect()
    }

    #[test]
    fn a_record_reaches_both_logs() {
        let run = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::create(run.path(), None).unwrap();
        log.record(10, "train", &[("loss", 0.125), ("lr", 5e-4)])
            .unwrap();
        log.record(10, "valid", &[("loss", 0.25)]).unwrap();
        log.scalar("perf/steps_per_s", 10, 31.5).unwrap();
        let before_finish = read_jsonl(log.jsonl_path()).unwrap();
        assert_eq!(
            before_finish.len(),
            3,
            "each line is on disk as soon as it is logged"
        );
        log.finish().unwrap();

        let line = &before_finish[0];
        assert_eq!(
            (line["step"].as_u64(), line["kind"].as_str()),
            (Some(10), Some("train"))
        );
        assert_eq!(
            (line["loss"].as_f64(), line["lr"].as_f64()),
            (Some(0.125), Some(5e-4))
        );
        assert!((line["time"].as_f64().unwrap() - unix_seconds()).abs() < 60.0);
        assert_eq!(before_finish[2]["perf/steps_per_s"].as_f64(), Some(31.5));
        let scalars = read_scalars(&run.path().join(TENSORBOARD_DIR)).unwrap();
        let got: Vec<_> = scalars
            .iter()
            .map(|s| (s.tag.as_str(), s.step, s.value))
            .collect();
        let expected = [
            ("perf/steps_per_s", 10, 31.5),
            ("train/loss", 10, 0.125),
            ("train/lr", 10, 5e-4),
            ("valid/loss", 10, 0.25),
        ];
        assert_eq!(got, expected);
    }

    #[test]
    fn non_finite_values_are_null_in_jsonl_and_absent_in_tensorboard() {
        let run = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::create(run.path(), None).unwrap();
        log.record(
            1,
            "train",
            &[
                ("loss", f64::NAN),
                ("grad_norm", f64::INFINITY),
                ("lr", 1e-3),
            ],
        )
        .unwrap();
        log.finish().unwrap();
        let line = &read_jsonl(&run.path().join(JSONL_FILE)).unwrap()[0];
        assert!(line["loss"].is_null() && line["grad_norm"].is_null());
        let tags: Vec<_> = read_scalars(&run.path().join(TENSORBOARD_DIR))
            .unwrap()
            .into_iter()
            .map(|s| s.tag)
            .collect();
        assert_eq!(tags, ["train/lr"]);
    }

    #[test]
    fn resuming_continues_both_logs_as_if_the_run_never_stopped() {
        let run = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::create(run.path(), None).unwrap();
        for step in 1..=10 {
            log.record(step, "train", &[("loss", 1.0 / step as f64)])
                .unwrap();
        }
        log.finish().unwrap(); // the run "crashed" after step 10; its checkpoint is at step 6
        // Resumed within the same second: the new event file must not clobber the old one.
        let mut log = ScalarLog::create(run.path(), Some(6)).unwrap();
        for step in 7..=12 {
            log.record(step, "train", &[("loss", 1.0 / step as f64)])
                .unwrap();
        }
        log.finish().unwrap();
        let expected: Vec<u64> = (1..=12).collect();
        assert_eq!(
            jsonl_steps(run.path())
                .into_iter()
                .map(|s| s.0)
                .collect::<Vec<_>>(),
            expected
        );
        let expected: Vec<i64> = (1..=12).collect();
        assert_eq!(tensorboard_steps(run.path(), "train/loss"), expected);
        assert_eq!(
            events::event_files(&run.path().join(TENSORBOARD_DIR))
                .unwrap()
                .len(),
            2
        );
    }

    #[test]
    fn a_fresh_log_refuses_a_folder_with_logs_and_creates_nothing() {
        let run = tempfile::tempdir().unwrap();
        ScalarLog::create(run.path(), None)
            .unwrap()
            .finish()
            .unwrap();
        assert!(matches!(
            ScalarLog::create(run.path(), None),
            Err(LogError::AlreadyExists { .. })
        ));
        std::fs::remove_file(run.path().join(JSONL_FILE)).unwrap();
        let err = ScalarLog::create(run.path(), None).err().unwrap();
        assert!(
            matches!(&err, LogError::AlreadyExists { path } if path.starts_with(run.path().join(TENSORBOARD_DIR))),
            "{err}"
        );
        assert!(
            !run.path().join(JSONL_FILE).exists(),
            "the refusal created no log.jsonl"
        );
    }

    #[test]
    fn bad_names_and_steps_write_nothing() {
        let run = tempfile::tempdir().unwrap();
        let mut log = ScalarLog::create(run.path(), None).unwrap();
        assert!(matches!(
            log.record(1, "train", &[("loss", 1.0), ("loss", 2.0)]),
            Err(LogError::InvalidName { .. })
        ));
        assert!(matches!(
            log.scalar("time", 1, 1.0),
            Err(LogError::InvalidName { .. })
        ));
        assert!(matches!(
            log.scalar("x", u64::MAX, 1.0),
            Err(LogError::StepTooLarge { .. })
        ));
        log.finish().unwrap();
        assert!(jsonl_steps(run.path()).is_empty());
        assert!(
            read_scalars(&run.path().join(TENSORBOARD_DIR))
                .unwrap()
                .is_empty()
        );
    }
}
