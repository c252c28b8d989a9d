//! What the metrics read: world joint positions per frame, per person, plus that person's audio
//! beats.
//!
//! Every metric works on decoded motion, never on model features, so generated and ground-truth
//! motion (from files or from memory) go through one definition: a [`JointPositions`] is
//! `frames x joints` world positions in metres (Y up, floor at y = 0) on a known
//! [`Skeleton`] (the 65-joint rig in practice) at a frame rate (30 fps in practice). A
//! [`PersonSample`] adds the audio beats (onset frames) and the voice activity of the speech
//! that drove it; a
//! [`ClipSample`] is one clip of one or two persons.

use dyad_data::motion::Motion;
use dyad_data::rotation::Vec3;

/// World joint positions of one person: `frames x joints`, frame-major, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPositions {
    joints: usize,
    fps: f64,
    values: Vec<Vec3>,
}

impl JointPositions {
    /// From frame-major positions (`values.len() == frames * joints`).
    ///
    /// # Panics
    /// If `joints == 0`, `values.len()` is not a multiple of `joints` or `fps` is not positive
    /// (programming errors: callers build these from a skeleton and a clip).
    pub fn new(joints: usize, fps: f64, values: Vec<Vec3>) -> Self {
        assert!(joints > 0, "a pose has at least one joint");
        assert_eq!(
            values.len() % joints,
            0,
            "whole frames of `joints` positions"
        );
        assert!(fps.is_finite() && fps > 0.0, "positive frame rate");
        Self {
            joints,
            fps,
            values,
        }
    }

    /// From per-frame rows (`[frames][joints]`, as [`Motion::world_positions`] returns).
    pub fn from_frames(joints: usize, fps: f64, frames: &[Vec<Vec3>]) -> Self {
        let values = frames
            .iter()
            .flat_map(|f| {
                assert_eq!(f.len(), joints, "every frame has one position per joint");
                f.iter().copied()
            })
            .collect();
        Self::new(joints, fps, values)
    }

    /// World positions of every frame of a clip (forward kinematics on its own skeleton).
    pub fn from_motion(motion: &Motion) -> Self {
        Self::from_frames(
            motion.skeleton().len(),
            motion.fps(),
            &motion.world_positions(),
        )
    }

    pub fn frames(&self) -> usize {
        self.values.len() / self.joints
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Seconds covered, `frames / fps`.
    pub fn duration(&self) -> f64 {
        self.frames() as f64 / self.fps
    }

    /// Positions of frame `f`, one per joint.
    pub fn frame(&self, f: usize) -> &[Vec3] {
        &self.values[f * self.joints..(f + 1) * self.joints]
    }

    /// Position of joint `j` at frame `f`.
    pub fn at(&self, f: usize, j: usize) -> Vec3 {
        self.values[f * self.joints + j]
    }

    /// Frames `start..end` (clamped to the clip).
    pub fn slice(&self, start: usize, end: usize) -> JointPositions {
        let end = end.min(self.frames());
        let start = start.min(end);
        Self::new(
            self.joints,
            self.fps,
            self.values[start * self.joints..end * self.joints].to_vec(),
        )
    }

    pub fn is_finite(&self) -> bool {
        self.values.iter().all(|v| v.is_finite())
    }
}

/// One person of a clip: motion plus the audio beats (onset frames, at the motion's frame rate)
/// and the voice activity of the speech that belongs to it.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonSample {
    pub positions: JointPositions,
    /// Frame indices of audio onsets (whole-clip librosa `onset_detect`,
    /// [`crate::metrics::beat_align::audio_beats`]), ascending.
    pub audio_beats: Vec<usize>,
    /// Per motion frame: whether the own voice is active
    /// ([`crate::metrics::quality::voice::voice_activity`]). Frames past its end count as
    /// unknown (the speak/listen figures skip them).
    pub voice: Vec<bool>,
}

impl PersonSample {
    /// A person from a decoded clip and its speech (mono samples at any rate), as `dyad eval`
    /// has them in memory: forward kinematics for the positions, onset detection
    /// ([`crate::metrics::beat_align::audio_beats`]) for the beats and the WAV energy
    /// ([`crate::metrics::quality::voice::voice_activity`]) for the voice activity, at the
    /// clip's frame rate (rounded to whole frames per second; metrics run at 30 fps). Files go
    /// the same way through [`crate::files`].
    pub fn from_motion(
        motion: &Motion,
        samples: &[f32],
        sample_rate: u32,
    ) -> Result<PersonSample, dyad_data::audio::AudioError> {
        let positions = JointPositions::from_motion(motion);
        let fps = motion.fps().round().max(1.0) as u32;
        let frames = positions.frames();
        let audio_beats =
            crate::metrics::beat_align::audio_beats(samples, sample_rate, fps, frames)?;
        let voice =
            crate::metrics::quality::voice::voice_activity(samples, sample_rate, fps, frames)?;
        Ok(PersonSample {
            positions,
            audio_beats,
            voice,
        })
    }
}

/// One clip: one person (single-person data) or two (`persons[0]` = A, `persons[1]` = B).
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSample {
    pub name: String,
    pub persons: Vec<PersonSample>,
}

impl ClipSample {
    /// Whether the clip has two persons (the interaction metrics read only those).
    pub fn is_pair(&self) -> bool {
        self.persons.len() == 2
    }
}
