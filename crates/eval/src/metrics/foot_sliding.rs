//! Foot sliding (Foot.Slid): how far feet move horizontally while they should be planted.

use dyad_data::skeleton::Skeleton;

use super::{check_clips, joints_by_name};
use crate::error::MetricError;
use crate::positions::JointPositions;

/// The joints checked for sliding (SPEC 7).
pub const FOOT_JOINTS: [&str; 4] = ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"];

/// Height above the floor (y = 0) below which a foot joint is in contact, metres (the paper's
/// 3 cm).
pub const CONTACT_HEIGHT: f64 = 0.03;

/// Sum of horizontal displacements (m) and the number of (joint, frame) pairs in contact.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SlidingSum {
    pub displacement: f64,
    pub contacts: usize,
}

impl SlidingSum {
    /// Mean displacement per contact pair. Without a single contact pair there is nothing to
    /// measure (feet that never touch the floor do not "slide 0"): an error, so that scoring
    /// lists Foot.Slid as skipped instead of reporting a perfect value.
    pub fn mean(self) -> Result<f64, MetricError> {
        if self.contacts == 0 {
            Err(MetricError::TooFew {
                metric: "Foot.Slid",
                what: "foot-joint frames in contact (below 0.03 m in two consecutive frames)",
                need: 1,
                got: 0,
            })
        } else {
            Ok(self.displacement / self.contacts as f64)
        }
    }
}

impl std::ops::Add for SlidingSum {
    type Output = SlidingSum;

    fn add(self, o: SlidingSum) -> SlidingSum {
        SlidingSum {
            displacement: self.displacement + o.displacement,
            contacts: self.contacts + o.contacts,
        }
    }
}

/// Sliding of one person: over the foot joints and frames `f` where the joint's height is
/// below [`CONTACT_HEIGHT`] at both `f` and `f + 1`, the horizontal (x, z) displacement from
/// `f` to `f + 1`.
pub fn sliding_sum(skeleton: &Skeleton, clip: &JointPositions) -> Result<SlidingSum, MetricError> {
    let feet = joints_by_name("Foot.Slid", skeleton, &FOOT_JOINTS)?;
    let mut s = SlidingSum::default();
    for f in 1..clip.frames() {
        for &j in &feet {
            let (p, q) = (clip.at(f - 1, j), clip.at(f, j));
            if p.y < CONTACT_HEIGHT && q.y < CONTACT_HEIGHT {
                let d = q - p;
                s.displacement += (d.x * d.x + d.z * d.z).sqrt();
                s.contacts += 1;
            }
        }
    }
    Ok(s)
}

/// **Foot.Slid** (paper sec. 4): the mean horizontal displacement per frame of the foot joints
/// (LeftFoot, RightFoot, LeftToeBase, RightToeBase), pooled over every (joint, frame) pair of
/// every person of every clip where the joint is in contact (height above the floor < 0.03 m
/// in both consecutive frames, [`sliding_sum`]). An error ([`MetricError::TooFew`]) when no
/// foot joint is ever in contact: there is nothing to measure, and 0 would read as perfect.
///
/// Unit: m/frame. Direction: lower is better.
pub fn foot_sliding(skeleton: &Skeleton, clips: &[&JointPositions]) -> Result<f64, MetricError> {
    check_clips("Foot.Slid", skeleton, clips.iter().copied())?;
    let mut total = SlidingSum::default();
    for c in clips {
        total = total + sliding_sum(skeleton, c)?;
    }
    total.mean()
}
