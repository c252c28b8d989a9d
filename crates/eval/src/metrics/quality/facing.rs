//! Facing the partner: does each person's body point at the other?
//!
//! A person's facing at a frame is the floor direction `(LeftUpLeg - RightUpLeg) x (0, 1, 0)`
//! (perpendicular to the hips, pointing forward: +z in the rest pose; the facing the
//! trajectory pipeline stores, `dyad_data::dataset::trajectory`), the direction to the
//! partner is the floor vector from its root to the partner's root. A person faces the
//! partner when the angle between the two is at most 45 deg ([`FACING_DEGREES`]).
//!
//! - **facing**: the fraction of person-frames (both persons of every pair) facing the
//!   partner, in [0, 1].
//! - **listener facing**: over the pair-frames where exactly one person's own voice is active
//!   ([`super::voice`]), the fraction on which the other one (the listener) faces the speaker,
//!   in [0, 1]. Undefined without such frames.

use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;

use super::signal::floor;
use crate::error::MetricError;
use crate::metrics::{check_clips, joints_by_name, root_joint};
use crate::positions::{JointPositions, PersonSample};

/// The largest angle between facing and the direction to the partner that counts as facing.
pub const FACING_DEGREES: f64 = 45.0;

/// Per frame: whether `me` faces `partner` within [`FACING_DEGREES`] (module docs).
pub fn faces(
    skeleton: &Skeleton,
    me: &JointPositions,
    partner: &JointPositions,
) -> Result<Vec<bool>, MetricError> {
    let hips = joints_by_name("facing", skeleton, &["LeftUpLeg", "RightUpLeg"])?;
    let root = root_joint(skeleton);
    let cos_limit = FACING_DEGREES.to_radians().cos();
    Ok((0..me.frames().min(partner.frames()))
        .map(|f| {
            let forward = floor((me.at(f, hips[0]) - me.at(f, hips[1])).cross(Vec3::Y));
            let to = floor(partner.at(f, root) - me.at(f, root));
            match (forward.try_normalize(), to.try_normalize()) {
                (Some(a), Some(b)) => a.dot(b) >= cos_limit,
                _ => false,
            }
        })
        .collect())
}

/// The facing fraction of every person of `pairs` (module docs).
pub fn facing(
    skeleton: &Skeleton,
    pairs: &[(&JointPositions, &JointPositions)],
) -> Result<f64, MetricError> {
    check_clips("facing", skeleton, pairs.iter().flat_map(|(a, b)| [*a, *b]))?;
    let (mut yes, mut total) = (0usize, 0usize);
    for (a, b) in pairs {
        for flags in [faces(skeleton, a, b)?, faces(skeleton, b, a)?] {
            total += flags.len();
            yes += flags.iter().filter(|&&x| x).count();
        }
    }
    if total == 0 {
        return Err(MetricError::TooFew {
            metric: "facing",
            what: "pair frames",
            need: 1,
            got: 0,
        });
    }
    Ok(yes as f64 / total as f64)
}

/// The listener-facing-speaker fraction (module docs).
pub fn listener_facing(
    skeleton: &Skeleton,
    pairs: &[(&PersonSample, &PersonSample)],
) -> Result<f64, MetricError> {
    check_clips(
        "listener facing",
        skeleton,
        pairs.iter().flat_map(|(a, b)| [&a.positions, &b.positions]),
    )?;
    let (mut yes, mut total) = (0usize, 0usize);
    for (a, b) in pairs {
        let a_faces = faces(skeleton, &a.positions, &b.positions)?;
        let b_faces = faces(skeleton, &b.positions, &a.positions)?;
        for f in 0..a_faces.len() {
            let (sa, sb) = (a.voice.get(f) == Some(&true), b.voice.get(f) == Some(&true));
            let listener_faces = match (sa, sb) {
                (true, false) => b_faces[f],
                (false, true) => a_faces[f],
                _ => continue,
            };
            total += 1;
            yes += usize::from(listener_faces);
        }
    }
    if total == 0 {
        return Err(MetricError::TooFew {
            metric: "listener facing",
            what: "frames with exactly one person speaking",
            need: 1,
            got: 0,
        });
    }
    Ok(yes as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::placed;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn face_to_face_faces_and_turned_away_does_not() {
        let rig = Skeleton::mixamo();
        // A at x = -0.75 facing +x (yaw 90 deg), B at +0.75 facing -x: both face.
        let a = placed(&rig, 30, |_| (-0.75, 0.0, FRAC_PI_2));
        let b = placed(&rig, 30, |_| (0.75, 0.0, -FRAC_PI_2));
        assert_eq!(facing(&rig, &[(&a, &b)]).unwrap(), 1.0);
        // B turned 90 deg away (facing +z): half of the person-frames face.
        let away = placed(&rig, 30, |_| (0.75, 0.0, 0.0));
        assert_eq!(facing(&rig, &[(&a, &away)]).unwrap(), 0.5);
        // 40 deg off still faces, 50 deg off does not.
        let near = placed(&rig, 30, |_| (0.75, 0.0, -FRAC_PI_2 + 40f64.to_radians()));
        let off = placed(&rig, 30, |_| (0.75, 0.0, -FRAC_PI_2 + 50f64.to_radians()));
        assert!(faces(&rig, &near, &a).unwrap().iter().all(|&x| x));
        assert!(faces(&rig, &off, &a).unwrap().iter().all(|&x| !x));
    }

    #[test]
    fn the_listener_is_read_only_while_one_person_speaks() {
        let rig = Skeleton::mixamo();
        let person = |x: f64, yaw: f64, voice: Vec<bool>| PersonSample {
            positions: placed(&rig, 4, move |_| (x, 0.0, yaw)),
            audio_beats: vec![],
            voice,
        };
        // A faces B, B looks away. Frame 0: A speaks (listener B, away); frame 1: B speaks
        // (listener A, facing); frame 2: both speak; frame 3: nobody. -> 1 of 2.
        let a = person(-0.75, FRAC_PI_2, vec![true, false, true, false]);
        let b = person(0.75, 0.0, vec![false, true, true, false]);
        assert_eq!(listener_facing(&rig, &[(&a, &b)]).unwrap(), 0.5);
        let mute = PersonSample {
            voice: vec![false; 4],
            ..a.clone()
        };
        assert!(listener_facing(&rig, &[(&mute, &mute.clone())]).is_err());
    }
}
