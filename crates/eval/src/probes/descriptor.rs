//! How different two motions of one person are, as the probes measure it: the upper body's
//! pose in the body's own frame, so that where the person stands and which way it faces do
//! not count (a probe asks whether the gestures change, and two clips place their persons
//! anywhere).
//!
//! Descriptor of a frame: for each of the 11 upper-body joints of BA
//! ([`Skeleton::upper_body`]), its offset from the root, turned about +y by minus the body's
//! heading (the facing of [`crate::metrics::quality::facing`]: the floor direction of
//! `(LeftUpLeg - RightUpLeg) x y`). Distance of two motions: over their common frames, the mean
//! of the RMS over joints of the descriptors' difference, metres.

use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;

use crate::error::MetricError;
use crate::metrics::{joints_by_name, root_joint};
use crate::positions::JointPositions;

/// Per frame, the heading-aligned root-relative upper-body offsets (module docs).
pub fn pose_descriptor(
    skeleton: &Skeleton,
    clip: &JointPositions,
) -> Result<Vec<Vec<Vec3>>, MetricError> {
    let hips = joints_by_name("probe pose", skeleton, &["LeftUpLeg", "RightUpLeg"])?;
    let joints = skeleton.upper_body();
    let root = root_joint(skeleton);
    Ok((0..clip.frames())
        .map(|f| {
            let forward = (clip.at(f, hips[0]) - clip.at(f, hips[1])).cross(Vec3::Y);
            let yaw = forward.x.atan2(forward.z);
            let turn = Quat::from_axis_angle(Vec3::Y, -yaw);
            joints
                .iter()
                .map(|&j| turn.rotate(clip.at(f, j) - clip.at(f, root)))
                .collect()
        })
        .collect())
}

/// The pose distance of two motions of one person (module docs), metres; an error when they
/// share no frame.
pub fn pose_distance(
    skeleton: &Skeleton,
    a: &JointPositions,
    b: &JointPositions,
) -> Result<f64, MetricError> {
    let (da, db) = (pose_descriptor(skeleton, a)?, pose_descriptor(skeleton, b)?);
    let n = da.len().min(db.len());
    if n == 0 {
        return Err(MetricError::TooFew {
            metric: "probe pose distance",
            what: "common frames",
            need: 1,
            got: 0,
        });
    }
    let total: f64 = da
        .iter()
        .zip(&db)
        .map(|(x, y)| {
            let sq: f64 = x.iter().zip(y).map(|(p, q)| (*p - *q).norm_squared()).sum();
            (sq / x.len() as f64).sqrt()
        })
        .sum();
    Ok(total / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{placed, posed};

    #[test]
    fn placement_does_not_count_and_a_hand_offset_does() {
        let rig = Skeleton::mixamo();
        let here = placed(&rig, 20, |_| (0.0, 0.0, 0.0));
        let there = placed(&rig, 20, |f| (2.0, -1.0 + 0.01 * f as f64, 1.3));
        assert!(pose_distance(&rig, &here, &there).unwrap() < 1e-9);
        // Both hands 10 cm higher: 2 of the 11 joints move 0.1 m, RMS 0.1 sqrt(2 / 11).
        let hands = [rig.index_of("LeftHand"), rig.index_of("RightHand")];
        let raised = posed(&rig, 20, |_, j, p| {
            if hands.contains(&Some(j)) {
                p + Vec3::new(0.0, 0.1, 0.0)
            } else {
                p
            }
        });
        let d = pose_distance(&rig, &here, &raised).unwrap();
        assert!((d - 0.1 * (2.0f64 / 11.0).sqrt()).abs() < 1e-9, "{d}");
        // Only the common frames count.
        assert!((pose_distance(&rig, &here.slice(0, 5), &raised).unwrap() - d).abs() < 1e-12);
        assert!(pose_distance(&rig, &here.slice(0, 0), &raised).is_err());
    }
}
