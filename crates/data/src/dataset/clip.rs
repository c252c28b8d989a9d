//! Prepared clips: per person, frame-aligned feature rows at 30 fps — motion
//! ([`crate::layout::MOTION_DIM`]), speech ([`crate::layout::SPEECH_DIM`]) and trajectory
//! ([`crate::layout::TRAJ_DIM`]) — in one shared world frame (root x/z and trajectory
//! positions absolute; normalisation happens per window).

use crate::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};

/// Which split a clip belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    /// Parses BEAT's `train_test_split.csv` values (`train`, `val`, `test`, also `additional`
    /// as train).
    pub fn parse(s: &str) -> Option<Split> {
        match s.trim().to_ascii_lowercase().as_str() {
            "train" | "additional" => Some(Split::Train),
            "val" | "valid" | "validation" => Some(Split::Val),
            "test" => Some(Split::Test),
            _ => None,
        }
    }
}

/// One person's rows; every vector holds `frames * width` values, frame-major.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonTrack {
    pub motion: Vec<f32>,
    pub speech: Vec<f32>,
    pub trajectory: Vec<f32>,
}

impl PersonTrack {
    pub fn frames(&self) -> usize {
        self.motion.len() / MOTION_DIM
    }

    pub fn motion_row(&self, f: usize) -> &[f32] {
        &self.motion[f * MOTION_DIM..(f + 1) * MOTION_DIM]
    }

    pub fn speech_row(&self, f: usize) -> &[f32] {
        &self.speech[f * SPEECH_DIM..(f + 1) * SPEECH_DIM]
    }

    pub fn trajectory_row(&self, f: usize) -> &[f32] {
        &self.trajectory[f * TRAJ_DIM..(f + 1) * TRAJ_DIM]
    }

    /// Whether all three streams hold the same number of frames.
    pub fn is_consistent(&self) -> bool {
        let f = self.frames();
        self.motion.len() == f * MOTION_DIM
            && self.speech.len() == f * SPEECH_DIM
            && self.trajectory.len() == f * TRAJ_DIM
    }
}

/// A prepared clip: one person (BEAT-style) or two (a conversation).
#[derive(Debug, Clone, PartialEq)]
pub struct ClipData {
    pub name: String,
    pub split: Split,
    pub persons: Vec<PersonTrack>,
}

impl ClipData {
    pub fn frames(&self) -> usize {
        self.persons.first().map_or(0, PersonTrack::frames)
    }
}
