//! The BEAT layout (SPEC 3.3): `<root>/<speaker_id>/<id>_<name>_<type>_<start>_<end>.{bvh,wav}`
//! (plus optional `.txt`, `.TextGrid`, `.json`, `.csv`, `.tokens.npy`), one person per clip.
//! The split comes from `<root>/train_test_split.csv` (columns `id,type`) when present, else
//! a seeded 8:2 split by file.

use super::clip::Split;
use super::source::{
    ClipSource, DatasetKind, PersonFiles, Scan, ScanError, Skipped, has_ext, list_dir, seeded_split,
};
use std::collections::HashMap;
use std::path::Path;

/// Whether a file stem follows `<id>_<name>_<type>_<start>_<end>`.
fn beat_name_ok(stem: &str) -> bool {
    let parts: Vec<&str> = stem.split('_').collect();
    parts.len() == 5
        && parts[0].chars().all(|c| c.is_ascii_digit())
        && parts[2..]
            .iter()
            .all(|p| p.chars().all(|c| c.is_ascii_digit()))
}

/// Reads `train_test_split.csv`: a header with `id` and `type` columns, one row per clip.
fn read_split_file(path: &Path) -> Result<HashMap<String, Split>, ScanError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScanError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |line: u64, message: String| ScanError::SplitFile {
        path: path.to_path_buf(),
        line: line as usize,
        message,
    };
    // Fields trimmed, blank and white-space lines skipped, rows of any length (checked below).
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut rows = reader.records().filter_map(|record| match record {
        Ok(r) if r.iter().all(str::is_empty) => None,
        Ok(r) => {
            let line = r.position().map_or(0, |p| p.line());
            Some(Ok((line, r)))
        }
        Err(e) => {
            let line = e.position().map_or(0, |p| p.line());
            Some(Err(bad(line, format!("not CSV: {e}"))))
        }
    });
    let joined = |r: &csv::StringRecord| r.iter().collect::<Vec<_>>().join(",");
    let (header_line, header) = rows
        .next()
        .ok_or_else(|| bad(1, "empty file; expected a header `id,type`".into()))??;
    let cols: Vec<String> = header.iter().map(str::to_ascii_lowercase).collect();
    let column = |name: &str| {
        cols.iter().position(|c| c == name).ok_or_else(|| {
            bad(
                header_line,
                format!("no `{name}` column in header `{}`", joined(&header)),
            )
        })
    };
    let (id, ty) = (column("id")?, column("type")?);
    let mut out = HashMap::new();
    for row in rows {
        let (line, record) = row?;
        let (Some(name), Some(kind)) = (record.get(id), record.get(ty)) else {
            return Err(bad(
                line,
                format!(
                    "expected at least {} columns, got `{}`",
                    id.max(ty) + 1,
                    joined(&record)
                ),
            ));
        };
        let split = Split::parse(kind).ok_or_else(|| {
            bad(
                line,
                format!("unknown split `{kind}` (expected train, val or test)"),
            )
        })?;
        out.insert(name.to_string(), split);
    }
    Ok(out)
}

/// Scans a BEAT root.
pub fn scan_beat(root: &Path, seed: u64) -> Result<Scan, ScanError> {
    let kind = DatasetKind::Beat;
    if !root.is_dir() {
        return Err(ScanError::NoRoot {
            path: root.to_path_buf(),
            kind: "BEAT",
        });
    }
    let split_path = root.join("train_test_split.csv");
    let split_file = if split_path.is_file() {
        Some(read_split_file(&split_path)?)
    } else {
        None
    };
    let mut scan = Scan::default();
    let mut found = Vec::new();
    let speakers: Vec<_> = list_dir(root)?.into_iter().filter(|p| p.is_dir()).collect();
    for dir in &speakers {
        let actor = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        for bvh in list_dir(dir)?.into_iter().filter(|p| has_ext(p, "bvh")) {
            let stem = bvh
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string();
            if !beat_name_ok(&stem) {
                scan.skipped.push(Skipped {
                    file: bvh,
                    reason: "name does not follow <id>_<name>_<type>_<start>_<end>".into(),
                });
                continue;
            }
            let wav = bvh.with_extension("wav");
            if !wav.is_file() {
                scan.skipped.push(Skipped {
                    file: bvh,
                    reason: format!("no audio: {} is missing", wav.display()),
                });
                continue;
            }
            let tokens = PersonFiles::tokens_next_to(&wav);
            found.push((
                stem,
                PersonFiles {
                    actor: actor.clone(),
                    bvh,
                    wav,
                    tokens,
                },
            ));
        }
        for wav in list_dir(dir)?.into_iter().filter(|p| has_ext(p, "wav")) {
            if !wav.with_extension("bvh").is_file() {
                scan.skipped.push(Skipped {
                    file: wav.clone(),
                    reason: "no motion: the matching .bvh is missing".into(),
                });
            }
        }
    }
    if found.is_empty() && scan.skipped.is_empty() {
        return Err(ScanError::WrongLayout {
            path: root.to_path_buf(),
            kind: "BEAT",
            expected: "speaker folders holding <id>_<name>_<type>_<start>_<end>.bvh and .wav files"
                .into(),
        });
    }
    let names: Vec<String> = found.iter().map(|(n, _)| n.clone()).collect();
    let seeded = seeded_split(&names, seed);
    for ((name, files), fallback) in found.into_iter().zip(seeded) {
        let split = match &split_file {
            Some(map) => match map.get(&name) {
                Some(s) => *s,
                None => {
                    scan.skipped.push(Skipped {
                        file: files.bvh,
                        reason: format!("not listed in {}", split_path.display()),
                    });
                    continue;
                }
            },
            None => fallback,
        };
        scan.clips.push(ClipSource {
            name,
            kind,
            persons: vec![files],
            split,
        });
    }
    Ok(scan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::source::tests::touch;

    #[test]
    fn scans_speakers_pairs_files_and_reports_the_rest() {
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        for n in ["1/1_wayne_0_1_1", "1/1_wayne_0_2_2", "2/2_scott_0_1_1"] {
            touch(&r.join(format!("{n}.bvh")));
            touch(&r.join(format!("{n}.wav")));
        }
        touch(&r.join("2/2_scott_0_3_3.bvh")); // no wav
        touch(&r.join("2/2_scott_0_4_4.wav")); // no bvh
        touch(&r.join("2/notes.bvh")); // bad name
        touch(&r.join("1/1_wayne_0_2_2.tokens.npy"));
        let scan = scan_beat(r, 0).unwrap();
        assert_eq!(scan.clips.len(), 3);
        assert_eq!(scan.skipped.len(), 3, "{:?}", scan.skipped);
        let c = scan
            .clips
            .iter()
            .find(|c| c.name == "1_wayne_0_2_2")
            .unwrap();
        assert!(c.persons[0].tokens.is_some());
        assert_eq!(c.persons[0].actor, "1");
    }

    #[test]
    fn split_file_decides_and_bad_lines_name_the_line() {
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        for n in ["1/1_a_0_1_1", "1/1_a_0_2_2"] {
            touch(&r.join(format!("{n}.bvh")));
            touch(&r.join(format!("{n}.wav")));
        }
        std::fs::write(
            r.join("train_test_split.csv"),
            "id,type\n1_a_0_1_1,test\n1_a_0_2_2,train\n",
        )
        .unwrap();
        let scan = scan_beat(r, 0).unwrap();
        let s: Vec<Split> = scan.clips.iter().map(|c| c.split).collect();
        assert_eq!(s, vec![Split::Test, Split::Train]);
        std::fs::write(
            r.join("train_test_split.csv"),
            "id,type\n1_a_0_1_1,holdout\n",
        )
        .unwrap();
        let err = scan_beat(r, 0).unwrap_err().to_string();
        assert!(err.contains(":2:") && err.contains("holdout"), "{err}");
        // Quoted fields and blank lines are CSV's; a missing column names the header.
        std::fs::write(
            r.join("train_test_split.csv"),
            "id,\"type\"\n\n\"1_a_0_1_1\",test\n1_a_0_2_2,val\n",
        )
        .unwrap();
        let scan = scan_beat(r, 0).unwrap();
        let s: Vec<Split> = scan.clips.iter().map(|c| c.split).collect();
        assert_eq!(s, vec![Split::Test, Split::Val]);
        std::fs::write(
            r.join("train_test_split.csv"),
            "name,kind\n1_a_0_1_1,test\n",
        )
        .unwrap();
        let err = scan_beat(r, 0).unwrap_err().to_string();
        assert!(
            err.contains(":1:") && err.contains("no `id` column"),
            "{err}"
        );
        // White-space lines are skipped and still counted; a short row names its line.
        std::fs::write(r.join("train_test_split.csv"), "id,type\n   \n1_a_0_1_1\n").unwrap();
        let err = scan_beat(r, 0).unwrap_err().to_string();
        assert!(
            err.contains(":3:") && err.contains("expected at least 2 columns"),
            "{err}"
        );
        std::fs::write(r.join("train_test_split.csv"), "\n \n").unwrap();
        let err = scan_beat(r, 0).unwrap_err().to_string();
        assert!(err.contains(":1:") && err.contains("empty file"), "{err}");
    }

    #[test]
    fn wrong_roots_are_clear_errors() {
        let d = tempfile::tempdir().unwrap();
        assert!(
            scan_beat(&d.path().join("nope"), 0)
                .unwrap_err()
                .to_string()
                .contains("does not exist")
        );
        let err = scan_beat(d.path(), 0).unwrap_err().to_string();
        assert!(err.contains("BEAT dataset root"), "{err}");
    }
}
