//! The JSONL training log: one JSON object per line, always written (TensorBoard is optional
//! for reading a run; this file is what scripts and the loss plot read).
//!
//! In: `(step, kind, [(name, value)])` from [`super::ScalarLog`]. Out: lines
//! `{"step":120,"kind":"train","time":1734130000.123,"loss":0.0412,"lr":0.0005}` with the keys
//! in that order (`time`: Unix seconds, millisecond resolution). Non-finite values are written
//! as `null`, since JSON has no NaN or infinity; [`read_jsonl`] returns them as
//! `Value::Null`. Each line goes to the OS in one `write` as it is logged, so a crash of the
//! process loses nothing already logged (a power loss can still lose the OS's cache; `sync`
//! at the end of the run closes that gap).
//!
//! A crash can leave a torn last line: cut short (with or without its newline), or a tail of
//! NUL bytes after a power loss. Readers skip a last line that does not parse; a resumed writer
//! drops it with a warning ([`JsonlWriter::notes`]), or completes a last line that parses but
//! lacks its newline. A line that does not parse with valid lines after it is an error naming
//! the line: that is not what a crash leaves.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use dyad_fs::failpoint;
use serde_json::{Map, Value};

use super::{LogError, io_error, unix_seconds, write_atomic};

/// Keys every line has; value names must differ from them.
pub const RESERVED_KEYS: [&str; 3] = ["step", "kind", "time"];

/// Appends log lines to a JSONL file.
pub struct JsonlWriter {
    path: PathBuf,
    file: File,
    notes: Vec<String>,
}

impl JsonlWriter {
    /// Opens the log at `path`. With `resume_from = None` the file must not exist yet
    /// ([`LogError::AlreadyExists`]). With `Some(step)` an existing file keeps its lines up to
    /// `step` (rewritten atomically if any line goes) and new lines are appended after them.
    pub fn create(path: &Path, resume_from: Option<u64>) -> Result<Self, LogError> {
        let mut notes = Vec::new();
        let file = match resume_from {
            None => OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
                .map_err(|source| {
                    if source.kind() == std::io::ErrorKind::AlreadyExists {
                        LogError::AlreadyExists {
                            path: path.to_path_buf(),
                        }
                    } else {
                        LogError::Io {
                            action: "create",
                            path: path.to_path_buf(),
                            source,
                        }
                    }
                })?,
            Some(step) => {
                if path.exists() {
                    notes.extend(keep_until(path, step)?);
                }
                OpenOptions::new()
                    .append(true)
                    .create(true)
                    .open(path)
                    .map_err(io_error("open", path))?
            }
        };
        Ok(Self {
            path: path.to_path_buf(),
            file,
            notes,
        })
    }

    /// What opening the log for a resume repaired (a torn last line dropped), one sentence
    /// each, for the caller to show as warnings.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// Writes one line (see the module docs), stamped with the current time.
    ///
    /// Failpoints `log.append` (before the line) and `log.mid-append` (half of it written:
    /// the torn line a kill or a full disk leaves) let tests stop it; only then is the line
    /// written in two parts.
    pub fn write(&mut self, step: u64, kind: &str, values: &[(&str, f64)]) -> Result<(), LogError> {
        let line = format_line(step, kind, unix_seconds(), values)?;
        let bytes = line.as_bytes();
        let (file, path) = (&mut self.file, self.path.as_path());
        let mut append = || {
            if !failpoint::enabled() {
                return file.write_all(bytes);
            }
            failpoint::hit("log.append", path)?;
            let half = bytes.len() / 2;
            file.write_all(&bytes[..half])?;
            failpoint::hit("log.mid-append", path)?;
            file.write_all(&bytes[half..])
        };
        append().map_err(io_error("append to", path))
    }

    /// The log's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Syncs the file to disk and closes it.
    pub fn sync(self) -> Result<(), LogError> {
        self.file.sync_all().map_err(io_error("sync", &self.path))
    }
}

/// One log line including its newline; refuses empty, reserved or repeated names.
pub(crate) fn format_line(
    step: u64,
    kind: &str,
    time: f64,
    values: &[(&str, f64)],
) -> Result<String, LogError> {
    if kind.is_empty() {
        return Err(LogError::InvalidName {
            name: String::new(),
            reason: "the kind is empty",
        });
    }
    for (index, (name, _)) in values.iter().enumerate() {
        let reason = if name.is_empty() {
            "a value name is empty"
        } else if RESERVED_KEYS.contains(name) {
            "step, kind and time are the keys of every line"
        } else if values[..index].iter().any(|(earlier, _)| earlier == name) {
            "the name appears twice in one record"
        } else {
            continue;
        };
        return Err(LogError::InvalidName {
            name: (*name).to_string(),
            reason,
        });
    }
    let time = (time * 1000.0).round() / 1000.0;
    let mut line = format!(
        "{{\"step\":{step},\"kind\":{},\"time\":{}",
        json_string(kind),
        json_number(time)
    );
    for (name, value) in values {
        line.push(',');
        line.push_str(&json_string(name));
        line.push(':');
        line.push_str(&json_number(*value));
    }
    line.push_str("}\n");
    Ok(line)
}

fn json_string(text: &str) -> String {
    serde_json::to_string(text).expect("serialising a &str to JSON cannot fail")
}

/// A finite number as serde_json writes it (shortest round-trip form), `null` otherwise.
fn json_number(value: f64) -> String {
    if value.is_finite() {
        serde_json::to_string(&value).expect("serialising a finite f64 to JSON cannot fail")
    } else {
        "null".to_string()
    }
}

/// Reads every line of a JSONL log as a JSON object, skipping blank lines and an unfinished
/// last line (one without newline that does not parse: the trace of a crash).
pub fn read_jsonl(path: &Path) -> Result<Vec<Value>, LogError> {
    let bytes = std::fs::read(path).map_err(io_error("read", path))?;
    let text = String::from_utf8_lossy(&bytes);
    Ok(parse_lines(&text, path)?
        .lines
        .into_iter()
        .map(|line| Value::Object(line.object))
        .collect())
}

struct ParsedLine<'a> {
    number: usize,
    text: &'a str,
    object: Map<String, Value>,
}

struct Parsed<'a> {
    lines: Vec<ParsedLine<'a>>,
    /// Whether rewriting `lines` would change the file (blank lines, a missing last newline).
    untidy: bool,
    /// A torn last line that was skipped: (line number, why it does not parse).
    torn: Option<(usize, String)>,
}

fn parse_lines<'a>(text: &'a str, path: &Path) -> Result<Parsed<'a>, LogError> {
    let mut parsed = Parsed {
        lines: Vec::new(),
        untidy: false,
        torn: None,
    };
    for (index, raw) in text.split_inclusive('\n').enumerate() {
        let terminated = raw.ends_with('\n');
        let line = raw.trim_end_matches(['\n', '\r']);
        parsed.untidy |= !terminated;
        // NUL bytes are what a power loss leaves where the file system had not written yet.
        if line
            .trim_matches(|c: char| c.is_whitespace() || c == '\0')
            .is_empty()
        {
            parsed.untidy = true;
            continue;
        }
        if let Some((number, reason)) = parsed.torn.take() {
            // The unparsable line was not the last one: not what a crash leaves.
            return Err(LogError::Jsonl {
                path: path.to_path_buf(),
                line: number,
                reason,
            });
        }
        let reason = match serde_json::from_str::<Value>(line) {
            Ok(Value::Object(object)) => {
                parsed.lines.push(ParsedLine {
                    number: index + 1,
                    text: line,
                    object,
                });
                continue;
            }
            Ok(_) => "the line is JSON but not an object".to_string(),
            Err(err) => format!("not valid JSON ({err})"),
        };
        parsed.untidy = true;
        parsed.torn = Some((index + 1, reason));
    }
    Ok(parsed)
}

/// Keeps the lines of `path` whose `step` is at most `last_step`, rewriting the file atomically
/// when anything changes; returns a note when a torn last line was dropped.
fn keep_until(path: &Path, last_step: u64) -> Result<Option<String>, LogError> {
    let bytes = std::fs::read(path).map_err(io_error("read", path))?;
    // A torn write can cut a multi-byte character: only the bytes before it count then.
    let text = String::from_utf8_lossy(&bytes);
    let parsed = parse_lines(&text, path)?;
    let note = parsed.torn.as_ref().map(|(line, _)| {
        format!(
            "{}, line {line}: dropped a torn last line (what a killed process leaves); the run resumes from the lines before it",
            path.display()
        )
    });
    let mut changed = parsed.untidy;
    let mut kept = String::with_capacity(text.len());
    for line in &parsed.lines {
        let step = line
            .object
            .get("step")
            .and_then(Value::as_u64)
            .ok_or_else(|| LogError::Jsonl {
                path: path.to_path_buf(),
                line: line.number,
                reason: "the line has no non-negative integer \"step\"".to_string(),
            })?;
        if step <= last_step {
            kept.push_str(line.text);
            kept.push('\n');
        } else {
            changed = true;
        }
    }
    if changed {
        write_atomic(path, kept.as_bytes(), true)?;
    }
    Ok(note)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_have_fixed_key_order_escaping_and_null_for_non_finite() {
        let values = [
            ("loss", 0.5),
            ("lr", 1e-5),
            ("grad", f64::NAN),
            ("q\"x", f64::NEG_INFINITY),
        ];
        let line = format_line(3, "train", 1_700_000_000.123_4, &values).unwrap();
        let expected = "{\"step\":3,\"kind\":\"train\",\"time\":1700000000.123,\"loss\":0.5,\"lr\":0.00001,\"grad\":null,\"q\\\"x\":null}\n";
        assert_eq!(line, expected);
        let parsed: Value = serde_json::from_str(&line).unwrap();
        assert_eq!(parsed["q\"x"], Value::Null);
        assert_eq!(parsed["lr"].as_f64(), Some(1e-5));
    }

    #[test]
    fn bad_names_are_refused() {
        let cases: [(&str, &[(&str, f64)]); 5] = [
            ("", &[("loss", 1.0)]),
            ("train", &[("", 1.0)]),
            ("train", &[("step", 1.0)]),
            ("train", &[("time", 1.0)]),
            ("train", &[("loss", 1.0), ("lr", 2.0), ("loss", 3.0)]),
        ];
        for (kind, values) in cases {
            let err = format_line(1, kind, 0.0, values).unwrap_err();
            assert!(
                matches!(err, LogError::InvalidName { .. }),
                "{kind:?} {values:?}: {err}"
            );
        }
    }

    #[test]
    fn every_line_is_readable_while_the_writer_is_open() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.jsonl");
        let mut writer = JsonlWriter::create(&path, None).unwrap();
        writer.write(1, "train", &[("loss", 0.25)]).unwrap();
        writer.write(2, "valid", &[("loss", 0.5)]).unwrap();
        let lines = read_jsonl(&path).unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(
            (lines[1]["step"].as_u64(), lines[1]["kind"].as_str()),
            (Some(2), Some("valid"))
        );
        assert!(matches!(
            JsonlWriter::create(&path, None),
            Err(LogError::AlreadyExists { .. })
        ));
        writer.sync().unwrap();
    }

    #[test]
    fn resuming_keeps_earlier_lines_verbatim_and_drops_later_ones() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.jsonl");
        let head = "{\"step\":1,\"kind\":\"train\",\"loss\":1e-1}\n\n{\"step\":2,\"kind\":\"valid\",\"loss\":null}\n";
        std::fs::write(
            &path,
            format!("{head}{{\"step\":3,\"kind\":\"train\"}}\n{{\"step\":4,\"ki"),
        )
        .unwrap();
        let mut writer = JsonlWriter::create(&path, Some(2)).unwrap();
        let without_blank = head.replace("\n\n", "\n");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), without_blank);
        writer.write(3, "train", &[("loss", 0.125)]).unwrap();
        let steps: Vec<_> = read_jsonl(&path)
            .unwrap()
            .iter()
            .map(|v| v["step"].as_u64().unwrap())
            .collect();
        assert_eq!(steps, [1, 2, 3]);
        drop(writer);
        // A tidy file with nothing to drop is left as it is, and no temporary file remains.
        let before = std::fs::read_to_string(&path).unwrap();
        JsonlWriter::create(&path, Some(10)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn an_unfinished_last_line_is_skipped_or_completed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.jsonl");
        std::fs::write(&path, "{\"step\":1}\n{\"step\":2,\"lo").unwrap();
        assert_eq!(read_jsonl(&path).unwrap().len(), 1);
        std::fs::write(&path, "{\"step\":1}\n{\"step\":2}").unwrap();
        assert_eq!(read_jsonl(&path).unwrap().len(), 2);
        let mut writer = JsonlWriter::create(&path, Some(5)).unwrap();
        writer.write(3, "train", &[]).unwrap();
        assert_eq!(
            read_jsonl(&path).unwrap().len(),
            3,
            "the resumed writer completed line 2"
        );
    }

    #[test]
    fn a_torn_last_line_is_dropped_with_a_warning_on_resume() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.jsonl");
        let head = "{\"step\":1}\n{\"step\":2}\n{\"step\":3}\n{\"step\":4}\n";
        // Cut with its newline (what the report showed: line 5), cut mid-character, NULs.
        for tail in [
            "{\"step\":5,\"lo\n".as_bytes(),
            b"{\"step\":5,\"k\":\"\xc3",
            b"\0\0\0\0\n\0\0",
            b"{\"step\":5,\"lo\n\0\0\0",
        ] {
            let mut bytes = head.as_bytes().to_vec();
            bytes.extend_from_slice(tail);
            std::fs::write(&path, &bytes).unwrap();
            assert_eq!(read_jsonl(&path).unwrap().len(), 4, "{tail:?}");
            let writer = JsonlWriter::create(&path, Some(4)).unwrap();
            let torn = tail.iter().any(|b| *b != 0 && *b != b'\n');
            assert_eq!(writer.notes().len(), usize::from(torn), "{tail:?}");
            if torn {
                assert!(writer.notes()[0].contains("log.jsonl, line 5: dropped a torn last line"));
            }
            assert_eq!(std::fs::read_to_string(&path).unwrap(), head, "{tail:?}");
        }
    }

    #[test]
    fn a_broken_line_in_the_middle_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.jsonl");
        for bad in ["{\"step\":2,\"lo\n", "[2]\n"] {
            std::fs::write(&path, format!("{{\"step\":1}}\n{bad}{{\"step\":3}}\n")).unwrap();
            for err in [
                read_jsonl(&path).unwrap_err(),
                JsonlWriter::create(&path, Some(1)).err().unwrap(),
            ] {
                assert!(matches!(err, LogError::Jsonl { line: 2, .. }), "{err}");
                assert!(err.to_string().contains("log.jsonl, line 2"), "{err}");
            }
        }
        std::fs::write(&path, "{\"step\":1}\n{\"kind\":\"train\"}\n").unwrap();
        let err = JsonlWriter::create(&path, Some(1)).err().unwrap();
        assert!(
            matches!(err, LogError::Jsonl { line: 2, .. }),
            "a line without step: {err}"
        );
    }
}
