//! Reading a directory in the `dyad metrics` layout into clip samples.
//!
//! Layout (flat, one directory per set):
//! - two-person clip `<name>`: `<name>.a.bvh`, `<name>.b.bvh`, `<name>.a.wav`, `<name>.b.wav`;
//! - single-person clip `<name>`: `<name>.bvh`, `<name>.wav`.
//!
//! Extensions are matched case-insensitively; other files are ignored. Each BVH goes through
//! the import path of `dyad retarget` / `dyad prepare` ([`import_bvh`]: unit guessed from the
//! rest height unless given, resampled to 30 fps with slerp, joint map detected unless given,
//! retargeted onto the 65-joint rig) and forward kinematics; each WAV is decoded, resampled to
//! 16 kHz, its onsets become the person's audio beats and its energy the voice activity. A
//! two-person clip whose persons differ in length is cut to the shorter.
//!
//! Nothing here fails on one bad file: every file that cannot be read, and every file without
//! its partners, becomes a [`Problem`] naming the path and the reason, and the clip is left out.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dyad_data::audio::wav::load_wav;
use dyad_data::retarget::{ImportOptions, JointMap, import_bvh};
use dyad_data::skeleton::Skeleton;

use crate::positions::{ClipSample, PersonSample};

/// Motion frame rate of every metric (SPEC 2).
pub const METRIC_FPS: u32 = 30;

/// How to read the BVH files of a set.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Metres per BVH file unit; `None` guesses it from each file's rest height.
    pub scale: Option<f64>,
    /// Joint map; `None` detects a built-in one (Mixamo, BEAT/ZEGGS, CMU) per file.
    pub map: Option<JointMap>,
}

/// A file that could not be used, and why.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Problem {
    pub path: PathBuf,
    pub reason: String,
}

/// The clips of one directory and the files that could not be used.
#[derive(Debug, Clone, Default)]
pub struct LoadedSet {
    /// Clips in name order.
    pub clips: Vec<ClipSample>,
    pub problems: Vec<Problem>,
}

/// Why a directory could not be listed at all.
#[derive(Debug, thiserror::Error)]
#[error("cannot list {path}: {source}; give a directory of BVH + WAV files")]
pub struct ListError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

/// The files of one person: `<name>[.a|.b].{bvh,wav}`.
#[derive(Debug, Default, Clone)]
struct Slot {
    bvh: Option<PathBuf>,
    wav: Option<PathBuf>,
}

/// The files found for one clip name: the single-person slot and the two person slots.
#[derive(Debug, Default)]
struct Entry {
    single: Slot,
    pair: [Slot; 2],
}

fn classify(path: &Path) -> Option<(String, Option<usize>, bool)> {
    let file = path.file_name()?.to_str()?;
    let (stem, ext) = file.rsplit_once('.')?;
    let is_bvh = match ext.to_ascii_lowercase().as_str() {
        "bvh" => true,
        "wav" => false,
        _ => return None,
    };
    let (name, person) = match stem.rsplit_once('.') {
        Some((n, "a")) if !n.is_empty() => (n, Some(0)),
        Some((n, "b")) if !n.is_empty() => (n, Some(1)),
        _ => (stem, None),
    };
    Some((name.to_string(), person, is_bvh))
}

fn expected(dir: &Path, name: &str, person: Option<usize>, bvh: bool) -> String {
    let tag = match person {
        Some(0) => ".a",
        Some(_) => ".b",
        None => "",
    };
    let ext = if bvh { "bvh" } else { "wav" };
    dir.join(format!("{name}{tag}.{ext}")).display().to_string()
}

/// Loads one person from its two files; a problem names the file that failed.
fn load_person(
    bvh: &Path,
    wav: &Path,
    options: &LoadOptions,
    rig: &Skeleton,
) -> Result<PersonSample, Problem> {
    let import = ImportOptions {
        fps: f64::from(METRIC_FPS),
        scale: options.scale,
        map: options.map.clone(),
    };
    let imported = import_bvh(bvh, &import, rig).map_err(|e| Problem {
        path: bvh.to_path_buf(),
        reason: format!("cannot read the motion: {e}"),
    })?;
    let audio_problem = |e: dyad_data::audio::AudioError| Problem {
        path: wav.to_path_buf(),
        reason: format!("cannot read the speech: {e}"),
    };
    let pcm = load_wav(wav).map_err(audio_problem)?;
    PersonSample::from_motion(&imported.retargeted.motion, &pcm.samples, pcm.sample_rate)
        .map_err(audio_problem)
}

/// Files of a slot that has only one of its two, as problems.
fn unpaired(dir: &Path, name: &str, person: Option<usize>, slot: &Slot, out: &mut Vec<Problem>) {
    match (&slot.bvh, &slot.wav) {
        (Some(b), None) => out.push(Problem {
            path: b.clone(),
            reason: format!(
                "no speech for it: {} is missing",
                expected(dir, name, person, false)
            ),
        }),
        (None, Some(w)) => out.push(Problem {
            path: w.clone(),
            reason: format!(
                "no motion for it: {} is missing",
                expected(dir, name, person, true)
            ),
        }),
        _ => {}
    }
}

fn complete(slot: &Slot) -> Option<(&Path, &Path)> {
    Some((slot.bvh.as_deref()?, slot.wav.as_deref()?))
}

/// Reads every clip of `dir` (see the module docs); only an unlistable directory is an error.
/// `progress` is called with each clip name before it is read.
pub fn load_dir(
    dir: &Path,
    options: &LoadOptions,
    rig: &Skeleton,
    progress: &mut dyn FnMut(&str),
) -> Result<LoadedSet, ListError> {
    let list_error = |source| ListError {
        path: dir.to_path_buf(),
        source,
    };
    let mut entries: BTreeMap<String, Entry> = BTreeMap::new();
    for item in std::fs::read_dir(dir).map_err(list_error)? {
        let path = item.map_err(list_error)?.path();
        if !path.is_file() {
            continue;
        }
        let Some((name, person, is_bvh)) = classify(&path) else {
            continue;
        };
        let e = entries.entry(name).or_default();
        let slot = match person {
            Some(p) => &mut e.pair[p],
            None => &mut e.single,
        };
        if is_bvh {
            slot.bvh = Some(path);
        } else {
            slot.wav = Some(path);
        }
    }

    let mut set = LoadedSet::default();
    for (name, e) in &entries {
        progress(name);
        // Single person.
        unpaired(dir, name, None, &e.single, &mut set.problems);
        if let Some((bvh, wav)) = complete(&e.single) {
            match load_person(bvh, wav, options, rig) {
                Ok(p) => set.clips.push(ClipSample {
                    name: name.clone(),
                    persons: vec![p],
                }),
                Err(problem) => set.problems.push(problem),
            }
        }
        // Two persons.
        let [a, b] = &e.pair;
        let any = [a, b].iter().any(|s| s.bvh.is_some() || s.wav.is_some());
        if !any {
            continue;
        }
        match (complete(a), complete(b)) {
            (Some(fa), Some(fb)) => {
                let pa = load_person(fa.0, fa.1, options, rig);
                let pb = load_person(fb.0, fb.1, options, rig);
                match (pa, pb) {
                    (Ok(pa), Ok(pb)) => set.clips.push(pair_clip(name, pa, pb)),
                    (pa, pb) => set
                        .problems
                        .extend([pa.err(), pb.err()].into_iter().flatten()),
                }
            }
            _ => {
                for (i, slot) in [a, b].into_iter().enumerate() {
                    let missing_partner = complete(slot).is_some();
                    if missing_partner {
                        let other = 1 - i;
                        for path in [&slot.bvh, &slot.wav].into_iter().flatten() {
                            set.problems.push(Problem {
                                path: path.clone(),
                                reason: format!(
                                    "two-person clip `{name}` lacks person {}: {} and {} are needed",
                                    ["A", "B"][other],
                                    expected(dir, name, Some(other), true),
                                    expected(dir, name, Some(other), false)
                                ),
                            });
                        }
                    } else {
                        unpaired(dir, name, Some(i), slot, &mut set.problems);
                    }
                }
            }
        }
    }
    Ok(set)
}

/// Reads the one two-person clip `<dir>/<name>.{a,b}.{bvh,wav}` exactly as [`load_dir`] reads
/// it (what `dyad eval` scores each clip with right after writing it).
pub fn load_pair(
    dir: &Path,
    name: &str,
    options: &LoadOptions,
    rig: &Skeleton,
) -> Result<ClipSample, Problem> {
    let file = |tag: &str, ext: &str| dir.join(format!("{name}.{tag}.{ext}"));
    let a = load_person(&file("a", "bvh"), &file("a", "wav"), options, rig)?;
    let b = load_person(&file("b", "bvh"), &file("b", "wav"), options, rig)?;
    Ok(pair_clip(name, a, b))
}

/// Reads the one single-person clip `<dir>/<name>.{bvh,wav}` exactly as [`load_dir`] reads it.
pub fn load_single(
    dir: &Path,
    name: &str,
    options: &LoadOptions,
    rig: &Skeleton,
) -> Result<ClipSample, Problem> {
    let file = |ext: &str| dir.join(format!("{name}.{ext}"));
    Ok(ClipSample {
        name: name.to_string(),
        persons: vec![load_person(&file("bvh"), &file("wav"), options, rig)?],
    })
}

/// A two-person clip, both persons cut to the shorter length.
fn pair_clip(name: &str, a: PersonSample, b: PersonSample) -> ClipSample {
    let n = a.positions.frames().min(b.positions.frames());
    let cut = |p: PersonSample| PersonSample {
        positions: p.positions.slice(0, n),
        audio_beats: p.audio_beats.into_iter().filter(|&f| f < n).collect(),
        voice: p.voice.into_iter().take(n).collect(),
    };
    ClipSample {
        name: name.to_string(),
        persons: vec![cut(a), cut(b)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_persons_from_file_names() {
        let c = |s: &str| classify(Path::new(s));
        assert_eq!(c("/x/talk.a.bvh"), Some(("talk".into(), Some(0), true)));
        assert_eq!(c("talk.b.WAV"), Some(("talk".into(), Some(1), false)));
        assert_eq!(c("solo.bvh"), Some(("solo".into(), None, true)));
        assert_eq!(c("v1.2.bvh"), Some(("v1.2".into(), None, true)));
        assert_eq!(c(".a.bvh"), Some((".a".into(), None, true)));
        assert_eq!(c("notes.txt"), None);
    }
}
