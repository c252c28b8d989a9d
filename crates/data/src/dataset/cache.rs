//! The prepared-data cache (SPEC 3.3): a folder written by `dyad prepare`.
//!
//! ```text
//! <cache>/cache.json        header: format version, fingerprint, config, clip list, feature
//!                           statistics of the training clips (written last)
//! <cache>/clips/<clip>.bin  per clip: persons x (motion, speech, trajectory) rows, f32 LE
//! <cache>/manifest.csv|.parquet, <cache>/report.txt, optional <cache>/codebook.bin
//! ```
//!
//! Every file is written atomically and the header last, so a folder without `cache.json` is
//! an unfinished prepare, never a cache. [`Cache::open`] refuses a header of another format
//! version, and a fingerprint that does not match the sources and config, with a message to
//! re-run `dyad prepare`.

use super::clip::{ClipData, PersonTrack, Split};
use super::source::DatasetKind;
use super::stats::FeatureStats;
use crate::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_fs::atomic::write_atomic;
use dyad_fs::hash::Fnv1a;
use std::path::{Path, PathBuf};

/// Bump when the clip or header layout, or the meaning of a stored row, changes. 2: the
/// trajectory rows are smoothed causally ([`super::trajectory::causal_smooth`], issue 23).
pub const CACHE_VERSION: u32 = 2;
const MAGIC: &[u8; 8] = b"DYADCLIP";

/// Why a cache cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error("{0} is not a prepared cache (no cache.json); run `dyad prepare <kind> <root> -o {0}`")]
    Missing(PathBuf),
    #[error(
        "{path} was written by cache format {found}, this dyad reads format {expected}; re-run `dyad prepare` for it"
    )]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    #[error(
        "{path} is stale: its sources or preprocessing config changed since it was prepared \
         (fingerprint {found:016x}, now {expected:016x}); re-run `dyad prepare` for it"
    )]
    Stale {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
    #[error("{path}: corrupt cache file: {reason}; re-run `dyad prepare`")]
    Corrupt { path: PathBuf, reason: String },
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
}

fn io<'a>(action: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> CacheError + 'a {
    move |source| CacheError::Io {
        action,
        path: path.to_path_buf(),
        source,
    }
}

/// One clip's entry in the header.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipEntry {
    pub name: String,
    pub kind: DatasetKind,
    pub split: Split,
    pub persons: usize,
    pub frames: usize,
    pub file: String,
}

/// `cache.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CacheHeader {
    pub format_version: u32,
    pub fingerprint: u64,
    pub dyad_version: String,
    /// What was prepared (for messages).
    pub kind: DatasetKind,
    pub root: String,
    /// The preprocessing config as JSON (part of the fingerprint).
    pub config: serde_json::Value,
    pub clips: Vec<ClipEntry>,
    /// Per-feature mean and std of the training clips ([`super::stats`]), for models trained
    /// with `model.standardise`. Absent in caches of a dyad before issue 12: they still open,
    /// and only a standardised training refuses them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stats: Option<FeatureStats>,
    /// For a synthetic set: the generator version it was made by
    /// ([`super::SYNTH_GENERATOR_VERSION`]); absent in caches of other kinds and in caches
    /// prepared before issue 22 (which [`super::prepare::open_verified`] refuses for a
    /// synthetic set).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synth_generator: Option<u32>,
}

/// A fingerprint: [`Fnv1a`] over parts, each followed by a `0xff` separator (stable across platforms and
/// releases, unlike std's hasher).
#[derive(Debug, Clone, Default)]
pub struct Fingerprint(Fnv1a);

impl Fingerprint {
    pub fn add_bytes(&mut self, bytes: &[u8]) -> &mut Self {
        // A separator so that ("ab","c") and ("a","bc") differ.
        self.0 = self.0.update(bytes).update(&[0xff]);
        self
    }

    pub fn add_str(&mut self, s: &str) -> &mut Self {
        self.add_bytes(s.as_bytes())
    }

    /// A source file by path relative to `root`, size and modification time (content is not
    /// read: datasets are tens of GB; touching a file counts as changing it).
    pub fn add_file(&mut self, root: &Path, file: &Path) -> std::io::Result<&mut Self> {
        let meta = std::fs::metadata(file)?;
        let rel = file.strip_prefix(root).unwrap_or(file);
        let mtime = meta
            .modified()?
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        self.add_str(&rel.to_string_lossy());
        self.add_bytes(&meta.len().to_le_bytes());
        self.add_bytes(&mtime.to_le_bytes());
        Ok(self)
    }

    pub fn finish(&self) -> u64 {
        self.0.finish()
    }
}

/// Serialises a clip: magic, version, counts, then each person's three streams.
pub fn encode_clip(clip: &ClipData) -> Vec<u8> {
    let frames = clip.frames();
    let mut out = Vec::with_capacity(
        32 + clip.persons.len() * frames * (MOTION_DIM + SPEECH_DIM + TRAJ_DIM) * 4,
    );
    out.extend_from_slice(MAGIC);
    for v in [
        CACHE_VERSION,
        clip.persons.len() as u32,
        frames as u32,
        MOTION_DIM as u32,
        SPEECH_DIM as u32,
        TRAJ_DIM as u32,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for p in &clip.persons {
        for stream in [&p.motion, &p.speech, &p.trajectory] {
            for v in stream.iter() {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

/// Reads a clip written by [`encode_clip`].
pub fn decode_clip(bytes: &[u8], entry: &ClipEntry, path: &Path) -> Result<ClipData, CacheError> {
    let corrupt = |reason: String| CacheError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < 32 || &bytes[..8] != MAGIC {
        return Err(corrupt("not a dyad clip file".into()));
    }
    let word =
        |i: usize| u32::from_le_bytes(bytes[8 + 4 * i..12 + 4 * i].try_into().expect("4 bytes"));
    let (version, persons, frames) = (word(0), word(1) as usize, word(2) as usize);
    if version != CACHE_VERSION {
        return Err(CacheError::Version {
            path: path.to_path_buf(),
            found: version,
            expected: CACHE_VERSION,
        });
    }
    if (word(3) as usize, word(4) as usize, word(5) as usize) != (MOTION_DIM, SPEECH_DIM, TRAJ_DIM)
    {
        return Err(corrupt("feature widths differ from this build".into()));
    }
    if persons != entry.persons || frames != entry.frames {
        return Err(corrupt(format!(
            "{persons} persons x {frames} frames, header says {} x {}",
            entry.persons, entry.frames
        )));
    }
    let per_person = frames * (MOTION_DIM + SPEECH_DIM + TRAJ_DIM);
    // u64: a header may claim more than usize holds on a 32-bit target; a claim that does
    // not match the bytes is refused before anything is allocated for it.
    let expected = (persons as u64)
        .checked_mul(per_person as u64)
        .and_then(|n| n.checked_mul(4))
        .and_then(|n| n.checked_add(32));
    let Some(expected) = expected.filter(|&n| n == bytes.len() as u64) else {
        let expected = expected.map_or("more than fits in memory".into(), |n| n.to_string());
        return Err(corrupt(format!(
            "{} bytes, expected {expected}",
            bytes.len()
        )));
    };
    debug_assert_eq!(bytes.len() as u64, expected);
    let floats: Vec<f32> = bytes[32..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    let mut tracks = Vec::with_capacity(persons);
    for p in 0..persons {
        let base = p * per_person;
        let (m, s) = (frames * MOTION_DIM, frames * SPEECH_DIM);
        tracks.push(PersonTrack {
            motion: floats[base..base + m].to_vec(),
            speech: floats[base + m..base + m + s].to_vec(),
            trajectory: floats[base + m + s..base + per_person].to_vec(),
        });
    }
    Ok(ClipData {
        name: entry.name.clone(),
        split: entry.split,
        persons: tracks,
    })
}

/// Writes one clip file atomically; returns its path relative to the cache.
pub fn write_clip(dir: &Path, clip: &ClipData) -> Result<String, CacheError> {
    let rel = format!("clips/{}.bin", clip.name);
    let path = dir.join(&rel);
    write_atomic(&path, &encode_clip(clip)).map_err(io("write", &path))?;
    Ok(rel)
}

/// Writes the header atomically: the last step of a prepare.
pub fn write_header(dir: &Path, header: &CacheHeader) -> Result<(), CacheError> {
    let path = dir.join("cache.json");
    let text = serde_json::to_string_pretty(header).expect("the header serialises");
    write_atomic(&path, text.as_bytes()).map_err(io("write", &path))
}

impl CacheHeader {
    /// Parses `cache.json` (`path` only names it in errors): a header of another format
    /// version is [`CacheError::Version`], anything else that is not a header is corrupt.
    pub fn from_json(text: &str, path: &Path) -> Result<CacheHeader, CacheError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| CacheError::Corrupt {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        let found = value
            .get("format_version")
            .and_then(serde_json::Value::as_u64)
            .unwrap_or(0);
        if found != u64::from(CACHE_VERSION) {
            return Err(CacheError::Version {
                path: path.to_path_buf(),
                found: u32::try_from(found).unwrap_or(u32::MAX),
                expected: CACHE_VERSION,
            });
        }
        serde_json::from_value(value).map_err(|e| CacheError::Corrupt {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }
}

/// An opened cache.
#[derive(Debug, Clone)]
pub struct Cache {
    pub dir: PathBuf,
    pub header: CacheHeader,
}

impl Cache {
    /// Opens a cache; with `expected_fingerprint`, refuses a stale one.
    pub fn open(dir: &Path, expected_fingerprint: Option<u64>) -> Result<Cache, CacheError> {
        let path = dir.join("cache.json");
        if !path.is_file() {
            return Err(CacheError::Missing(dir.to_path_buf()));
        }
        let text = std::fs::read_to_string(&path).map_err(io("read", &path))?;
        let header = CacheHeader::from_json(&text, &path)?;
        if let Some(expected) = expected_fingerprint
            && expected != header.fingerprint
        {
            return Err(CacheError::Stale {
                path: dir.to_path_buf(),
                found: header.fingerprint,
                expected,
            });
        }
        Ok(Cache {
            dir: dir.to_path_buf(),
            header,
        })
    }

    /// Loads every clip (optionally only one split).
    pub fn load_clips(&self, split: Option<Split>) -> Result<Vec<ClipData>, CacheError> {
        self.header
            .clips
            .iter()
            .filter(|e| split.is_none_or(|s| e.split == s))
            .map(|e| {
                let path = self.dir.join(&e.file);
                let bytes = std::fs::read(&path).map_err(io("read", &path))?;
                decode_clip(&bytes, e, &path)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip() -> ClipData {
        let t = |v: f32, f: usize| PersonTrack {
            motion: vec![v; f * MOTION_DIM],
            speech: vec![v + 1.0; f * SPEECH_DIM],
            trajectory: vec![v + 2.0; f * TRAJ_DIM],
        };
        ClipData {
            name: "c1".into(),
            split: Split::Train,
            persons: vec![t(0.5, 7), t(-3.0, 7)],
        }
    }

    fn header(fp: u64, entry: ClipEntry) -> CacheHeader {
        CacheHeader {
            format_version: CACHE_VERSION,
            fingerprint: fp,
            dyad_version: "test".into(),
            kind: DatasetKind::Interact,
            root: "r".into(),
            config: serde_json::json!({}),
            clips: vec![entry],
            stats: None,
            synth_generator: None,
        }
    }

    #[test]
    fn clips_round_trip_and_stale_or_old_caches_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let c = clip();
        let file = write_clip(d.path(), &c).unwrap();
        let entry = ClipEntry {
            name: "c1".into(),
            kind: DatasetKind::Interact,
            split: Split::Train,
            persons: 2,
            frames: 7,
            file,
        };
        assert!(matches!(
            Cache::open(d.path(), None),
            Err(CacheError::Missing(_))
        ));
        write_header(d.path(), &header(42, entry)).unwrap();
        let cache = Cache::open(d.path(), Some(42)).unwrap();
        assert_eq!(cache.load_clips(None).unwrap(), vec![c]);
        assert!(cache.load_clips(Some(Split::Test)).unwrap().is_empty());
        let err = Cache::open(d.path(), Some(43)).unwrap_err().to_string();
        assert!(
            err.contains("stale") && err.contains("re-run `dyad prepare`"),
            "{err}"
        );
        let text = std::fs::read_to_string(d.path().join("cache.json"))
            .unwrap()
            .replace(
                &format!("\"format_version\": {CACHE_VERSION}"),
                "\"format_version\": 1",
            );
        std::fs::write(d.path().join("cache.json"), text).unwrap();
        // A cache of format 1 holds trajectories smoothed the old (centred) way: refused.
        let err = Cache::open(d.path(), None).unwrap_err();
        assert!(
            matches!(err, CacheError::Version { found: 1, .. })
                && err.to_string().contains("re-run `dyad prepare`"),
            "{err}"
        );
    }

    #[test]
    fn truncated_clip_files_are_corrupt_not_panics() {
        let c = clip();
        let bytes = encode_clip(&c);
        let entry = ClipEntry {
            name: "c1".into(),
            kind: DatasetKind::Beat,
            split: Split::Train,
            persons: 2,
            frames: 7,
            file: String::new(),
        };
        for cut in [0, 7, 31, 100, bytes.len() - 1] {
            assert!(decode_clip(&bytes[..cut], &entry, Path::new("x")).is_err());
        }
    }

    #[test]
    fn fingerprints_change_with_files_and_config() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("a.bvh");
        std::fs::write(&f, b"1").unwrap();
        let fp = |cfg: &str| {
            Fingerprint::default()
                .add_str(cfg)
                .add_file(d.path(), &f)
                .unwrap()
                .finish()
        };
        let a = fp("x");
        assert_eq!(a, fp("x"));
        assert_ne!(a, fp("y"));
        std::fs::write(&f, b"12").unwrap();
        assert_ne!(a, fp("x"));
    }
}
