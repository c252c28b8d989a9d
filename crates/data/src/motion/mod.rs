//! [`Motion`]: a clip on a skeleton — local joint rotations and a root translation per frame,
//! at a frame rate. The working form between files (BVH) and features.
//!
//! Data flow: `bvh::read` -> [`Motion::from_bvh`] (Euler channels -> quaternions, units scaled
//! to metres) -> [`crate::resample::resample`] (to 30 fps) -> [`crate::retarget`] (onto the
//! 65-joint rig) -> features. [`Motion::to_bvh`] writes any motion back out.

mod bvh_io;

use crate::fk::{self, Pose};
use crate::rotation::{Quat, Vec3};
use crate::skeleton::Skeleton;

pub use bvh_io::{MotionBvhError, UnitGuess, guess_unit};

/// Why motion data is not a valid clip.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    #[error("frame rate must be positive and finite, got {0}")]
    BadFps(f64),
    #[error("expected {expected} rotations ({frames} frames x {joints} joints), got {got}")]
    RotationCount {
        expected: usize,
        frames: usize,
        joints: usize,
        got: usize,
    },
    #[error("expected {expected} per-frame joint translations, got {got}")]
    TranslationCount { expected: usize, got: usize },
    #[error("non-finite value at frame {frame} (joint `{joint}`)")]
    NonFinite { frame: usize, joint: String },
}

/// A clip: `num_frames x skeleton.len()` local rotations (row-major by frame), one root
/// translation per frame (metres), and optionally per-frame local offsets for every joint
/// (only for sources whose non-root joints carry position channels).
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    skeleton: Skeleton,
    fps: f64,
    rotations: Vec<Quat>,
    root: Vec<Vec3>,
    translations: Option<Vec<Vec3>>,
}

impl Motion {
    /// Builds a clip from per-frame rotations (`frames * joints`, frame-major) and root
    /// translations; rotations are normalised.
    pub fn new(
        skeleton: Skeleton,
        fps: f64,
        rotations: Vec<Quat>,
        root: Vec<Vec3>,
    ) -> Result<Self, MotionError> {
        Self::with_translations(skeleton, fps, rotations, root, None)
    }

    /// Like [`Motion::new`] with per-frame local offsets of every joint (`frames * joints`).
    pub fn with_translations(
        skeleton: Skeleton,
        fps: f64,
        mut rotations: Vec<Quat>,
        root: Vec<Vec3>,
        translations: Option<Vec<Vec3>>,
    ) -> Result<Self, MotionError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(MotionError::BadFps(fps));
        }
        let (frames, joints) = (root.len(), skeleton.len());
        if rotations.len() != frames * joints {
            return Err(MotionError::RotationCount {
                expected: frames * joints,
                frames,
                joints,
                got: rotations.len(),
            });
        }
        if let Some(t) = &translations
            && t.len() != frames * joints
        {
            return Err(MotionError::TranslationCount {
                expected: frames * joints,
                got: t.len(),
            });
        }
        for f in 0..frames {
            let bad = (0..joints).find(|&j| {
                !rotations[f * joints + j].is_finite()
                    || translations
                        .as_ref()
                        .is_some_and(|t| !t[f * joints + j].is_finite())
            });
            if let Some(j) = bad {
                return Err(MotionError::NonFinite {
                    frame: f,
                    joint: skeleton.name(j).to_string(),
                });
            }
            if !root[f].is_finite() {
                return Err(MotionError::NonFinite {
                    frame: f,
                    joint: skeleton.name(0).to_string(),
                });
            }
        }
        for q in &mut rotations {
            *q = q.normalize();
        }
        Ok(Self {
            skeleton,
            fps,
            rotations,
            root,
            translations,
        })
    }

    /// `frames` frames of the rest pose (identity rotations, the root at its rest offset).
    pub fn rest(skeleton: Skeleton, fps: f64, frames: usize) -> Result<Self, MotionError> {
        let rotations = vec![Quat::IDENTITY; frames * skeleton.len()];
        let root = vec![skeleton.offset(0); frames];
        Self::new(skeleton, fps, rotations, root)
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    pub fn fps(&self) -> f64 {
        self.fps
    }

    pub fn num_frames(&self) -> usize {
        self.root.len()
    }

    pub fn is_empty(&self) -> bool {
        self.root.is_empty()
    }

    /// Seconds from the first to one frame past the last frame (`frames / fps`).
    pub fn duration(&self) -> f64 {
        self.num_frames() as f64 / self.fps
    }

    /// Local rotations of frame `f`, one per joint.
    pub fn rotations(&self, f: usize) -> &[Quat] {
        let n = self.skeleton.len();
        &self.rotations[f * n..(f + 1) * n]
    }

    /// All local rotations, frame-major.
    pub fn all_rotations(&self) -> &[Quat] {
        &self.rotations
    }

    pub fn root(&self, f: usize) -> Vec3 {
        self.root[f]
    }

    pub fn roots(&self) -> &[Vec3] {
        &self.root
    }

    /// Per-frame local offsets of frame `f`, when the clip has them.
    pub fn translations(&self, f: usize) -> Option<&[Vec3]> {
        let n = self.skeleton.len();
        self.translations.as_ref().map(|t| &t[f * n..(f + 1) * n])
    }

    /// World pose of frame `f`.
    pub fn pose(&self, f: usize) -> Pose {
        match self.translations(f) {
            Some(t) => {
                fk::forward_kinematics_with(&self.skeleton, self.rotations(f), self.root[f], |j| {
                    t[j]
                })
            }
            None => fk::forward_kinematics(&self.skeleton, self.rotations(f), self.root[f]),
        }
    }

    /// World positions of every frame: `[frames][joints]`.
    pub fn world_positions(&self) -> Vec<Vec<Vec3>> {
        (0..self.num_frames())
            .map(|f| self.pose(f).positions)
            .collect()
    }

    /// Frames `range` as a new clip.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Motion {
        let n = self.skeleton.len();
        let r = range.start.min(self.num_frames())..range.end.min(self.num_frames());
        Motion {
            skeleton: self.skeleton.clone(),
            fps: self.fps,
            rotations: self.rotations[r.start * n..r.end * n].to_vec(),
            root: self.root[r.clone()].to_vec(),
            translations: self
                .translations
                .as_ref()
                .map(|t| t[r.start * n..r.end * n].to_vec()),
        }
    }

    /// Decomposes into `(skeleton, fps, rotations, root, translations)`.
    pub fn into_parts(self) -> (Skeleton, f64, Vec<Quat>, Vec<Vec3>, Option<Vec<Vec3>>) {
        (
            self.skeleton,
            self.fps,
            self.rotations,
            self.root,
            self.translations,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates_counts_fps_and_values() {
        let s = Skeleton::mixamo();
        let n = s.len();
        assert!(matches!(
            Motion::rest(s.clone(), 0.0, 2),
            Err(MotionError::BadFps(_))
        ));
        let err = Motion::new(
            s.clone(),
            30.0,
            vec![Quat::IDENTITY; n],
            vec![Vec3::ZERO; 2],
        )
        .unwrap_err();
        assert!(matches!(err, MotionError::RotationCount { .. }));
        let mut rots = vec![Quat::IDENTITY; 2 * n];
        rots[n + 10].x = f64::NAN;
        let err = Motion::new(s.clone(), 30.0, rots, vec![Vec3::ZERO; 2]).unwrap_err();
        assert_eq!(
            err,
            MotionError::NonFinite {
                frame: 1,
                joint: s.name(10).to_string()
            }
        );
    }

    #[test]
    fn rest_clip_poses_are_the_rest_pose() {
        let s = Skeleton::mixamo();
        let m = Motion::rest(s.clone(), 30.0, 3).unwrap();
        assert_eq!(m.num_frames(), 3);
        assert!((m.duration() - 0.1).abs() < 1e-12);
        assert_eq!(m.pose(2), fk::forward_kinematics_rest(&s));
        assert_eq!(m.slice(1..10).num_frames(), 2);
    }
}
