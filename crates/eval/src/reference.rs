//! The ground truth `dyad eval` scores against: the two-person clips (or, for `--task single`,
//! the single-person clips) of one split of a prepared cache, with each person's motion rows
//! and the source WAV it was prepared from.
//!
//! Data flow: [`load_split`] opens the cache (checked against its sources,
//! [`open_verified`]), loads the clips of the split, keeps the two-person ones, and finds each
//! person's WAV by re-scanning the dataset root named in the cache header (the same scan
//! `dyad prepare` ran, so person order matches). [`GtClip::placements`] gives the start of
//! the paper's protocol (each person's first-frame root position and facing);
//! [`write_reference`] writes a clip in the `dyad metrics` layout (BVH from the cached rows on
//! the 65-joint rig, WAV at 16 kHz cut or padded to the motion's length).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dyad_data::audio::resample::{PIPELINE_RATE, resample};
use dyad_data::audio::wav::read_wav;
use dyad_data::dataset::Split;
use dyad_data::dataset::prepare::{PrepareConfig, open_verified, scan};
use dyad_data::dataset::trajectory::row_yaw;
use dyad_data::layout::MOTION_DIM;
use dyad_data::skeleton::Skeleton;
use dyad_runtime::Placement;
use dyad_runtime::rows::{root_path, root_xz};

use crate::run::EvalError;

/// One two-person ground-truth clip.
#[derive(Debug, Clone)]
pub struct GtClip {
    pub name: String,
    /// Per person: world-space motion rows `[frames][395]`.
    pub rows: [Vec<Vec<f32>>; 2],
    /// Per person: the WAV the clip was prepared from.
    pub wavs: [PathBuf; 2],
}

impl GtClip {
    /// Frames of the clip (the shorter person).
    pub fn frames(&self) -> usize {
        self.rows[0].len().min(self.rows[1].len())
    }

    /// Each person's root floor position and facing (yaw from the hips, as the trajectory
    /// pipeline computes it) at frame 0.
    pub fn placements(&self, skeleton: &Skeleton) -> [Placement; 2] {
        std::array::from_fn(|i| {
            let first = &self.rows[i][..1];
            let (x, z) = root_xz(&first[0]);
            let yaw = row_yaw(&root_path(skeleton, first)[0]);
            Placement { x, z, yaw }
        })
    }
}

/// The two-person clips of `split` in the cache at `data`, in cache order, and the motion
/// frame rate the cache was prepared at.
pub fn load_split(data: &Path, split: Split) -> Result<(Vec<GtClip>, f64), EvalError> {
    let (clips, fps) = load_clips(data, split, 2)?;
    if clips.is_empty() {
        return Err(EvalError::Data(format!(
            "{} has no two-person clips in the {} split; evaluate a two-person dataset",
            data.display(),
            split.as_str()
        )));
    }
    Ok((clips, fps))
}

/// The single-person clips (BEAT layout) of `split` for the paper's Table 2 task. Each comes
/// as a [`GtClip`] whose person A is the speaker; person B is a stand-in the generator needs
/// but never shows the speaker: a T-pose `STAND_IN_DISTANCE` metres in front of it, silent
/// (`dyad eval --task single` masks the speaker's partner groups, so B changes nothing).
pub fn load_singles(data: &Path, split: Split) -> Result<(Vec<GtClip>, f64), EvalError> {
    let (clips, fps) = load_clips(data, split, 1)?;
    if clips.is_empty() {
        return Err(EvalError::Data(format!(
            "{} has no single-person clips in the {} split; `--task single` evaluates BEAT-layout \
             data (`dyad prepare beat`, or the BEAT part of `dyad prepare synth`)",
            data.display(),
            split.as_str()
        )));
    }
    Ok((clips, fps))
}

/// How far in front of a single speaker its stand-in partner stands (metres).
pub const STAND_IN_DISTANCE: f64 = 1.5;

/// The clips of `split` with `persons` persons (1 or 2), with their WAVs.
fn load_clips(data: &Path, split: Split, persons: usize) -> Result<(Vec<GtClip>, f64), EvalError> {
    let cache = open_verified(data).map_err(|e| EvalError::Data(e.to_string()))?;
    let config: PrepareConfig = serde_json::from_value(cache.header.config.clone())
        .map_err(|e| EvalError::Data(format!("{}: {e}", data.join("cache.json").display())))?;
    let root = PathBuf::from(&cache.header.root);
    let sources = scan(cache.header.kind, &root, config.split_seed)
        .map_err(|e| EvalError::Data(e.to_string()))?;
    let wavs: BTreeMap<String, Vec<PathBuf>> = sources
        .clips
        .into_iter()
        .map(|c| (c.name, c.persons.into_iter().map(|p| p.wav).collect()))
        .collect();
    let clips = cache
        .load_clips(Some(split))
        .map_err(|e| EvalError::Data(e.to_string()))?;
    let rig = Skeleton::mixamo();
    let mut out = Vec::new();
    for clip in clips.into_iter().filter(|c| c.persons.len() == persons) {
        let files = wavs
            .get(&clip.name)
            .filter(|w| w.len() == persons)
            .ok_or_else(|| {
                EvalError::Data(format!(
                    "clip {} of {} has no {persons} WAV file(s) under {}; re-run `dyad prepare`",
                    clip.name,
                    data.display(),
                    root.display()
                ))
            })?;
        let track = |i: usize| -> Vec<Vec<f32>> {
            clip.persons[i]
                .motion
                .chunks_exact(MOTION_DIM)
                .map(<[f32]>::to_vec)
                .collect()
        };
        let (rows, wavs) = if persons == 2 {
            ([track(0), track(1)], [files[0].clone(), files[1].clone()])
        } else {
            let speaker = track(0);
            let stand_in = stand_in(&rig, &speaker[0]);
            (
                [speaker, vec![stand_in]],
                [files[0].clone(), files[0].clone()],
            )
        };
        out.push(GtClip {
            name: clip.name.clone(),
            rows,
            wavs,
        });
    }
    Ok((out, config.fps))
}

/// A T-pose `STAND_IN_DISTANCE` in front of the speaker's first frame, facing it.
fn stand_in(rig: &Skeleton, first: &[f32]) -> Vec<f32> {
    let (x, z) = root_xz(first);
    let yaw = row_yaw(&root_path(rig, std::slice::from_ref(&first.to_vec()))[0]);
    let d = STAND_IN_DISTANCE;
    dyad_runtime::rows::rest_row(
        rig,
        Placement {
            x: x + d * yaw.sin(),
            z: z + d * yaw.cos(),
            yaw: yaw + std::f64::consts::PI,
        },
    )
}

/// The speech of `wav` at 16 kHz, cut or padded with silence to `frames` motion frames.
pub fn audio_16k(wav: &Path, frames: usize, fps: f64) -> Result<Vec<f32>, EvalError> {
    let pcm = read_wav(wav).map_err(|e| EvalError::Data(e.to_string()))?;
    let mut samples = if pcm.sample_rate == PIPELINE_RATE {
        pcm.samples
    } else {
        resample(&pcm.samples, pcm.sample_rate, PIPELINE_RATE)
            .map_err(|e| EvalError::Data(e.to_string()))?
    };
    samples.resize(
        (frames as f64 / fps * f64::from(PIPELINE_RATE)).round() as usize,
        0.0,
    );
    Ok(samples)
}

/// Writes `<dir>/<name>.{a,b}.{bvh,wav}` from motion rows and the WAVs of their speech.
pub fn write_pair(
    dir: &Path,
    name: &str,
    rows: [&[Vec<f32>]; 2],
    wavs: [&Path; 2],
    fps: f64,
) -> Result<(), EvalError> {
    let frames = rows[0].len().min(rows[1].len());
    for (i, tag) in ["a", "b"].into_iter().enumerate() {
        write_person(
            dir,
            &format!("{name}.{tag}"),
            &rows[i][..frames],
            wavs[i],
            fps,
        )?;
    }
    Ok(())
}

/// Writes `<dir>/<stem>.bvh` from `rows` and `<dir>/<stem>.wav` from `wav`'s speech at 16 kHz,
/// cut or padded to the motion's length.
fn write_person(
    dir: &Path,
    stem: &str,
    rows: &[Vec<f32>],
    wav: &Path,
    fps: f64,
) -> Result<(), EvalError> {
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let audio = audio_16k(wav, rows.len(), fps)?;
    dyad_runtime::output::write_bvh(&dir.join(format!("{stem}.bvh")), rows, fps)?;
    dyad_runtime::output::write_wav(&dir.join(format!("{stem}.wav")), &audio)?;
    Ok(())
}

/// Writes `<dir>/<name>.{bvh,wav}`: a single-person clip in the `dyad metrics` layout.
pub fn write_single(
    dir: &Path,
    name: &str,
    rows: &[Vec<f32>],
    wav: &Path,
    fps: f64,
) -> Result<(), EvalError> {
    write_person(dir, name, rows, wav, fps)
}

/// Whether both files of the single-person clip `name` exist in `dir`.
pub fn single_exists(dir: &Path, name: &str) -> bool {
    ["bvh", "wav"]
        .iter()
        .all(|s| dir.join(format!("{name}.{s}")).is_file())
}

/// Whether all four files of the two-person clip `name` exist in `dir`.
pub fn pair_exists(dir: &Path, name: &str) -> bool {
    ["a.bvh", "b.bvh", "a.wav", "b.wav"]
        .iter()
        .all(|s| dir.join(format!("{name}.{s}")).is_file())
}

/// Writes the reference clip `name` (the ground truth of `clip`; only the speaker of a
/// single-person clip) unless it exists.
pub fn write_reference(
    dir: &Path,
    name: &str,
    clip: &GtClip,
    fps: f64,
    single: bool,
) -> Result<(), EvalError> {
    if single {
        if single_exists(dir, name) {
            return Ok(());
        }
        return write_single(dir, name, &clip.rows[0], &clip.wavs[0], fps);
    }
    if pair_exists(dir, name) {
        return Ok(());
    }
    write_pair(
        dir,
        name,
        [&clip.rows[0], &clip.rows[1]],
        [&clip.wavs[0], &clip.wavs[1]],
        fps,
    )
}
