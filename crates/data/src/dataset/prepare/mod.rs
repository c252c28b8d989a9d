//! `dyad prepare` as a library (SPEC 3.3): a dataset layout in, a versioned cache out.
//!
//! Steps: scan the layout (BEAT, InterAct, or the synthetic set's two subsets) -> fingerprint
//! the sources and this config -> if some person has no `<clip>.tokens.npy`, fit the built-in
//! tokenizer on the training split and save it as `codebook.bin` -> per clip and person:
//! load, resample to 30 fps, retarget onto the 65-joint rig, contacts, trajectory, speech
//! features -> trim each clip's streams to their common length (noted in the report) ->
//! write clip files, the manifest (CSV + Parquet), `report.txt`, and `cache.json` last, with
//! the training clips' per-feature mean and std ([`crate::dataset::stats`]) accumulated as the
//! clips are written. The output folder is locked for the run ([`dyad_fs::lock`], `dyad.lock` in
//! it): a second prepare on it is refused, naming the first.
//!
//! A clip whose files cannot be read is skipped with the reason in the report; nothing is
//! dropped silently. [`open_verified`] re-scans the sources named in a cache's header and
//! refuses a stale cache.

mod person;
mod tokenizer;

use super::cache::{
    CACHE_VERSION, Cache, CacheError, CacheHeader, ClipEntry, Fingerprint, write_clip, write_header,
};
use super::clip::{ClipData, PersonTrack, Split};
use super::manifest::{ManifestError, ManifestRow, write_manifest};
use super::source::{
    ClipSource, DatasetKind, SYNTH_GENERATOR_VERSION, SYNTH_SIDECAR, Scan, ScanError, Skipped,
    synth_generator_of,
};
use super::{scan_beat, scan_interact};
use crate::audio::codebook::Codebook;
use crate::audio::extractor::FeatureConfig;
use crate::audio::kmeans::KMeansConfig;
use crate::dataset::stats::StatsAccumulator;
use crate::skeleton::Skeleton;
use dyad_fs::atomic::write_atomic;
use dyad_fs::lock::FolderLock;
use std::path::{Path, PathBuf};

/// Preprocessing settings; every field has the SPEC default.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrepareConfig {
    /// Motion frame rate of the cache.
    pub fps: f64,
    /// Metres per BVH unit; unset: guessed per file from the rest height (cm for BEAT,
    /// InterAct and Mixamo exports).
    pub scale: Option<f64>,
    /// Trajectory smoothing sigma in frames (SPEC 2).
    pub trajectory_sigma: f64,
    /// Seed of the 8:2 split where a dataset has no split file.
    pub split_seed: u64,
    /// Speech features.
    pub features: FeatureConfig,
    /// The built-in tokenizer, fitted when token files are missing.
    pub tokenizer: KMeansConfig,
}

impl Default for PrepareConfig {
    fn default() -> Self {
        Self {
            fps: 30.0,
            scale: None,
            trajectory_sigma: crate::dataset::trajectory::TRAJECTORY_SIGMA,
            split_seed: 0,
            features: FeatureConfig::default(),
            tokenizer: KMeansConfig::default(),
        }
    }
}

/// Why a prepare run failed as a whole (single bad clips are skipped and reported instead).
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error(transparent)]
    Scan(#[from] ScanError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    #[error("cannot fit the built-in tokenizer: {0}")]
    Tokenizer(String),
    #[error("no usable clips in {root} ({skipped} files skipped; see the reasons above)")]
    Empty { root: PathBuf, skipped: usize },
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the prepare config is invalid: {0}")]
    Config(String),
    /// Another process prepares into the same cache folder.
    #[error(transparent)]
    Lock(#[from] dyad_fs::lock::LockError),
    /// A synthetic set, or a cache of one, from another version of the generator.
    #[error(
        "{what} was made by synthetic generator version {found}; this build's generator is version {SYNTH_GENERATOR_VERSION} (issue 22 strengthened its couplings), so old and new synthetic data are not mixed: re-run `dyad synth -o {root}` and `dyad prepare synth {root}`"
    )]
    SynthGenerator {
        what: String,
        found: String,
        root: PathBuf,
    },
}

/// Refuses a synthetic set at `root` that another generator version made (module docs of
/// [`SYNTH_GENERATOR_VERSION`]); `Ok` for the current one.
pub fn check_synth_generator(root: &Path) -> Result<u32, PrepareError> {
    match synth_generator_of(root) {
        Some(SYNTH_GENERATOR_VERSION) => Ok(SYNTH_GENERATOR_VERSION),
        found => Err(PrepareError::SynthGenerator {
            what: format!("the synthetic set {}", root.display()),
            found: found.map_or_else(
                || format!("unknown (no readable {SYNTH_SIDECAR})"),
                |v| v.to_string(),
            ),
            root: root.to_path_buf(),
        }),
    }
}

/// Progress of a run, for a progress bar.
#[derive(Debug, Clone)]
pub enum Progress {
    /// Fitting the tokenizer on this many files.
    Tokenizer { files: usize },
    /// Starting clip `index` of `total`.
    Clip {
        index: usize,
        total: usize,
        name: String,
    },
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct PrepareSummary {
    pub dir: PathBuf,
    pub clips: Vec<ManifestRow>,
    pub skipped: Vec<Skipped>,
    /// True when the cache was already up to date and nothing was written.
    pub up_to_date: bool,
    pub codebook_fitted: bool,
    pub fingerprint: u64,
}

/// Scans `root` as `kind` (the synthetic set: its `interact/` and `beat/` subsets).
pub fn scan(kind: DatasetKind, root: &Path, seed: u64) -> Result<Scan, ScanError> {
    match kind {
        DatasetKind::Beat => scan_beat(root, seed),
        DatasetKind::Interact => scan_interact(root, seed),
        DatasetKind::Synth => {
            if !root.is_dir() {
                return Err(ScanError::NoRoot {
                    path: root.to_path_buf(),
                    kind: "synthetic",
                });
            }
            let (a, b) = (root.join("interact"), root.join("beat"));
            if !a.is_dir() && !b.is_dir() {
                return Err(ScanError::WrongLayout {
                    path: root.to_path_buf(),
                    kind: "synthetic",
                    expected: "interact/ and beat/ subsets as written by `dyad synth`".into(),
                });
            }
            let mut out = Scan::default();
            for (dir, f) in [(a, scan_interact as fn(&Path, u64) -> _), (b, scan_beat)] {
                if dir.is_dir() {
                    let s = f(&dir, seed)?;
                    out.clips.extend(s.clips);
                    out.skipped.extend(s.skipped);
                }
            }
            Ok(out)
        }
    }
}

/// The fingerprint of a scan and a config: format version, config, and every scanned file's
/// path, size and modification time.
pub fn fingerprint(root: &Path, scan: &Scan, config: &PrepareConfig) -> Result<u64, PrepareError> {
    let mut fp = Fingerprint::default();
    fp.add_bytes(&CACHE_VERSION.to_le_bytes());
    fp.add_str(&serde_json::to_string(config).expect("the config serialises"));
    let mut files: Vec<&Path> = scan
        .clips
        .iter()
        .flat_map(|c| {
            c.persons.iter().flat_map(|p| {
                [
                    Some(p.bvh.as_path()),
                    Some(p.wav.as_path()),
                    p.tokens.as_deref(),
                ]
            })
        })
        .flatten()
        .chain(scan.skipped.iter().map(|s| s.file.as_path()))
        .collect();
    files.sort();
    for f in files {
        fp.add_file(root, f).map_err(|source| PrepareError::Io {
            path: f.to_path_buf(),
            source,
        })?;
    }
    Ok(fp.finish())
}

/// Opens a cache and checks it against its sources: re-scans the root named in its header
/// with its config and refuses the cache when the fingerprint differs.
pub fn open_verified(dir: &Path) -> Result<Cache, PrepareError> {
    let cache = Cache::open(dir, None)?;
    if cache.header.kind == DatasetKind::Synth
        && cache.header.synth_generator != Some(SYNTH_GENERATOR_VERSION)
    {
        return Err(PrepareError::SynthGenerator {
            what: format!("the cache {}", dir.display()),
            found: cache.header.synth_generator.map_or_else(
                || "1 (a cache without a generator version)".into(),
                |v| v.to_string(),
            ),
            root: PathBuf::from(&cache.header.root),
        });
    }
    let config: PrepareConfig =
        serde_json::from_value(cache.header.config.clone()).map_err(|e| {
            PrepareError::Cache(CacheError::Corrupt {
                path: dir.join("cache.json"),
                reason: e.to_string(),
            })
        })?;
    let root = PathBuf::from(&cache.header.root);
    let scan = scan(cache.header.kind, &root, config.split_seed)?;
    let expected = fingerprint(&root, &scan, &config)?;
    Ok(Cache::open(dir, Some(expected))?)
}

fn validate(config: &PrepareConfig) -> Result<(), PrepareError> {
    if !(config.fps.is_finite() && config.fps > 0.0) {
        return Err(PrepareError::Config(format!(
            "fps = {} must be positive",
            config.fps
        )));
    }
    if f64::from(config.features.fps) != config.fps {
        return Err(PrepareError::Config(format!(
            "features.fps = {} must equal fps = {}",
            config.features.fps, config.fps
        )));
    }
    if config.scale.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
        return Err(PrepareError::Config(
            "scale must be a positive number of metres per unit".into(),
        ));
    }
    if config.tokenizer.k < 2 {
        return Err(PrepareError::Config(format!(
            "tokenizer.k = {} must be at least 2",
            config.tokenizer.k
        )));
    }
    Ok(())
}

/// Prepares `root` (a `kind` layout) into `out`. With `force`, rebuilds an up-to-date cache.
pub fn prepare(
    kind: DatasetKind,
    root: &Path,
    out: &Path,
    config: &PrepareConfig,
    force: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<PrepareSummary, PrepareError> {
    validate(config)?;
    let root = std::path::absolute(root).unwrap_or_else(|_| root.to_path_buf());
    let scanned = scan(kind, &root, config.split_seed)?;
    let synth_generator = match kind {
        DatasetKind::Synth => Some(check_synth_generator(&root)?),
        _ => None,
    };
    let fp = fingerprint(&root, &scanned, config)?;
    // One writer per cache folder (an OS lock, gone with the process however it ends): a
    // second prepare would otherwise see no header and write clips under the first one.
    let _lock = FolderLock::acquire(out, "dyad prepare")?;
    // A cache of a dyad before issue 12 has no feature statistics: rebuilt, not up to date.
    if !force
        && let Ok(existing) = Cache::open(out, Some(fp))
        && existing.header.stats.is_some()
    {
        return Ok(PrepareSummary {
            dir: out.to_path_buf(),
            clips: Vec::new(),
            skipped: scanned.skipped,
            up_to_date: true,
            codebook_fitted: false,
            fingerprint: existing.header.fingerprint,
        });
    }
    let Scan {
        clips: sources,
        mut skipped,
    } = scanned;
    drop_header(out)?;
    let codebook = fit_codebook(&sources, config, out, progress)?;

    let rig = Skeleton::mixamo();
    let mut entries = Vec::new();
    let mut rows = Vec::new();
    let mut stats = StatsAccumulator::default();
    let total = sources.len();
    for (index, source) in sources.iter().enumerate() {
        progress(Progress::Clip {
            index,
            total,
            name: source.name.clone(),
        });
        match prepare_clip(source, config, codebook.as_ref(), &rig) {
            Ok((clip, notes)) => {
                let file = write_clip(out, &clip)?;
                stats.add(&clip);
                rows.push(manifest_row(source, &clip, &notes, &root, config.fps));
                entries.push(ClipEntry {
                    name: clip.name.clone(),
                    kind: source.kind,
                    split: clip.split,
                    persons: clip.persons.len(),
                    frames: clip.frames(),
                    file,
                });
            }
            Err(reason) => {
                for p in &source.persons {
                    skipped.push(Skipped {
                        file: p.bvh.clone(),
                        reason: format!("clip {} skipped: {reason}", source.name),
                    });
                }
            }
        }
    }
    if entries.is_empty() {
        return Err(PrepareError::Empty {
            root,
            skipped: skipped.len(),
        });
    }
    write_manifest(out, &rows)?;
    let report = render_report(&root, &rows, &skipped, codebook.is_some());
    let report_path = out.join("report.txt");
    write_atomic(&report_path, report.as_bytes()).map_err(|source| PrepareError::Io {
        path: report_path.clone(),
        source,
    })?;
    write_header(
        out,
        &CacheHeader {
            format_version: CACHE_VERSION,
            fingerprint: fp,
            dyad_version: env!("CARGO_PKG_VERSION").into(),
            kind,
            root: root.display().to_string(),
            config: serde_json::to_value(config).expect("the config serialises"),
            clips: entries,
            // None only when no clip is in the training split (an evaluation-only cache).
            stats: stats.finish().ok(),
            synth_generator,
        },
    )?;
    Ok(PrepareSummary {
        dir: out.to_path_buf(),
        clips: rows,
        skipped,
        up_to_date: false,
        codebook_fitted: codebook.is_some(),
        fingerprint: fp,
    })
}

/// From here on the folder is not a valid cache until the new header is written: drops the
/// old header first (creating the folder if needed), so an interrupted run never leaves an old
/// header over new clips.
fn drop_header(out: &Path) -> Result<(), PrepareError> {
    std::fs::create_dir_all(out).map_err(|source| PrepareError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let header_path = out.join("cache.json");
    if header_path.exists() {
        std::fs::remove_file(&header_path).map_err(|source| PrepareError::Io {
            path: header_path.clone(),
            source,
        })?;
    }
    Ok(())
}

/// When some person has no token file: the built-in tokenizer fitted on the training split's
/// speech of those persons (all speech when the split has none), saved as `codebook.bin`.
fn fit_codebook(
    sources: &[ClipSource],
    config: &PrepareConfig,
    out: &Path,
    progress: &mut dyn FnMut(Progress),
) -> Result<Option<Codebook>, PrepareError> {
    let needs_codebook = sources
        .iter()
        .any(|c| c.persons.iter().any(|p| p.tokens.is_none()));
    if !needs_codebook {
        return Ok(None);
    }
    let train: Vec<PathBuf> = sources
        .iter()
        .filter(|c| c.split == Split::Train)
        .flat_map(|c| {
            c.persons
                .iter()
                .filter(|p| p.tokens.is_none())
                .map(|p| p.wav.clone())
        })
        .collect();
    let files = if train.is_empty() {
        sources
            .iter()
            .flat_map(|c| c.persons.iter().map(|p| p.wav.clone()))
            .collect()
    } else {
        train
    };
    progress(Progress::Tokenizer { files: files.len() });
    let book =
        tokenizer::fit_on_files(&files, &config.tokenizer).map_err(PrepareError::Tokenizer)?;
    book.save(&out.join("codebook.bin"))
        .map_err(|e| PrepareError::Tokenizer(e.to_string()))?;
    Ok(Some(book))
}

/// The manifest's row of a prepared clip (source files relative to `root`).
fn manifest_row(
    source: &ClipSource,
    clip: &ClipData,
    notes: &[String],
    root: &Path,
    fps: f64,
) -> ManifestRow {
    let frames = clip.frames();
    ManifestRow {
        clip: clip.name.clone(),
        kind: source.kind.as_str().into(),
        persons: source
            .persons
            .iter()
            .map(|p| p.actor.as_str())
            .collect::<Vec<_>>()
            .join("+"),
        files: source
            .persons
            .iter()
            .flat_map(|p| [&p.bvh, &p.wav])
            .map(|f| f.strip_prefix(root).unwrap_or(f).display().to_string())
            .collect::<Vec<_>>()
            .join(";"),
        frames: frames as u64,
        seconds: frames as f64 / fps,
        split: clip.split.as_str().into(),
        notes: notes.join("; "),
    }
}

/// One clip: every person's rows, trimmed to the common length.
fn prepare_clip(
    source: &ClipSource,
    config: &PrepareConfig,
    codebook: Option<&Codebook>,
    rig: &Skeleton,
) -> Result<(ClipData, Vec<String>), String> {
    let mut persons = Vec::new();
    let mut notes = Vec::new();
    for p in &source.persons {
        let rows = person::person_rows(p, config, codebook, rig)?;
        notes.extend(rows.notes.iter().map(|n| format!("{}: {n}", p.actor)));
        persons.push(rows);
    }
    let common = persons
        .iter()
        .flat_map(|p| [p.motion_frames, p.speech_frames])
        .min()
        .unwrap_or(0);
    if common == 0 {
        return Err("no frames after aligning motion and audio".into());
    }
    for (p, files) in persons.iter_mut().zip(&source.persons) {
        let (m, s) = (p.motion_frames, p.speech_frames);
        // Frame-centred audio rows run to the last sample, so one row more than motion
        // frames is the normal rounding; only larger differences are worth a note.
        if m.abs_diff(s) > 1 {
            let (longer, by) = if m > s {
                ("motion", m - s)
            } else {
                ("audio", s - m)
            };
            notes.push(format!("{}: {longer} longer by {by} frames", files.actor));
        }
        p.truncate(common);
    }
    if persons
        .iter()
        .any(|p| p.motion_frames.min(p.speech_frames) > common)
    {
        notes.push(format!("trimmed to the common length of {common} frames"));
    }
    let tracks = persons
        .into_iter()
        .map(|p| PersonTrack {
            motion: p.motion,
            speech: p.speech,
            trajectory: p.trajectory,
        })
        .collect();
    Ok((
        ClipData {
            name: source.name.clone(),
            split: source.split,
            persons: tracks,
        },
        notes,
    ))
}

fn render_report(root: &Path, rows: &[ManifestRow], skipped: &[Skipped], codebook: bool) -> String {
    let mut out = format!("dyad prepare report for {}\n\n", root.display());
    let seconds: f64 = rows.iter().map(|r| r.seconds).sum();
    out.push_str(&format!(
        "clips: {} ({:.1} s of motion)\n",
        rows.len(),
        seconds
    ));
    for split in ["train", "val", "test"] {
        let n = rows.iter().filter(|r| r.split == split).count();
        if n > 0 {
            out.push_str(&format!("  {split}: {n}\n"));
        }
    }
    out.push_str(&format!(
        "tokens: {}\n",
        if codebook {
            "built-in MFCC k-means tokenizer (codebook.bin)"
        } else {
            "from .tokens.npy files"
        }
    ));
    let noted: Vec<&ManifestRow> = rows.iter().filter(|r| !r.notes.is_empty()).collect();
    if !noted.is_empty() {
        out.push_str("\nnotes:\n");
        for r in noted {
            out.push_str(&format!("  {}: {}\n", r.clip, r.notes));
        }
    }
    if !skipped.is_empty() {
        out.push_str(&format!("\nskipped ({}):\n", skipped.len()));
        for s in skipped {
            out.push_str(&format!(
                "  {}: {}\n",
                s.file.strip_prefix(root).unwrap_or(&s.file).display(),
                s.reason
            ));
        }
    }
    out
}
