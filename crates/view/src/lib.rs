//! # dyad-view — one self-contained offline HTML page per two-person motion pair
//!
//! Motion and speech go in as a [`ViewInput`] ([`input`]: built in code, or loaded from a
//! `dyad generate` folder or BVH + WAV files; one pair, or two side by side: e.g. generated
//! and ground truth); one HTML file comes out that plays both persons in 3D with their audio,
//! with no network, no CDN and no build step. Data flow:
//!
//! - motion ([`dyad_data::motion::Motion`] on any skeleton) -> dyad-data's FK
//!   ([`Motion::world_positions`](dyad_data::motion::Motion::world_positions)) -> 1 mm
//!   integers, second time differences, varints, gzip ([`encode`]) -> base64 in the page ->
//!   `DecompressionStream("gzip")` in `web/viewer.js`;
//! - speech (any rate) -> 16 kHz (the feature pipeline's rate) -> IMA ADPCM, 4 bits a sample
//!   ([`adpcm`], why: see there) -> decoded in JS into a WAV blob played by one `<audio>`
//!   element per person, kept in step with the motion clock;
//! - the same 16 kHz speech -> dyad-data's frame-aligned log-mel features -> speaking flags
//!   ([`speech`]); FK toe positions -> foot-contact flags (dyad-data's contact labels);
//! - [`page`] splices the JSON header, the blobs and `web/viewer.js` (embedded with
//!   `include_str!`) into `web/viewer.html`.
//!
//! The page: figures as depth-sorted thick bones on a canvas with its own perspective
//! projection, floor grid, shadows, foot-contact marks, root trajectories, orbit camera (drag,
//! wheel), play/pause, timeline, speed 0.25-2x, per-person mute, the speaking person
//! highlighted; keys: space, arrows (frame step), 1/2 (mute A/B). `window.dyadTest` is a small
//! hook for the browser test (`tools/view_browser_test.sh`).
//!
//! Decoding runs in Web Workers (blob URLs; on this thread where a browser refuses them): the
//! motion first, so the first frame shows before the speech is decoded (`dyadTest.shown`),
//! then the audio (`dyadTest.ready`; play waits for it).
//!
//! Sizes (measured on a 10-minute synthetic pair with both audio tracks, headless Chromium on
//! 2 busy CPU cores): page 15.1 MB (audio 9.6 MB and motion 1.7 MB before base64); first frame
//! 0.5-0.9 s after navigation, audio decoded at 1.0-1.6 s. A 1-minute pair plays with a p95
//! draw time of 2.4 ms per frame.
//!
//! ```no_run
//! use dyad_view::{PairInput, PersonInput, ViewInput, write_view};
//! use dyad_data::{motion::Motion, skeleton::Skeleton};
//! let person = |name: &str| PersonInput {
//!     name: name.into(),
//!     motion: Motion::rest(Skeleton::mixamo(), 30.0, 90).unwrap(),
//!     audio: None,
//! };
//! let input = ViewInput {
//!     title: "rest".into(),
//!     pairs: vec![PairInput { label: "generated".into(), persons: [person("A"), person("B")] }],
//! };
//! let report = write_view(&input, "out/view.html".as_ref())?;
//! for w in &report.warnings { eprintln!("warning: {w}"); }
//! // Or from a `dyad generate` output folder:
//! let loaded = dyad_view::load_folder("out/gen".as_ref(), None, "generated")?;
//! # Ok::<(), dyad_view::ViewError>(())
//! ```

pub mod adpcm;
pub mod encode;
pub mod input;
pub mod page;
pub mod speech;

pub use input::{
    Audio, Loaded, PairInput, PersonInput, ViewInput, load_audio, load_folder, load_motion,
    load_pair_files, pair_names,
};
pub use page::{COLORS, ViewReport, render};

use std::path::{Path, PathBuf};

/// Why a page could not be made; every variant names the file or person.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("cannot read motion {path}: {source}")]
    Import {
        path: PathBuf,
        source: Box<dyad_data::retarget::ImportError>,
    },
    #[error("audio file {path} does not exist; pass an existing WAV file or leave --audio out")]
    MissingAudio { path: PathBuf },
    #[error("cannot read audio {path}: {source}")]
    Audio {
        path: PathBuf,
        source: dyad_data::audio::AudioError,
    },
    #[error("{person}: cannot process its audio: {source}")]
    Resample {
        person: String,
        source: dyad_data::audio::AudioError,
    },
    #[error("{person}: cannot resample its motion: {source}")]
    Motion {
        person: String,
        source: dyad_data::motion::MotionError,
    },
    #[error("a page shows 1 or 2 pairs, got {0}")]
    PairCount(usize),
    #[error("nothing to show: every motion and audio track is empty")]
    Empty,
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{dir}: no pair of <name>.a.bvh and <name>.b.bvh files")]
    NoPairs { dir: PathBuf },
    #[error("{dir}: several pairs ({}); choose one with --pair", found.join(", "))]
    ManyPairs { dir: PathBuf, found: Vec<String> },
    #[error("{dir}: no pair `{name}` (found: {})", found.join(", "))]
    NoSuchPair {
        dir: PathBuf,
        name: String,
        found: Vec<String>,
    },
}

/// Renders `input` and writes the page to `path` atomically. The report's warnings are for
/// the caller to print (one line each).
pub fn write_view(input: &ViewInput, path: &Path) -> Result<ViewReport, ViewError> {
    let (html, report) = render(input)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| ViewError::Io {
            action: "create the folder",
            path: dir.to_path_buf(),
            source,
        })?;
    }
    dyad_fs::atomic::write_atomic(path, html.as_bytes()).map_err(|source| ViewError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })?;
    Ok(report)
}
