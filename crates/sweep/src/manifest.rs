//! The sweep manifest: one row per run with its definition and status, kept in the sweep
//! folder as `manifest.json` (what a re-launch reads back) and `manifest.csv` (the same rows
//! for people, spreadsheets and pandas).
//!
//! In: a [`Sweep`] (rows start `pending`), status changes from the runner. Out: the two files,
//! each replaced atomically (written to a temp file in the same folder, synced, renamed), so a
//! crash leaves the previous version or the new one, never half a file.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::SweepError;
use super::spec::{Sweep, SweepRun};

/// Manifest file read back on re-launch.
pub const MANIFEST_JSON: &str = "manifest.json";
/// The same rows as CSV.
pub const MANIFEST_CSV: &str = "manifest.csv";
/// Version of the JSON layout; a manifest of another version is refused with a message.
pub const MANIFEST_FORMAT: u32 = 1;

/// Where a run stands. Written `pending`, `running`, `done`, `failed(<exit code>)` (`failed`
/// without a code: killed by a signal or never started; see the entry's `note`), `skipped`
/// (left out of this launch by `only`, never run).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStatus {
    /// Not started yet.
    Pending,
    /// Started and not finished (after a crash of the sweep: interrupted).
    Running,
    /// Exited with status 0.
    Done,
    /// Exited otherwise; the exit code when there was one.
    Failed(Option<i32>),
    /// Not part of this launch and never run.
    Skipped,
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Pending => f.write_str("pending"),
            Self::Running => f.write_str("running"),
            Self::Done => f.write_str("done"),
            Self::Failed(Some(code)) => write!(f, "failed({code})"),
            Self::Failed(None) => f.write_str("failed"),
            Self::Skipped => f.write_str("skipped"),
        }
    }
}

/// A manifest status that is none of [`RunStatus`]'s forms.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown run status `{0}` (pending|running|done|failed(N)|skipped)")]
pub struct UnknownRunStatus(pub String);

impl FromStr for RunStatus {
    type Err = UnknownRunStatus;
    fn from_str(s: &str) -> Result<Self, UnknownRunStatus> {
        Ok(match s {
            "pending" => Self::Pending,
            "running" => Self::Running,
            "done" => Self::Done,
            "failed" => Self::Failed(None),
            "skipped" => Self::Skipped,
            _ => {
                let code = s.strip_prefix("failed(").and_then(|r| r.strip_suffix(')'));
                match code.and_then(|c| c.parse().ok()) {
                    Some(code) => Self::Failed(Some(code)),
                    None => return Err(UnknownRunStatus(s.to_owned())),
                }
            }
        })
    }
}

impl Serialize for RunStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for RunStatus {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// One run's row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// Position in the expansion; the Slurm array task id.
    pub index: usize,
    /// Run name.
    pub name: String,
    /// Experiment config file.
    pub config: PathBuf,
    /// `--set` overrides in order.
    pub overrides: Vec<String>,
    /// Run folder.
    pub run_dir: PathBuf,
    /// Where the run's stdout and stderr go.
    pub log: PathBuf,
    /// Status.
    pub status: RunStatus,
    /// Wall time of the last attempt, once finished.
    pub seconds: Option<f64>,
    /// Why a run failed without an exit code, or was re-run.
    pub note: Option<String>,
}

impl ManifestEntry {
    /// Whether this row describes `run` (same name, config, overrides and folder), i.e. its
    /// status still applies to it.
    pub fn same_definition(&self, run: &SweepRun) -> bool {
        self.name == run.name
            && self.config == run.config
            && self.overrides == run.overrides
            && self.run_dir == run.run_dir
    }
}

/// The manifest of one sweep folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// Sweep name.
    pub sweep: String,
    /// The sweep file it was expanded from.
    pub sweep_file: PathBuf,
    /// One row per run, in expansion order.
    pub runs: Vec<ManifestEntry>,
}

/// `<sweep dir>/logs/<name>.log`: a run's stdout and stderr, appended on every attempt.
pub fn log_path(sweep_dir: &Path, name: &str) -> PathBuf {
    sweep_dir.join("logs").join(format!("{name}.log"))
}

impl Manifest {
    /// All runs of `sweep`, `pending`.
    pub fn new(sweep: &Sweep) -> Self {
        let runs = sweep
            .runs
            .iter()
            .enumerate()
            .map(|(index, run)| ManifestEntry {
                index,
                name: run.name.clone(),
                config: run.config.clone(),
                overrides: run.overrides.clone(),
                run_dir: run.run_dir.clone(),
                log: log_path(&sweep.dir, &run.name),
                status: RunStatus::Pending,
                seconds: None,
                note: None,
            })
            .collect();
        Self {
            format: MANIFEST_FORMAT,
            sweep: sweep.name.clone(),
            sweep_file: sweep.file.clone(),
            runs,
        }
    }

    /// The manifest in `sweep_dir`, or `None` when there is none yet.
    pub fn read(sweep_dir: &Path) -> Result<Option<Self>, SweepError> {
        let path = sweep_dir.join(MANIFEST_JSON);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(SweepError::Read { path, source }),
        };
        let manifest: Self = serde_json::from_str(&text).map_err(|e| SweepError::Manifest {
            path: path.clone(),
            message: e.to_string(),
            cause: Some(e),
        })?;
        if manifest.format != MANIFEST_FORMAT {
            return Err(SweepError::Manifest {
                path,
                message: format!(
                    "format {} where {MANIFEST_FORMAT} is expected",
                    manifest.format
                ),
                cause: None,
            });
        }
        Ok(Some(manifest))
    }

    /// Writes `manifest.json` and `manifest.csv` into `sweep_dir` (created if needed), each
    /// atomically.
    pub fn write(&self, sweep_dir: &Path) -> Result<(), SweepError> {
        std::fs::create_dir_all(sweep_dir).map_err(|source| SweepError::Write {
            path: sweep_dir.to_owned(),
            source,
        })?;
        let json = serde_json::to_string_pretty(self).expect("a manifest always serializes");
        write_atomic(
            &sweep_dir.join(MANIFEST_JSON),
            format!("{json}\n").as_bytes(),
        )?;
        write_atomic(&sweep_dir.join(MANIFEST_CSV), self.to_csv().as_bytes())
    }

    /// The rows as CSV (RFC 4180 quoting, the `csv` crate's). `overrides` is one field holding
    /// a JSON array, so overrides with commas or quotes stay unambiguous.
    pub fn to_csv(&self) -> String {
        let mut out = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        let header = [
            "index",
            "name",
            "status",
            "seconds",
            "config",
            "overrides",
            "run_dir",
            "log",
            "note",
        ];
        out.write_record(header)
            .expect("writing CSV into memory cannot fail");
        for e in &self.runs {
            let overrides = serde_json::to_string(&e.overrides).expect("strings serialize");
            let fields = [
                e.index.to_string(),
                e.name.clone(),
                e.status.to_string(),
                e.seconds.map(|s| format!("{s:.1}")).unwrap_or_default(),
                e.config.display().to_string(),
                overrides,
                e.run_dir.display().to_string(),
                e.log.display().to_string(),
                e.note.clone().unwrap_or_default(),
            ];
            out.write_record(&fields)
                .expect("writing CSV into memory cannot fail");
        }
        let bytes = out
            .into_inner()
            .expect("flushing CSV into memory cannot fail");
        String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8")
    }

    /// The row named `name`.
    pub fn entry(&self, name: &str) -> Option<&ManifestEntry> {
        self.runs.iter().find(|e| e.name == name)
    }
}

/// Replaces `path` with `bytes`: temp file in the same folder, `sync_all`, rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    dyad_fs::atomic::write_atomic(path, bytes).map_err(|source| SweepError::Write {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(dir: &Path) -> Sweep {
        let run = |name: &str, overrides: &[&str]| SweepRun {
            name: name.into(),
            config: PathBuf::from("/cfg/base.toml"),
            overrides: overrides.iter().map(|s| s.to_string()).collect(),
            run_dir: dir.join(name),
        };
        Sweep {
            name: "abl".into(),
            file: PathBuf::from("sweeps/abl.toml"),
            dir: dir.to_owned(),
            runs: vec![
                run("full", &[]),
                run("odd", &[r#"m.name="a, \"b\"""#, "x=1"]),
            ],
        }
    }

    #[test]
    fn statuses_read_back_as_written() {
        let all = [
            RunStatus::Pending,
            RunStatus::Running,
            RunStatus::Done,
            RunStatus::Failed(Some(3)),
            RunStatus::Failed(Some(-1)),
            RunStatus::Failed(None),
            RunStatus::Skipped,
        ];
        for s in all {
            assert_eq!(s.to_string().parse::<RunStatus>(), Ok(s));
        }
        assert_eq!(RunStatus::Failed(Some(3)).to_string(), "failed(3)");
        for bad in ["Done", "failed()", "failed(x)", "failed(1", ""] {
            assert!(bad.parse::<RunStatus>().is_err(), "{bad}");
        }
    }

    #[test]
    fn write_then_read_gives_the_same_manifest_and_leaves_no_temp_files() {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("abl");
        assert_eq!(Manifest::read(&dir).expect("absent is fine"), None);
        let mut m = Manifest::new(&sweep(&dir));
        assert!(m.runs.iter().all(|e| e.status == RunStatus::Pending));
        assert_eq!(m.runs[1].index, 1);
        assert_eq!(m.runs[1].log, dir.join("logs/odd.log"));
        m.write(&dir).expect("write");
        m.runs[0].status = RunStatus::Done;
        m.runs[0].seconds = Some(12.25);
        m.runs[1].status = RunStatus::Failed(Some(2));
        m.write(&dir).expect("rewrite");
        assert_eq!(Manifest::read(&dir).expect("read"), Some(m.clone()));
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["manifest.csv", "manifest.json"]);
        assert!(m.runs[1].same_definition(&sweep(&dir).runs[1]));
        assert!(!m.runs[1].same_definition(&sweep(&dir).runs[0]));
    }

    #[test]
    fn csv_quotes_fields_that_need_it() {
        // Checked independently: Python's `csv.reader` on the second row gives back the
        // fields, and `json.loads` of its overrides field the two original overrides.
        let dir = Path::new("out/abl");
        let mut m = Manifest::new(&sweep(dir));
        m.runs[0].status = RunStatus::Done;
        m.runs[0].seconds = Some(3.04);
        m.runs[1].note = Some("could not start: no such file".into());
        let expected = concat!(
            "index,name,status,seconds,config,overrides,run_dir,log,note\n",
            "0,full,done,3.0,/cfg/base.toml,[],out/abl/full,out/abl/logs/full.log,\n",
            r#"1,odd,pending,,/cfg/base.toml,"[""m.name=\""a, \\\""b\\\""\"""",""x=1""]","#,
            "out/abl/odd,out/abl/logs/odd.log,could not start: no such file\n",
        );
        assert_eq!(m.to_csv(), expected);
    }

    #[test]
    fn broken_or_foreign_manifests_are_refused_with_the_path() {
        let tmp = tempfile::tempdir().expect("temp dir");
        std::fs::write(tmp.path().join(MANIFEST_JSON), "{ not json").expect("write");
        let err = Manifest::read(tmp.path()).expect_err("broken");
        let json =
            std::error::Error::source(&err).and_then(|e| e.downcast_ref::<serde_json::Error>());
        assert!(
            json.is_some_and(|e| e.is_syntax()),
            "the JSON error is the source: {err:?}"
        );
        let err = err.to_string();
        assert!(
            err.contains("manifest.json") && err.contains("move it away"),
            "{err}"
        );
        let mut m = Manifest::new(&sweep(tmp.path()));
        m.format = 99;
        let text = serde_json::to_string(&m).expect("serializes");
        std::fs::write(tmp.path().join(MANIFEST_JSON), text).expect("write");
        let err = Manifest::read(tmp.path()).expect_err("format").to_string();
        assert!(err.contains("format 99"), "{err}");
    }
}
