//! The auto-regressive two-person loop (SPEC 6, paper sec. 3.3), independent of where the
//! speech rows come from.
//!
//! Per window at frame `t` (the first frame not yet played):
//! 1. each person's input path `p` for frames `t .. t+F` from the [`TrajectorySource`] (the
//!    trajectory model runs once for both persons, its past their last P played root paths,
//!    its origin A's last position, or the given person's when one is given, each person's
//!    anchor the path row where its conversation started: its start);
//! 2. blending: `P_blend = alpha * p + (1 - alpha) * HFTE(p_self)` ([`crate::hfte`]), where
//!    `p_self` is the person's *self-predicted path*: the root path of the frames the previous
//!    window generated for `t ..` but did not play (the supplementary's "the rest 30 frames
//!    will be used as the control signal for the next clip generation"), extended by HFTE from
//!    its last P points to F frames. The first window has no such frames: its `p_self` is
//!    HFTE of the start's path. `alpha = 1` is the input path alone ("w/o blending").
//!    The pair constraints (dyad's addition, not in the paper; off with `min_distance = 0`
//!    and `leash = 0`, docs/runtime.md) then act on the blended paths: they are kept
//!    [`LoopConfig::min_distance`] apart ([`crate::pair::keep_apart`]); with the trajectory model, a pair that has wandered
//!    farther than [`LoopConfig::leash`] from where it started is given targets back
//!    ([`crate::pair::leash_targets`]) and its control paths step back
//!    ([`crate::pair::leash_paths`]); the generated frames get a last guard
//!    ([`crate::pair::guard_roots`]);
//! 3. the [`MotionStep`]: both persons' next F frames, each conditioned on the partner's last P
//!    played frames, each window turned so that its person faces +Z (see [`crate::step`] for
//!    why: the drift in tandem of issue 23);
//! 4. the first `play` frames (15 by default) are played: dead-blended at the seam
//!    ([`DeadBlend`]) and appended to the history that the next window's past is cut from;
//!    the other `F - play` are kept as the next window's `p_self`.
//!
//! Root paths are computed from the kept history with the data pipeline's causal smoothing
//! ([`dyad_data::dataset::trajectory::causal_smooth`]), so the path of a played frame is the one
//! training computes for the same frames.
//!
//! The T-pose start ([`Start::Rest`]) is a condition, not played motion, so the first window
//! is not blended from it (the output starts with the first generated frame, as in the
//! paper's evaluation); given start frames ([`Start::Frames`]) were played, so the seam to
//! them is blended.
//!
//! A person can be *given* instead of generated (the paper's Table 4): its played frames are
//! read from its rows, the other person reacts to them. Every window draws its noise from a
//! stream keyed by `(seed, window)`, so a run is a function of the seed and the inputs, however
//! the audio arrived.

use std::time::Instant;

/// Whose last position is the trajectory model's origin ([`TrajectoryStepInput::origin`]): the
/// given person when exactly one is given (it anchors the window), else A.
pub(crate) fn trajectory_origin(given: [bool; 2]) -> usize {
    match given {
        [false, true] => 1,
        _ => 0,
    }
}

use dyad_data::layout::{SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dead_blend::{DeadBlend, SeamMode};
use crate::error::RuntimeError;
use crate::floor::FloorGuard;
use crate::hfte::{blend, hfte};
use crate::latency::StepTiming;
use crate::path_seam::{PATH_SEAM, path_seam};
use crate::rows::{Placement, canonical_row, rest_row, root_path};
use crate::step::{MotionStep, MotionStepInput, TrajectoryStep, TrajectoryStepInput};
use crate::trajectory::{TrajectorySource, walk_to};

/// Frames of history kept per person beyond the model's past: at least the reach of the causal
/// path smoothing ([`dyad_data::dataset::trajectory::smoothing_reach`], 15 frames at the
/// default sigma), so a played frame's path is what the data pipeline computes for it.
const PATH_HISTORY: usize = 30;

/// How the first window's past is made.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// The T-pose repeated P times at each person's placement (the paper's evaluation).
    Rest([Placement; 2]),
    /// Given world-space frames per person (at least one each; the last P are used, the first
    /// repeated when there are fewer).
    Frames([Vec<Vec<f32>>; 2]),
}

impl Default for Start {
    fn default() -> Self {
        Start::Rest(Placement::facing_pair(1.5))
    }
}

/// Settings of the loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Frames played per window (SPEC 6: 15 of the 45 generated).
    pub play: usize,
    /// Dead blending at every seam (`frames = 0` turns it off).
    pub dead_blend: DeadBlend,
    /// Trajectory blending weight of the input path (1 = the input alone).
    pub alpha: f32,
    /// Root seed of every window's noise.
    pub seed: u64,
    /// Force a person's partner to the null tokens (no reaction to the other).
    pub partner_masked: [bool; 2],
    /// Replace a person's two speech groups by their null tokens (audio off).
    pub speech_masked: [bool; 2],
    /// Motion frame rate (30).
    pub fps: f64,
    /// Personal space: the two control paths are kept at least this many metres apart
    /// ([`crate::pair::keep_apart`]; 0 = off).
    pub min_distance: f64,
    /// The leash: the radius in metres about the pair's start midpoint beyond which the
    /// trajectory model is given targets back home ([`crate::pair::leash_targets`]; 0 = off).
    /// Only with the trajectory model and both persons generated.
    pub leash: f64,
    /// The path seam: the trajectory model's sampled path is moved to start where the
    /// person's own path continues (`p_self`'s first row), the offset fading out with a
    /// smoothstep over this many frames ([`crate::path_seam`]; 0 = off). Only with the trajectory
    /// model as the source.
    pub path_seam: usize,
    /// The floor guard: a generated frame whose lowest toe is below the floor is lifted onto
    /// it ([`crate::floor`]; dyad's addition, false = the paper's runtime).
    pub floor_guard: bool,
}

/// Walking speed (m/s) of the leash's steps home: at most this times a window's duration per
/// window.
pub const LEASH_SPEED: f64 = 0.5;

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            play: 15,
            // dyad's seam (`--seam dead` is the paper's): docs/runtime.md, "The offset seam".
            dead_blend: DeadBlend {
                frames: SeamMode::Offset.default_frames(),
                mode: SeamMode::Offset,
                ..DeadBlend::default()
            },
            alpha: 0.5,
            seed: 0,
            partner_masked: [false, false],
            speech_masked: [false, false],
            fps: 30.0,
            min_distance: 0.6,
            leash: 2.0,
            path_seam: PATH_SEAM,
            floor_guard: true,
        }
    }
}

/// The state of a two-person generation.
pub struct Generator {
    motion: MotionStep,
    trajectory_model: Option<TrajectoryStep>,
    source: TrajectorySource,
    config: LoopConfig,
    skeleton: Skeleton,
    activity_default: f32,
    /// Per person: the frames of a given (not generated) person, world space.
    given: [Option<Vec<Vec<f32>>>; 2],
    /// Per person: the last `P + PATH_HISTORY` played frames (the start frames first).
    history: [Vec<Vec<f32>>; 2],
    /// Per person: the previous window's generated frames that were not played (they cover
    /// the frames from `played` on): the source of the self-predicted path `p_self`.
    unplayed: [Vec<Vec<f32>>; 2],
    /// Per person: the floor guard's state (the last chunk's lift).
    floor: [FloorGuard; 2],
    /// Per person: the path row where its conversation started (its first start frame).
    anchor: [[f32; TRAJ_DIM]; 2],
    /// The last window's blended control paths `P_blend` (world space, `[F][8]` each).
    control: Option<[Vec<[f32; TRAJ_DIM]>; 2]>,
    /// Frames played so far.
    played: usize,
    window: u64,
    /// Whether the first window is dead-blended from the start frames.
    blend_start: bool,
    timings: Vec<StepTiming>,
}

fn window_rng(seed: u64, window: u64, stream: u64) -> ChaCha8Rng {
    // Well-spread, independent per window and stream.
    ChaCha8Rng::seed_from_u64(dyad_fs::seed::derive(seed, stream, window))
}

impl Generator {
    /// A generator at frame 0.
    ///
    /// `given[i]` holds person i's frames when it is given rather than generated (then its
    /// start is its first given frame). `activity_default` is used when the source is the
    /// trajectory model without an activity level.
    pub fn new(
        motion: MotionStep,
        trajectory_model: Option<TrajectoryStep>,
        source: TrajectorySource,
        config: LoopConfig,
        start: Start,
        given: [Option<Vec<Vec<f32>>>; 2],
        activity_default: f32,
    ) -> Result<Self, RuntimeError> {
        if config.play == 0 || config.play > motion.future_frames() {
            return Err(RuntimeError::Input(format!(
                "play = {} frames; it must be in 1..={} (the model generates {} frames per window)",
                config.play,
                motion.future_frames(),
                motion.future_frames()
            )));
        }
        for (name, value) in [
            ("min_distance", config.min_distance),
            ("leash", config.leash),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(RuntimeError::Input(format!(
                    "{name} = {value}; it must be a finite number of metres >= 0 (0 = off)"
                )));
            }
        }
        if !(0.0..=1.0).contains(&config.alpha) {
            return Err(RuntimeError::Input(format!(
                "alpha = {}; the trajectory blending weight must be in [0, 1]",
                config.alpha
            )));
        }
        if matches!(source, TrajectorySource::Model { .. }) && trajectory_model.is_none() {
            return Err(RuntimeError::Input(
                "the model has no trajectory model; give a trajectory file or targets instead (--trajectory <file> or --trajectory target)".into(),
            ));
        }
        if given.iter().all(Option::is_some) {
            return Err(RuntimeError::Input(
                "both persons are given: at least one must be generated".into(),
            ));
        }
        for (i, g) in given.iter().enumerate() {
            if g.as_ref().is_some_and(Vec::is_empty) {
                return Err(RuntimeError::Input(format!(
                    "the given motion of person {} has no frames",
                    ["A", "B"][i]
                )));
            }
        }
        let skeleton = Skeleton::mixamo();
        let p = motion.past_frames();
        let blend_start = matches!(start, Start::Frames(_));
        let starts: [Vec<Vec<f32>>; 2] = std::array::from_fn(|i| {
            if let Some(g) = &given[i] {
                return vec![g[0].clone()];
            }
            match &start {
                Start::Rest(places) => vec![rest_row(&skeleton, places[i])],
                Start::Frames(frames) => frames[i].iter().map(|r| canonical_row(r)).collect(),
            }
        });
        let mut history: [Vec<Vec<f32>>; 2] = [Vec::new(), Vec::new()];
        for (i, s) in starts.into_iter().enumerate() {
            if s.is_empty() {
                return Err(RuntimeError::Input(format!(
                    "the start frames of person {} are empty",
                    ["A", "B"][i]
                )));
            }
            let missing = p.saturating_sub(s.len());
            history[i] = std::iter::repeat_n(s[0].clone(), missing)
                .chain(s)
                .collect();
        }
        let anchor =
            std::array::from_fn(|i| root_path(&skeleton, std::slice::from_ref(&history[i][0]))[0]);
        Ok(Generator {
            motion,
            trajectory_model,
            source,
            config,
            skeleton,
            activity_default,
            given,
            history,
            unplayed: [Vec::new(), Vec::new()],
            floor: [FloorGuard::default(); 2],
            anchor,
            control: None,
            played: 0,
            window: 0,
            blend_start,
            timings: Vec::new(),
        })
    }

    /// Past frames P.
    pub fn past_frames(&self) -> usize {
        self.motion.past_frames()
    }

    /// Future frames F per window.
    pub fn future_frames(&self) -> usize {
        self.motion.future_frames()
    }

    /// Frames played so far.
    pub fn played(&self) -> usize {
        self.played
    }

    /// Per-window timings so far.
    pub fn timings(&self) -> &[StepTiming] {
        &self.timings
    }

    /// The settings.
    pub fn config(&self) -> &LoopConfig {
        &self.config
    }

    /// The last window's blended control paths `P_blend` per person (world space, `[F][8]`),
    /// `None` before the first window.
    pub fn control(&self) -> Option<&[Vec<[f32; TRAJ_DIM]>; 2]> {
        self.control.as_ref()
    }

    /// Per person: the previous window's generated frames that were not played (world space),
    /// the next window's self-predicted path.
    pub fn unplayed(&self) -> &[Vec<Vec<f32>>; 2] {
        &self.unplayed
    }

    /// Per person: the path row where its conversation started (world space).
    pub fn anchor(&self) -> &[[f32; TRAJ_DIM]; 2] {
        &self.anchor
    }

    fn past(&self, person: usize) -> &[Vec<f32>] {
        let h = &self.history[person];
        &h[h.len() - self.past_frames()..]
    }

    /// The last P played root paths of a person (smoothed over the kept history).
    fn past_path(&self, person: usize) -> Vec<[f32; TRAJ_DIM]> {
        let path = root_path(&self.skeleton, &self.history[person]);
        path[path.len() - self.past_frames()..].to_vec()
    }

    /// The self-predicted path `p_self` of a person for frames `played .. played + F` (module
    /// docs, step 2): the path of the previous window's unplayed frames (continuing the played
    /// history, so the smoothing reads the same frames training would), extended by HFTE
    /// from its last P points; HFTE of the played `past_path` when there are none.
    fn self_path(&self, person: usize, past_path: &[[f32; TRAJ_DIM]]) -> Vec<[f32; TRAJ_DIM]> {
        let (p, f) = (self.past_frames(), self.future_frames());
        let unplayed = &self.unplayed[person];
        if unplayed.is_empty() {
            return hfte(past_path, f);
        }
        let rows: Vec<Vec<f32>> = self.history[person]
            .iter()
            .chain(unplayed)
            .cloned()
            .collect();
        let path = root_path(&self.skeleton, &rows);
        let own = &path[path.len() - unplayed.len()..];
        let n = own.len().min(f);
        let mut out = own[..n].to_vec();
        if n < f {
            let end = path.len() - (own.len() - n);
            out.extend(hfte(&path[end.saturating_sub(p)..end], f - n));
        }
        out
    }

    fn input_paths(
        &self,
        speech: [&[f32]; 2],
        past_paths: &[Vec<[f32; TRAJ_DIM]>; 2],
    ) -> Result<[Vec<[f32; TRAJ_DIM]>; 2], RuntimeError> {
        let f = self.future_frames();
        let t = self.played;
        match &self.source {
            TrajectorySource::Model { activity, target } => {
                let model = self
                    .trajectory_model
                    .as_ref()
                    .expect("checked in Generator::new");
                let mut rng = window_rng(self.config.seed, self.window, 1);
                let target = if self.given.iter().any(Option::is_some) {
                    *target
                } else {
                    crate::pair::leash_targets(
                        &self.anchor,
                        past_paths.each_ref().map(|p| p[p.len() - 1]),
                        *target,
                        self.config.leash,
                        LEASH_SPEED * f as f64 / self.config.fps,
                    )
                };
                model.run(
                    &TrajectoryStepInput {
                        past: [&past_paths[0], &past_paths[1]],
                        speech,
                        activity: activity.unwrap_or(self.activity_default),
                        anchor: self.anchor,
                        target,
                        origin: trajectory_origin([
                            self.given[0].is_some(),
                            self.given[1].is_some(),
                        ]),
                    },
                    &mut rng,
                )
            }
            TrajectorySource::File(keys) => Ok(std::array::from_fn(|i| {
                (1..=f)
                    .map(|k| keys[i].at((t + k - 1) as f64 / self.config.fps))
                    .collect()
            })),
            TrajectorySource::Target { target, speed } => Ok(std::array::from_fn(|i| {
                let last = past_paths[i][past_paths[i].len() - 1];
                let from = (
                    f64::from(last[0]),
                    f64::from(last[1]),
                    dyad_data::dataset::trajectory::row_yaw(&last),
                );
                walk_to(from, target[i], speed / self.config.fps, f)
            })),
            TrajectorySource::Given(paths) => Ok(std::array::from_fn(|i| {
                let rows = &paths[i];
                (t..t + f)
                    .map(|k| rows[k.min(rows.len().saturating_sub(1))])
                    .collect()
            })),
        }
    }

    /// The pair's last guard ([`crate::pair::guard_roots`]) on both persons' rows of a
    /// window (world space); a given person's rows take part unmoved.
    fn guard(&self, rows: &mut [Vec<Vec<f32>>; 2]) {
        let home = (
            0.5 * f64::from(self.anchor[0][0] + self.anchor[1][0]),
            0.5 * f64::from(self.anchor[0][1] + self.anchor[1][1]),
        );
        let [a, b] = rows;
        crate::pair::guard_roots(
            [a, b],
            [self.given[0].is_none(), self.given[1].is_none()],
            home,
            self.config.min_distance,
            self.config.leash,
        );
    }

    /// Runs one window on `speech` (each person's rows for frames `t .. t+F`, flattened
    /// `[F * 29]`) and plays `frames` of it (at most `play`). Returns the played frames of both
    /// persons, world space.
    ///
    /// # Shapes
    /// - speech: 2 x `[F * 29]`
    /// - output: 2 x `[frames][395]`
    pub fn step(
        &mut self,
        speech: [&[f32]; 2],
        frames: usize,
    ) -> Result<[Vec<Vec<f32>>; 2], RuntimeError> {
        let f = self.future_frames();
        let frames = frames.min(self.config.play);
        for (i, s) in speech.iter().enumerate() {
            if s.len() != f * SPEECH_DIM {
                return Err(RuntimeError::Input(format!(
                    "person {}: {} speech values for a window of {f} frames (needs {})",
                    ["A", "B"][i],
                    s.len(),
                    f * SPEECH_DIM
                )));
            }
        }
        let began = Instant::now();
        let past_paths = [self.past_path(0), self.past_path(1)];
        let input = self.input_paths(speech, &past_paths)?;
        let trajectory_seconds = began.elapsed().as_secs_f64();
        let mut input = input;
        let own: [Vec<[f32; TRAJ_DIM]>; 2] =
            std::array::from_fn(|i| self.self_path(i, &past_paths[i]));
        if matches!(self.source, TrajectorySource::Model { .. }) {
            for (path, own) in input.iter_mut().zip(&own) {
                path_seam(path, &own[0], self.config.path_seam);
            }
        }
        let mut blended: [Vec<[f32; TRAJ_DIM]>; 2] =
            std::array::from_fn(|i| blend(&input[i], &own[i], self.config.alpha));
        let leashed = matches!(self.source, TrajectorySource::Model { .. })
            && self.given.iter().all(Option::is_none);
        if leashed {
            crate::pair::leash_paths(
                &mut blended,
                &self.anchor,
                past_paths.each_ref().map(|p| p[p.len() - 1]),
                self.config.leash,
                LEASH_SPEED * f as f64 / self.config.fps,
            );
        }
        crate::pair::keep_apart(
            &mut blended,
            [self.given[0].is_none(), self.given[1].is_none()],
            self.config.min_distance,
        );
        let facing = past_paths
            .each_ref()
            .map(|path| dyad_data::dataset::trajectory::row_yaw(&path[path.len() - 1]));
        let generate = [self.given[0].is_none(), self.given[1].is_none()];
        let mut rngs = [
            window_rng(self.config.seed, self.window, 2),
            window_rng(self.config.seed, self.window, 3),
        ];
        let out = self.motion.run(
            &MotionStepInput {
                past: [self.past(0), self.past(1)],
                speech,
                trajectory: [&blended[0], &blended[1]],
                facing,
                generate,
                partner_masked: self.config.partner_masked,
                speech_masked: self.config.speech_masked,
            },
            &mut rngs,
        )?;
        // Both persons' rows of the window: generated, or the given person's own.
        let mut rows: [Vec<Vec<f32>>; 2] = [Vec::new(), Vec::new()];
        for (i, generated) in out.into_iter().enumerate() {
            rows[i] = match (generated, &self.given[i]) {
                (Some(rows), _) => rows,
                (None, Some(g)) => (self.played..self.played + f)
                    .map(|k| canonical_row(&g[k.min(g.len() - 1)]))
                    .collect(),
                (None, None) => unreachable!("a person is either generated or given"),
            };
        }
        self.guard(&mut rows);
        // The floor guard before the seam: the seam then joins the lifted chunk to the lifted
        // frames played before it.
        if self.config.floor_guard {
            crate::floor::lift_chunks(&mut self.floor, &self.skeleton, &mut rows, generate, frames);
        }
        let mut played: [Vec<Vec<f32>>; 2] = std::array::from_fn(|i| {
            let rest = rows[i].split_off(frames);
            if generate[i] {
                self.unplayed[i] = rest;
            }
            std::mem::take(&mut rows[i])
        });
        for (i, clip) in played.iter_mut().enumerate() {
            if generate[i] {
                let h = &self.history[i];
                let (a, b) = (&h[h.len() - 2.min(h.len())], &h[h.len() - 1]);
                // The T-pose start is a condition, not played motion: the output starts with
                // the first generated frame, as in the paper's evaluation. Given start frames
                // were played, so the seam to them is blended.
                if self.window > 0 || self.blend_start {
                    self.config.dead_blend.apply([a, b], clip);
                }
            }
        }
        // Dead blending moved the seam's frames: the guard once more on what is played.
        self.guard(&mut played);
        let keep = self.past_frames() + PATH_HISTORY;
        for (h, clip) in self.history.iter_mut().zip(&played) {
            h.extend(clip.iter().cloned());
            if h.len() > keep {
                h.drain(..h.len() - keep);
            }
        }
        self.control = Some(blended);
        let seconds = began.elapsed().as_secs_f64();
        self.timings.push(StepTiming {
            window: self.window,
            start_frame: self.played,
            played_frames: frames,
            compute_seconds: seconds,
            trajectory_seconds,
            played_seconds: frames as f64 / self.config.fps,
        });
        self.played += frames;
        self.window += 1;
        Ok(played)
    }
}

#[cfg(test)]
mod tests {
    use super::trajectory_origin;

    #[test]
    fn the_given_person_anchors_the_trajectory_window() {
        // Both generated: A, as before. One given: that one, whichever it is.
        assert_eq!(trajectory_origin([false, false]), 0);
        assert_eq!(trajectory_origin([true, false]), 0);
        assert_eq!(trajectory_origin([false, true]), 1);
    }
}
