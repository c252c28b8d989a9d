//! What a dataset layout scan finds: clips made of one or two persons' files, and the files
//! it could not use, each with a reason (nothing is dropped silently — SPEC 3.3).

use super::clip::Split;
use std::path::{Path, PathBuf};

/// The version of the synthetic generator (`dyad synth`, crate `dyad-synth`) this build
/// makes and prepares. A synthetic set records it in its sidecar ([`SYNTH_SIDECAR`],
/// `"generator"`; sets from before versions had none: version 1) and a cache prepared from
/// one in its header (`synth_generator`), so that data of an older generator is refused with
/// a clear error instead of being mixed with the current one. Version 2 (issue 22): larger
/// strokes on the speech's onsets (at most one per 0.27 s), the speaker's head and torso
/// bobbing with them, the hands swaying over a phrase, the listener's upper body turning to
/// a new speaker.
pub const SYNTH_GENERATOR_VERSION: u32 = 2;

/// The synthetic set's sidecar file name, in its root.
pub const SYNTH_SIDECAR: &str = "synth_truth.json";

/// The generator version a synthetic set at `root` records in its sidecar: `Some(1)` for a
/// sidecar without one, `None` without a readable sidecar.
pub fn synth_generator_of(root: &Path) -> Option<u32> {
    let text = std::fs::read_to_string(root.join(SYNTH_SIDECAR)).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(
        value
            .get("generator")
            .and_then(serde_json::Value::as_u64)
            .map_or(1, |v| v as u32),
    )
}

/// The dataset layouts `dyad prepare` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum DatasetKind {
    /// BEAT: single person, 120 fps BVH on the 75-joint rig, 16 kHz WAV.
    Beat,
    /// InterAct / InterAct++: two persons per conversation, 30 fps.
    #[cfg_attr(feature = "clap", value(alias = "interact++"))]
    Interact,
    /// The synthetic set of `dyad synth`: an `interact/` and a `beat/` subset.
    #[cfg_attr(feature = "clap", value(alias = "synthetic"))]
    Synth,
}

impl DatasetKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DatasetKind::Beat => "beat",
            DatasetKind::Interact => "interact",
            DatasetKind::Synth => "synth",
        }
    }
}

impl std::str::FromStr for DatasetKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "beat" => Ok(DatasetKind::Beat),
            "interact" | "interact++" => Ok(DatasetKind::Interact),
            "synth" | "synthetic" => Ok(DatasetKind::Synth),
            _ => Err(format!(
                "unknown dataset kind `{s}` (expected beat, interact or synth)"
            )),
        }
    }
}

/// One person's files in a clip.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonFiles {
    /// Speaker or actor id from the file name.
    pub actor: String,
    pub bvh: PathBuf,
    pub wav: PathBuf,
    /// Precomputed 50 Hz semantic tokens (`<clip>.tokens.npy`), when present.
    pub tokens: Option<PathBuf>,
}

impl PersonFiles {
    /// The sibling `<stem>.tokens.npy` of a WAV file, if it exists.
    pub fn tokens_next_to(wav: &Path) -> Option<PathBuf> {
        let stem = wav.file_stem()?.to_str()?;
        let p = wav.with_file_name(format!("{stem}.tokens.npy"));
        p.is_file().then_some(p)
    }
}

/// A clip to prepare: one person (BEAT) or a conversation of two (InterAct).
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSource {
    pub name: String,
    /// Which layout it came from (for synth: which subset).
    pub kind: DatasetKind,
    pub persons: Vec<PersonFiles>,
    pub split: Split,
}

/// A file the scan could not use, and why.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Skipped {
    pub file: PathBuf,
    pub reason: String,
}

/// The result of scanning a dataset root.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scan {
    pub clips: Vec<ClipSource>,
    pub skipped: Vec<Skipped>,
}

/// Why a dataset root cannot be scanned at all.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    #[error(
        "dataset root {path} does not exist or is not a folder; pass the folder that holds the {kind} data"
    )]
    NoRoot { path: PathBuf, kind: &'static str },
    #[error("{path}: expected {expected}; is this a {kind} dataset root?")]
    WrongLayout {
        path: PathBuf,
        kind: &'static str,
        expected: String,
    },
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    SplitFile {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// Sorted entries of a folder (deterministic order on every file system).
pub(crate) fn list_dir(dir: &Path) -> Result<Vec<PathBuf>, ScanError> {
    let rd = std::fs::read_dir(dir).map_err(|source| ScanError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for e in rd {
        out.push(
            e.map_err(|source| ScanError::Io {
                path: dir.to_path_buf(),
                source,
            })?
            .path(),
        );
    }
    out.sort();
    Ok(out)
}

pub(crate) fn has_ext(p: &Path, ext: &str) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// A seeded 8:2 train/test split of sorted names: the `20%` whose seeded hash is smallest go
/// to test. Independent of the order names are given in.
pub fn seeded_split(names: &[String], seed: u64) -> Vec<Split> {
    let key = |n: &str| {
        // FNV-1a over the name, then the seed derivation over it and the seed: well spread
        // whatever the names look like.
        let h = dyad_fs::hash::fnv1a_64(n.as_bytes());
        dyad_fs::seed::derive(h, 0, seed)
    };
    let mut order: Vec<usize> = (0..names.len()).collect();
    order.sort_by_key(|&i| (key(&names[i]), i));
    let n_test = (names.len() as f64 * 0.2).round() as usize;
    let mut out = vec![Split::Train; names.len()];
    for &i in order.iter().take(n_test) {
        out[i] = Split::Test;
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Creates a one-byte file and its folders (layout scans only look at names).
    pub(crate) fn touch(p: &Path) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"x").unwrap();
    }

    #[test]
    fn seeded_split_is_8_to_2_deterministic_and_order_free() {
        let names: Vec<String> = (0..50).map(|i| format!("clip{i}")).collect();
        let a = seeded_split(&names, 1);
        assert_eq!(a.iter().filter(|s| **s == Split::Test).count(), 10);
        assert_eq!(a, seeded_split(&names, 1));
        assert_ne!(a, seeded_split(&names, 2));
        assert!(
            a[10..].contains(&Split::Test),
            "the test clips are spread over the names"
        );
        let mut rev = names.clone();
        rev.reverse();
        let b = seeded_split(&rev, 1);
        for (i, n) in names.iter().enumerate() {
            let j = rev.iter().position(|r| r == n).unwrap();
            assert_eq!(a[i], b[j]);
        }
    }
}
