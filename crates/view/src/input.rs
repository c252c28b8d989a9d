//! What a page shows, and how it is read from files.
//!
//! [`ViewInput`] holds one or two [`PairInput`]s (the pair, and optionally a pair to compare
//! with, e.g. ground truth), each of two [`PersonInput`]s: a [`Motion`] on any skeleton and
//! optionally its speech. Callers that already hold motions (`dyad generate`) build it
//! directly; [`load_pair_files`] reads two BVH files of any rig `dyad retarget` knows (through
//! [`import_bvh`], onto the 65-joint rig at 30 fps) plus optional WAV files, and
//! [`load_folder`] reads a `dyad generate` / `dyad eval` output folder
//! (`<name>.a.bvh`, `<name>.b.bvh`, `<name>.a.wav`, `<name>.b.wav`).

use crate::ViewError;
use dyad_data::audio::wav::load_wav;
use dyad_data::motion::Motion;
use dyad_data::retarget::{ImportOptions, import_bvh};
use dyad_data::skeleton::Skeleton;
use std::path::Path;

/// Frame rate files are imported at (SPEC 2).
pub const IMPORT_FPS: f64 = 30.0;

/// Mono speech samples at any rate (the page resamples to 16 kHz).
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    pub samples: Vec<f32>,
    pub sample_rate: u32,
}

/// One person: a name for the legend, the motion, and optionally the speech.
#[derive(Debug, Clone)]
pub struct PersonInput {
    pub name: String,
    pub motion: Motion,
    pub audio: Option<Audio>,
}

/// Two persons in one world frame.
#[derive(Debug, Clone)]
pub struct PairInput {
    /// Shown above the pair (e.g. "generated", "ground truth").
    pub label: String,
    pub persons: [PersonInput; 2],
}

/// Everything a page shows: `pairs[0]`, and `pairs[1]` side by side in step when comparing.
#[derive(Debug, Clone)]
pub struct ViewInput {
    pub title: String,
    pub pairs: Vec<PairInput>,
}

/// A loaded pair plus the warnings met on the way (one line each).
#[derive(Debug, Clone)]
pub struct Loaded {
    pub pair: PairInput,
    pub warnings: Vec<String>,
}

/// Imports one BVH file of any known rig onto the 65-joint rig at [`IMPORT_FPS`].
pub fn load_motion(path: &Path) -> Result<Motion, ViewError> {
    let options = ImportOptions {
        fps: IMPORT_FPS,
        scale: None,
        map: None,
    };
    import_bvh(path, &options, &Skeleton::mixamo())
        .map(|i| i.retargeted.motion)
        .map_err(|source| ViewError::Import {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
}

/// Reads a WAV file (any layout `dyad features` accepts), mono.
pub fn load_audio(path: &Path) -> Result<Audio, ViewError> {
    if !path.is_file() {
        return Err(ViewError::MissingAudio {
            path: path.to_path_buf(),
        });
    }
    let pcm = load_wav(path).map_err(|source| ViewError::Audio {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(Audio {
        samples: pcm.samples,
        sample_rate: pcm.sample_rate,
    })
}

/// Two BVH files (persons A and B) and optionally their WAV files, as a pair named `label`.
pub fn load_pair_files(
    bvh: [&Path; 2],
    audio: Option<[&Path; 2]>,
    label: &str,
) -> Result<Loaded, ViewError> {
    let mut persons = Vec::with_capacity(2);
    for (p, path) in bvh.iter().enumerate() {
        let motion = load_motion(path)?;
        let audio = match audio {
            Some(wavs) => Some(load_audio(wavs[p])?),
            None => None,
        };
        persons.push(PersonInput {
            name: person_name(p, path),
            motion,
            audio,
        });
    }
    let [a, b]: [PersonInput; 2] = persons.try_into().expect("two persons were pushed");
    Ok(Loaded {
        pair: PairInput {
            label: label.to_string(),
            persons: [a, b],
        },
        warnings: Vec::new(),
    })
}

/// The pair names (`<name>` of `<name>.a.bvh` with a `<name>.b.bvh` beside it) in `dir`,
/// sorted.
pub fn pair_names(dir: &Path) -> Result<Vec<String>, ViewError> {
    let entries = std::fs::read_dir(dir).map_err(|source| ViewError::Io {
        action: "read the folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let file = e.file_name().to_string_lossy().into_owned();
            file.strip_suffix(".a.bvh").map(str::to_string)
        })
        .filter(|n| dir.join(format!("{n}.b.bvh")).is_file())
        .collect();
    names.sort();
    Ok(names)
}

/// A `dyad generate` / `dyad eval` output folder: the pair `name`, or the only pair when
/// `name` is `None`. A missing `<name>.a.wav` / `.b.wav` is a warning (that person is silent).
pub fn load_folder(dir: &Path, name: Option<&str>, label: &str) -> Result<Loaded, ViewError> {
    let names = pair_names(dir)?;
    let name = match name {
        Some(n) if names.iter().any(|m| m == n) => n.to_string(),
        Some(n) => {
            return Err(ViewError::NoSuchPair {
                dir: dir.to_path_buf(),
                name: n.to_string(),
                found: names,
            });
        }
        None => match names.as_slice() {
            [only] => only.clone(),
            [] => {
                return Err(ViewError::NoPairs {
                    dir: dir.to_path_buf(),
                });
            }
            _ => {
                return Err(ViewError::ManyPairs {
                    dir: dir.to_path_buf(),
                    found: names,
                });
            }
        },
    };
    let mut warnings = Vec::new();
    let mut persons = Vec::with_capacity(2);
    for side in ["a", "b"] {
        let bvh = dir.join(format!("{name}.{side}.bvh"));
        let wav = dir.join(format!("{name}.{side}.wav"));
        let motion = load_motion(&bvh)?;
        let audio = if wav.is_file() {
            Some(load_audio(&wav)?)
        } else {
            warnings.push(format!(
                "{}: no audio file; person {} is silent in the page",
                wav.display(),
                side.to_uppercase()
            ));
            None
        };
        persons.push(PersonInput {
            name: format!("{name} {}", side.to_uppercase()),
            motion,
            audio,
        });
    }
    let [a, b]: [PersonInput; 2] = persons.try_into().expect("two persons were pushed");
    Ok(Loaded {
        pair: PairInput {
            label: label.to_string(),
            persons: [a, b],
        },
        warnings,
    })
}

fn person_name(p: usize, path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("{} {stem}", ["A", "B"][p])
}
