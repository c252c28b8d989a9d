//! Counterfactual probes (`dyad eval --probes`): does the generated motion change when a
//! condition changes, as much as the ground truth differs between clips? A model that
//! ignores a condition scores about 0 on it.
//!
//! Per two-person test clip `i` and generated person `g` (the partner `p = 1 - g` given as its
//! ground truth, as in the interaction task), with another clip `j` as donor (the next clip
//! of the split; from the train split when the split has only one two-person clip), all
//! inputs cut to the common length of `i` and `j`, the T-pose start at `i`'s first-frame
//! placements, trajectories from the trajectory model, seed `s` (0 by default):
//! - **base**: `i`'s own speech, `i`'s partner (speech and motion);
//! - **(a) own speech swapped**: person `g` hears `j`'s person-`g` speech;
//! - **(b) partner swapped**: `j`'s person-`p` speech and motion (moved rigidly to start where
//!   `i`'s partner starts, [`inputs::placed_like`]);
//! - **seed**: the base with seed `s + 1`, the generator's own spread for reference.
//!
//! Each is compared with the base by the pose distance of person `g`
//! ([`descriptor::pose_distance`]: heading-aligned root-relative upper-body joints, metres),
//! and the ground truth's own between-clip difference is the same distance between `i`'s and
//! `j`'s ground-truth person `g`. **Audio sensitivity** = mean over units of d(a, base) / mean
//! of d(GT_i, GT_j); **partner sensitivity** likewise with (b); **seed spread** with the seed
//! probe.
//!
//! **(c) activity**: both persons generated from `i`'s speech with the trajectory model's
//! activity level at 0 and at 10; Dyn (root path per 10 s, mean of both persons) at each.
//! **Activity response** = (Dyn at 10 - Dyn at 0) / the mean over `(i, g)` of
//! |Dyn(GT_i, g) - Dyn(GT_j, g)|: how far the level moves the walking, in units of how much the
//! data's clips differ in it (negative: more activity walks less).

pub mod descriptor;
pub mod inputs;

use std::path::PathBuf;

use dyad_data::dataset::Split;
use dyad_data::skeleton::Skeleton;
use dyad_model::stored::CheckpointChoice;
use dyad_runtime::rows::positions;
use dyad_runtime::{GenerationOptions, Runtime, Start, TrajectorySource, Voice, generate};
use serde::{Deserialize, Serialize};

use crate::metrics::dynamics::root_path_per_10s;
use crate::positions::JointPositions;
use crate::reference::{GtClip, load_split};
use crate::run::EvalError;
use descriptor::pose_distance;
use inputs::{placed_like, read_voice};

/// The activity levels the activity probe compares.
pub const ACTIVITY_LEVELS: [f32; 2] = [0.0, 10.0];

/// What the probes read.
#[derive(Debug, Clone)]
pub struct ProbeOptions {
    /// A bundle, run folder or checkpoint folder.
    pub model: PathBuf,
    pub checkpoint: CheckpointChoice,
    /// Where the models generate (`dyad eval --backend`).
    pub backend: dyad_model::Backend,
    /// A prepared cache.
    pub data: PathBuf,
    pub split: Split,
    /// The base seed `s`.
    pub seed: u64,
    /// Trajectory blending weight of the input path.
    pub alpha: f32,
}

/// One probed (clip, generated person): the raw distances, metres, and Dyn values, m/10 s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeUnit {
    pub clip: String,
    pub donor: String,
    /// The generated person: 0 = A, 1 = B.
    pub person: usize,
    pub frames: usize,
    /// d(GT_i, GT_j) of the person.
    pub ground_truth: f64,
    /// d(own speech swapped, base).
    pub own_speech: f64,
    /// d(partner swapped, base).
    pub partner: f64,
    /// d(seed s + 1, base).
    pub seed: f64,
    /// |Dyn(GT_i) - Dyn(GT_j)| of the person.
    pub ground_truth_dyn: f64,
}

/// The activity probe of one clip: Dyn (mean of both persons) at each level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivityUnit {
    pub clip: String,
    /// Dyn at activity 0 and at 10, m per 10 s.
    pub dyn_at: [f64; 2],
    /// The ground truth's Dyn of the clip (mean of both persons).
    pub ground_truth_dyn: f64,
}

/// The probes' results (module docs), stored as `probes` in `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeResults {
    pub seed: u64,
    /// Where the donor clips came from (`test`, or `train` when the split had one clip).
    pub donor_split: String,
    /// Mean d(GT_i, GT_j), metres.
    pub ground_truth_difference: f64,
    /// Mean d(a, base) / mean d(GT_i, GT_j) (`None` when the ground truth's clips do not
    /// differ at all).
    pub audio_sensitivity: Option<f64>,
    /// Mean d(b, base) / mean d(GT_i, GT_j).
    pub partner_sensitivity: Option<f64>,
    /// Mean d(seed s + 1, base) / mean d(GT_i, GT_j).
    pub seed_spread: Option<f64>,
    /// Mean Dyn at activity 0 and 10, m per 10 s.
    pub activity_dyn: [f64; 2],
    /// Mean |Dyn(GT_i, g) - Dyn(GT_j, g)|, m per 10 s.
    pub ground_truth_dyn_difference: f64,
    /// (Dyn at 10 - Dyn at 0) / mean |Dyn(GT_i, g) - Dyn(GT_j, g)|.
    pub activity_response: Option<f64>,
    pub units: Vec<ProbeUnit>,
    pub activity: Vec<ActivityUnit>,
}

/// `a / b` where `b` is not about 0.
fn over(a: f64, b: f64) -> Option<f64> {
    (b.abs() > 1e-9).then(|| a / b).filter(|r| r.is_finite())
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn joint_positions(rig: &Skeleton, rows: &[Vec<f32>], fps: f64) -> JointPositions {
    JointPositions::from_frames(rig.len(), fps, &positions(rig, rows))
}

/// The clips the donors come from, and the split's name.
fn donors(options: &ProbeOptions, clips: &[GtClip]) -> Result<(Vec<GtClip>, Split), EvalError> {
    if clips.len() >= 2 {
        return Ok((clips.to_vec(), options.split));
    }
    let other = if options.split == Split::Train {
        Split::Test
    } else {
        Split::Train
    };
    let (pool, _) = load_split(&options.data, other)?;
    Ok((pool, other))
}

/// Runs every probe (module docs); `progress` gets one line per generation.
pub fn run_probes(
    options: &ProbeOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<ProbeResults, EvalError> {
    let rig = Skeleton::mixamo();
    let (clips, fps) = load_split(&options.data, options.split)?;
    let (pool, donor_split) = donors(options, &clips)?;
    let runtime = Runtime::open_on(&options.model, options.checkpoint, options.backend)?;
    if runtime
        .models
        .motion
        .as_ref()
        .is_some_and(|m| m.config.architecture.is_sequence())
    {
        return Err(EvalError::Input(format!(
            "{} is a sequence-level baseline: the probes give the partner's motion and set the trajectory model's activity, which it has neither of; run --probes on an auto-regressive model",
            options.model.display()
        )));
    }
    let mut run = |what: String,
                   voices: [&Voice; 2],
                   generation: GenerationOptions|
     -> Result<[Vec<Vec<f32>>; 2], EvalError> {
        progress(&what);
        Ok(generate(&runtime, voices, &generation, &mut |_, _| {})?.frames)
    };
    let (mut units, mut activity) = (Vec::new(), Vec::new());
    for (k, clip) in clips.iter().enumerate() {
        let donor = donor_for(&pool, k, clip, options, donor_split)?;
        let n = clip.frames().min(donor.frames());
        let own = [
            read_voice(&clip.wavs[0], n, fps)?,
            read_voice(&clip.wavs[1], n, fps)?,
        ];
        let other = [
            read_voice(&donor.wavs[0], n, fps)?,
            read_voice(&donor.wavs[1], n, fps)?,
        ];
        let base_options =
            |seed: u64, given: [Option<Vec<Vec<f32>>>; 2], activity| GenerationOptions {
                seed,
                trajectory: TrajectorySource::Model {
                    activity,
                    target: [None, None],
                },
                start: Start::Rest(clip.placements(&rig)),
                given,
                alpha: options.alpha,
                ..GenerationOptions::default()
            };
        let gt = |c: &GtClip, g: usize| joint_positions(&rig, &c.rows[g][..n], fps);
        for g in 0..2 {
            let p = 1 - g;
            let mut given: [Option<Vec<Vec<f32>>>; 2] = [None, None];
            given[p] = Some(clip.rows[p][..n].to_vec());
            let s = options.seed;
            let label = |what: &str| format!("{} person {}: {what}", clip.name, ["A", "B"][g]);
            let mine = |frames: [Vec<Vec<f32>>; 2]| joint_positions(&rig, &frames[g], fps);
            let voices = [&own[0], &own[1]];
            let base = mine(run(
                label("base"),
                voices,
                base_options(s, given.clone(), None),
            )?);
            let reseeded = mine(run(
                label("seed + 1"),
                voices,
                base_options(s + 1, given.clone(), None),
            )?);
            let mut swapped = voices;
            swapped[g] = &other[g];
            let speech = mine(run(
                label("own speech swapped"),
                swapped,
                base_options(s, given.clone(), None),
            )?);
            let mut partnered = voices;
            partnered[p] = &other[p];
            let mut donor_given: [Option<Vec<Vec<f32>>>; 2] = [None, None];
            donor_given[p] = Some(placed_like(&rig, &donor.rows[p], &clip.rows[p], n));
            let partner = mine(run(
                label("partner swapped"),
                partnered,
                base_options(s, donor_given, None),
            )?);
            let distance = |a: &JointPositions, b: &JointPositions| {
                pose_distance(&rig, a, b).map_err(|e| EvalError::Data(e.to_string()))
            };
            let (gi, gj) = (gt(clip, g), gt(donor, g));
            units.push(ProbeUnit {
                clip: clip.name.clone(),
                donor: donor.name.clone(),
                person: g,
                frames: n,
                ground_truth: distance(&gi, &gj)?,
                own_speech: distance(&speech, &base)?,
                partner: distance(&partner, &base)?,
                seed: distance(&reseeded, &base)?,
                ground_truth_dyn: (root_path_per_10s(&rig, &gi) - root_path_per_10s(&rig, &gj))
                    .abs(),
            });
        }
        let mut dyn_at = [0.0; 2];
        for (slot, level) in dyn_at.iter_mut().zip(ACTIVITY_LEVELS) {
            let frames = run(
                format!("{}: activity {level}", clip.name),
                [&own[0], &own[1]],
                base_options(options.seed, [None, None], Some(level)),
            )?;
            *slot = mean(
                frames
                    .iter()
                    .map(|rows| root_path_per_10s(&rig, &joint_positions(&rig, rows, fps))),
            );
        }
        activity.push(ActivityUnit {
            clip: clip.name.clone(),
            dyn_at,
            ground_truth_dyn: mean((0..2).map(|g| root_path_per_10s(&rig, &gt(clip, g)))),
        });
    }
    Ok(summarise(options.seed, donor_split, units, activity))
}

/// The donor of clip `k`: the next clip of the pool after it that is not the clip itself.
fn donor_for<'a>(
    pool: &'a [GtClip],
    k: usize,
    clip: &GtClip,
    options: &ProbeOptions,
    donor_split: Split,
) -> Result<&'a GtClip, EvalError> {
    pool.iter()
        .cycle()
        .skip(k + 1)
        .take(pool.len())
        .find(|d| d.name != clip.name)
        .ok_or_else(|| {
            EvalError::Data(format!(
                "{}: the probes need a second two-person clip to swap with; none in the {} and {} splits",
                options.data.display(),
                options.split.as_str(),
                donor_split.as_str()
            ))
        })
}

/// The probes' figures from every unit: each sensitivity relative to the ground truth's.
fn summarise(
    seed: u64,
    donor_split: Split,
    units: Vec<ProbeUnit>,
    activity: Vec<ActivityUnit>,
) -> ProbeResults {
    let gt_difference = mean(units.iter().map(|u| u.ground_truth));
    let relative = |f: fn(&ProbeUnit) -> f64| over(mean(units.iter().map(f)), gt_difference);
    let activity_dyn = [0, 1].map(|l| mean(activity.iter().map(|a| a.dyn_at[l])));
    let gt_dyn = mean(units.iter().map(|u| u.ground_truth_dyn));
    ProbeResults {
        seed,
        donor_split: donor_split.as_str().to_string(),
        ground_truth_difference: gt_difference,
        audio_sensitivity: relative(|u| u.own_speech),
        partner_sensitivity: relative(|u| u.partner),
        seed_spread: relative(|u| u.seed),
        activity_dyn,
        ground_truth_dyn_difference: gt_dyn,
        activity_response: over(activity_dyn[1] - activity_dyn[0], gt_dyn),
        units,
        activity,
    }
}
