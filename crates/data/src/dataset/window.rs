//! Training windows over prepared clips (SPEC 3.3, 4.1): an index of `(clip, start)` with a
//! stride; each item has `past` (P = 10) and `future` (F = 45) frames of the generated person
//! ("self") and the partner, normalised per window.
//!
//! Per item, from a seeded stream keyed by `(seed, epoch, index)` — never from global or
//! thread-local state, so items are the same whichever worker asks: which person of a pair is
//! self, which person is the normalisation primary ([`NormalisationMode`]), the optional yaw
//! augmentation (the same for both persons) and the optional mirror. Single-person clips use
//! the speaker as their own partner (paper sec. 3.2.2); partner masking is the trainer's job.
//!
//! The window frame (issue 23): the primary's root at its last past frame is the origin and,
//! with `face_forward` (the default), the window is turned so that the primary faces +Z there
//! (its trajectory's facing), as the runtime turns every window it generates
//! (`dyad_runtime::step`). Every item of a clip carries the clip's activity level
//! ([`super::activity`]) and both persons' first-frame trajectory rows in the window frame
//! (`pair_anchor`: where the conversation started, the trajectory model's anchor).
//!
//! The API mirrors Burn's `Dataset` (`get(index) -> Option<Item>`, `len()`), so the trainer's
//! adapter is one line; this crate stays free of Burn.

use super::clip::ClipData;
use super::normalise::{
    Normalisation, NormalisationMode, mirror_motion_row, mirror_trajectory_row,
};
use super::rest_start;
use super::trajectory::row_yaw;
use crate::layout::{MOTION_DIM, ROOT, SPEECH_DIM, TRAJ_DIM};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

pub use super::activity::ACTIVITY_FULL_SPEED;

/// Window shape and augmentation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowConfig {
    /// Past frames given as condition (P).
    pub past: usize,
    /// Future frames to generate (F).
    pub future: usize,
    /// Frames between window starts.
    pub stride: usize,
    pub normalisation: NormalisationMode,
    /// Turn each window so that the primary faces +Z at its last past frame (the facing of its
    /// trajectory), as the runtime turns its windows (issue 23). Off, the window keeps the
    /// world's orientation (before issue 23, with `yaw_augmentation` on). Ignored with
    /// `normalisation = "none"`. Files without the key read it as on.
    #[serde(default = "on")]
    pub face_forward: bool,
    /// Random yaw about the origin, the same for both persons, after `face_forward`.
    pub yaw_augmentation: bool,
    /// Probability of mirroring an item (swap left/right).
    pub mirror_probability: f64,
    /// Probability of starting an item from the runtime's T-pose start: both persons' past
    /// replaced by the T-pose standing where their real past ends ([`super::rest_start`]), so
    /// that the first generated window leaves the T-pose as later windows continue motion.
    /// 0 (the default) never does; no random draw is made then, so items stay as before.
    #[serde(skip_serializing_if = "is_zero")]
    pub rest_start_probability: f64,
}

fn is_zero(p: &f64) -> bool {
    *p == 0.0
}

fn on() -> bool {
    true
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            past: 10,
            future: 45,
            stride: 5,
            normalisation: NormalisationMode::Alternant,
            face_forward: true,
            yaw_augmentation: false,
            mirror_probability: 0.0,
            rest_start_probability: 0.0,
        }
    }
}

impl WindowConfig {
    /// Frames one window spans.
    pub fn span(&self) -> usize {
        self.past + self.future
    }

    /// A config for validation: same shape, no augmentation, the generated person is the
    /// primary (as at inference).
    pub fn for_validation(&self) -> WindowConfig {
        WindowConfig {
            normalisation: NormalisationMode::SelfPrimary,
            yaw_augmentation: false,
            mirror_probability: 0.0,
            rest_start_probability: 0.0,
            ..self.clone()
        }
    }
}

/// Everything the models need from one window (SPEC 4.1); rows are frame-major.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowItem {
    /// Self's future motion, the diffusion target x0: `[F, 395]`.
    pub future: Vec<f32>,
    /// Self's past motion: `[P, 395]`.
    pub past: Vec<f32>,
    /// The motion row self's first future frame continues from, `[1, 395]` (empty when P = 0):
    /// the last past row, or for a rest-start item the real one the T-pose replaced, so that
    /// the smoothness loss (L_smo) never asks the first frame to stay at the T-pose.
    pub continues_from: Vec<f32>,
    /// Partner's past motion: `[P, 395]`.
    pub partner_past: Vec<f32>,
    /// Partner's future motion: `[F, 395]` (the second person of LDA-dual's target).
    pub partner_future: Vec<f32>,
    /// Self's future speech: `[F, 29]`.
    pub speech: Vec<f32>,
    /// Partner's future speech: `[F, 29]`.
    pub partner_speech: Vec<f32>,
    /// Self's future trajectory: `[F, 8]`.
    pub trajectory: Vec<f32>,
    /// Both persons' past trajectories, self then partner per frame: `[P, 16]`.
    pub pair_trajectory_past: Vec<f32>,
    /// Both persons' future trajectories, self then partner per frame: `[F, 16]`.
    pub pair_trajectory_future: Vec<f32>,
    /// Future contact labels of self, `[F, 2]` (also inside `future`).
    pub contacts: Vec<f32>,
    /// The clip's activity level in [0, 10] ([`super::activity::clip_activity`]).
    pub activity: f32,
    /// Both persons' first-frame trajectory rows of the clip (where the conversation started),
    /// self then partner, in the window frame: `[2 * 8]`.
    pub pair_anchor: Vec<f32>,
    /// Which source (dataset) the item came from.
    pub source: usize,
    /// Whether the partner is a real second person (false: the speaker copied).
    pub has_partner: bool,
    pub clip: usize,
    pub start: usize,
    /// The normalisation used, to map generated motion back to the world.
    pub normalisation: Normalisation,
}

/// One window position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowIndex {
    pub clip: usize,
    pub start: usize,
}

/// Windows over a set of clips of one source.
#[derive(Debug)]
pub struct WindowDataset {
    clips: Arc<Vec<ClipData>>,
    index: Vec<WindowIndex>,
    config: WindowConfig,
    source: usize,
    seed: u64,
    epoch: AtomicU64,
    mirror_map: Vec<usize>,
    /// The rig's root offset: the T-pose's root height for the rest start.
    rest_height: f64,
    /// Per clip: its activity level ([`super::activity::clip_activity`]).
    activity: Vec<f32>,
}

fn mix(mut h: u64, v: u64) -> u64 {
    // SplitMix64 step over the combined value: a cheap, well-spread key for item streams.
    use dyad_fs::seed::{GOLDEN, finalise};
    h ^= v
        .wrapping_add(GOLDEN)
        .wrapping_add(h << 6)
        .wrapping_add(h >> 2);
    finalise(h.wrapping_add(GOLDEN))
}

/// A seeded stream for `(seed, epoch, index)`.
pub fn item_rng(seed: u64, epoch: u64, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(mix(seed, epoch), index))
}

impl WindowDataset {
    /// Indexes every window of `config.span()` frames with `config.stride` in the clips.
    pub fn new(
        clips: Arc<Vec<ClipData>>,
        config: WindowConfig,
        source: usize,
        seed: u64,
    ) -> WindowDataset {
        let span = config.span();
        let stride = config.stride.max(1);
        let index = clips
            .iter()
            .enumerate()
            .flat_map(|(c, clip)| {
                let frames = clip.frames();
                let last = frames.checked_sub(span);
                last.into_iter().flat_map(move |last| {
                    (0..=last)
                        .step_by(stride)
                        .map(move |start| WindowIndex { clip: c, start })
                })
            })
            .collect();
        let rig = crate::skeleton::Skeleton::mixamo();
        let (mirror_map, rest_height) = (rig.mirror_map(), rig.offset(0).y);
        let activity = clips.iter().map(clip_level).collect();
        WindowDataset {
            clips,
            index,
            config,
            source,
            seed,
            epoch: AtomicU64::new(0),
            mirror_map,
            rest_height,
            activity,
        }
    }

    /// Per clip: its activity level, in clip order.
    pub fn clip_activity(&self) -> &[f32] {
        &self.activity
    }

    pub fn len(&self) -> usize {
        self.index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    pub fn config(&self) -> &WindowConfig {
        &self.config
    }

    pub fn clips(&self) -> &[ClipData] {
        &self.clips
    }

    pub fn windows(&self) -> &[WindowIndex] {
        &self.index
    }

    /// Sets the epoch that keys the per-item random streams (the trainer bumps it).
    pub fn set_epoch(&self, epoch: u64) {
        self.epoch.store(epoch, Ordering::Relaxed);
    }

    pub fn get(&self, index: usize) -> Option<WindowItem> {
        self.get_in_epoch(index, self.epoch.load(Ordering::Relaxed))
    }

    /// The item at `index` with the random choices of `epoch`.
    pub fn get_in_epoch(&self, index: usize, epoch: u64) -> Option<WindowItem> {
        let w = *self.index.get(index)?;
        let mut rng = item_rng(self.seed, epoch, index as u64);
        Some(self.build(w, &mut rng))
    }

    fn build(&self, w: WindowIndex, rng: &mut ChaCha8Rng) -> WindowItem {
        let clip = &self.clips[w.clip];
        let c = &self.config;
        let (p, f) = (c.past, c.future);
        let pair = clip.persons.len() >= 2;
        let me = if pair { rng.random_range(0..2) } else { 0 };
        let other = if pair { 1 - me } else { 0 };
        let primary = match c.normalisation {
            NormalisationMode::Alternant if pair => {
                if rng.random_bool(0.5) {
                    me
                } else {
                    other
                }
            }
            _ => me,
        };
        let yaw = if c.yaw_augmentation {
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
        } else {
            0.0
        };
        let mirror =
            c.mirror_probability > 0.0 && rng.random_bool(c.mirror_probability.clamp(0.0, 1.0));
        let rest_start = c.rest_start_probability > 0.0
            && rng.random_bool(c.rest_start_probability.clamp(0.0, 1.0));

        let s = w.start;
        let slice = |person: usize,
                     width: usize,
                     from: usize,
                     len: usize,
                     data: fn(&super::clip::PersonTrack) -> &Vec<f32>| {
            data(&clip.persons[person])[(s + from) * width..(s + from + len) * width].to_vec()
        };
        fn motion(t: &super::clip::PersonTrack) -> &Vec<f32> {
            &t.motion
        }
        fn speech(t: &super::clip::PersonTrack) -> &Vec<f32> {
            &t.speech
        }
        fn traj(t: &super::clip::PersonTrack) -> &Vec<f32> {
            &t.trajectory
        }

        let mut past = slice(me, MOTION_DIM, 0, p, motion);
        let mut future = slice(me, MOTION_DIM, p, f, motion);
        let mut partner_past = slice(other, MOTION_DIM, 0, p, motion);
        let mut partner_future = slice(other, MOTION_DIM, p, f, motion);
        let mut tr_me = slice(me, TRAJ_DIM, 0, p + f, traj);
        let mut tr_other = slice(other, TRAJ_DIM, 0, p + f, traj);
        let mut continues_from = past[p.saturating_sub(1) * MOTION_DIM..].to_vec();
        if rest_start {
            rest_start::replace_past(self.rest_height, &mut past, &mut tr_me, p);
            rest_start::replace_past(self.rest_height, &mut partner_past, &mut tr_other, p);
        }

        let norm = match c.normalisation {
            NormalisationMode::None => Normalisation {
                yaw,
                ..Normalisation::IDENTITY
            },
            _ => {
                let last = (s + p).saturating_sub(1);
                let row = clip.persons[primary].motion_row(last);
                // Facing +Z: turn by minus the primary's facing there.
                let facing = if c.face_forward {
                    -row_yaw(clip.persons[primary].trajectory_row(last))
                } else {
                    0.0
                };
                Normalisation {
                    origin_x: f64::from(row[ROOT.start]),
                    origin_z: f64::from(row[ROOT.start + 2]),
                    yaw: facing + yaw,
                }
            }
        };
        let mut anchor: Vec<f32> = [me, other]
            .iter()
            .flat_map(|&q| clip.persons[q].trajectory_row(0).to_vec())
            .collect();
        // Normalised, then mirrored when drawn, each row set in one pass.
        for rows in [
            &mut past,
            &mut continues_from,
            &mut future,
            &mut partner_past,
            &mut partner_future,
        ] {
            norm.apply_motion(rows);
            if mirror {
                *rows = rows
                    .chunks_exact(MOTION_DIM)
                    .flat_map(|r| mirror_motion_row(r, &self.mirror_map))
                    .collect();
            }
        }
        for rows in [&mut tr_me, &mut tr_other, &mut anchor] {
            norm.apply_trajectory(rows);
            if mirror {
                *rows = rows
                    .chunks_exact(TRAJ_DIM)
                    .flat_map(mirror_trajectory_row)
                    .collect();
            }
        }

        let pair_rows = |from: usize, len: usize| -> Vec<f32> {
            (from..from + len)
                .flat_map(|t| {
                    tr_me[t * TRAJ_DIM..(t + 1) * TRAJ_DIM]
                        .iter()
                        .chain(&tr_other[t * TRAJ_DIM..(t + 1) * TRAJ_DIM])
                        .copied()
                })
                .collect()
        };
        let contacts = future
            .chunks_exact(MOTION_DIM)
            .flat_map(|r| [r[MOTION_DIM - 2], r[MOTION_DIM - 1]])
            .collect();

        WindowItem {
            trajectory: tr_me[p * TRAJ_DIM..].to_vec(),
            pair_trajectory_past: pair_rows(0, p),
            pair_trajectory_future: pair_rows(p, f),
            future,
            past,
            continues_from,
            partner_past,
            partner_future,
            speech: slice(me, SPEECH_DIM, p, f, speech),
            partner_speech: slice(other, SPEECH_DIM, p, f, speech),
            contacts,
            activity: self.activity[w.clip],
            pair_anchor: anchor,
            source: self.source,
            has_partner: pair,
            clip: w.clip,
            start: w.start,
            normalisation: norm,
        }
    }
}

/// A clip's activity level from its persons' trajectories at the data's 30 fps.
fn clip_level(clip: &ClipData) -> f32 {
    let paths: Vec<&[f32]> = clip
        .persons
        .iter()
        .map(|t| t.trajectory.as_slice())
        .collect();
    super::activity::clip_activity(&paths, 30.0)
}

/// Several window datasets mixed by weight (e.g. BEAT 0.3, InterAct++ 0.7; SPEC 3.3). Item
/// `i` of an epoch picks a source by weight and a window in it uniformly, from the stream
/// keyed by `(seed, epoch, i)`.
#[derive(Debug)]
pub struct MixedDataset {
    sources: Vec<(WindowDataset, f64)>,
    len: usize,
    seed: u64,
    epoch: AtomicU64,
}

impl MixedDataset {
    /// `len` items per epoch; weights need not sum to one. Empty sources are skipped.
    pub fn new(sources: Vec<(WindowDataset, f64)>, len: usize, seed: u64) -> MixedDataset {
        let sources = sources
            .into_iter()
            .filter(|(d, w)| !d.is_empty() && *w > 0.0)
            .collect();
        MixedDataset {
            sources,
            len,
            seed,
            epoch: AtomicU64::new(0),
        }
    }

    pub fn len(&self) -> usize {
        if self.sources.is_empty() { 0 } else { self.len }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn set_epoch(&self, epoch: u64) {
        self.epoch.store(epoch, Ordering::Relaxed);
    }

    pub fn get(&self, index: usize) -> Option<WindowItem> {
        if index >= self.len() {
            return None;
        }
        let epoch = self.epoch.load(Ordering::Relaxed);
        let mut rng = item_rng(self.seed, epoch, index as u64);
        let total: f64 = self.sources.iter().map(|(_, w)| w).sum();
        let mut pick = rng.random_range(0.0..total);
        let (ds, _) = self
            .sources
            .iter()
            .find(|(_, w)| {
                pick -= w;
                pick < 0.0
            })
            .unwrap_or_else(|| {
                self.sources
                    .last()
                    .expect("non-empty: len() is 0 otherwise")
            });
        let inner = rng.random_range(0..ds.len());
        ds.get_in_epoch(inner, epoch.wrapping_mul(31).wrapping_add(index as u64))
    }
}

#[cfg(test)]
mod tests;
