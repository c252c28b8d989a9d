//! Root-relative pose features and the Frechet pose distance (FPD).
//!
//! Pose feature of one frame: every joint's world position minus the root's position at that
//! frame, `joints x 3` values in metres (orientation kept: the body's facing is part of the
//! pose). On the 65-joint rig that is 195 values, three of them (the root itself) always 0.

use dyad_data::skeleton::Skeleton;

use super::{check_clips, root_joint};
use crate::error::MetricError;
use crate::frechet::{FeatureRows, Moments, frechet_distance};
use crate::positions::JointPositions;

/// Root-relative joint positions of every frame: `[frames, joints * 3]`, metres.
pub fn pose_features(skeleton: &Skeleton, clip: &JointPositions) -> FeatureRows {
    let root = root_joint(skeleton);
    let mut rows = FeatureRows::new(clip.joints() * 3);
    let mut row = vec![0.0; clip.joints() * 3];
    for f in 0..clip.frames() {
        let r = clip.at(f, root);
        for (j, p) in clip.frame(f).iter().enumerate() {
            let d = *p - r;
            row[3 * j..3 * j + 3].copy_from_slice(&d.to_array());
        }
        rows.push(&row);
    }
    rows
}

/// **FPD** (Frechet pose distance, BEAT / paper sec. 4): the Frechet distance
/// ([`crate::frechet`]) between Gaussian fits of the root-relative pose features
/// ([`pose_features`]) of every frame of `generated` and of `reference`, each pooled over all
/// characters (every person of every clip).
///
/// Unit: m². Direction: lower is better (0 for identical sets).
pub fn fpd(
    skeleton: &Skeleton,
    generated: &[&JointPositions],
    reference: &[&JointPositions],
) -> Result<f64, MetricError> {
    const NAME: &str = "FPD";
    check_clips(NAME, skeleton, generated.iter().chain(reference).copied())?;
    let fit = |clips: &[&JointPositions]| {
        let mut m = Moments::new(skeleton.len() * 3);
        for c in clips {
            m.add(&pose_features(skeleton, c));
        }
        m.gaussian(NAME)
    };
    frechet_distance(NAME, &fit(generated)?, &fit(reference)?)
}
