//! The runtime's start, in training: the rig's T-pose standing where a person is.
//!
//! Generation starts from the T-pose repeated P times at each person's start position and
//! facing (SPEC 6), a past no training window ever shows: a model that only saw real pasts
//! keeps the T-pose's straight-leg root height in its first window, and the feet hang a few
//! centimetres above the floor until the next window brings the root down. With
//! [`WindowConfig::rest_start_probability`](super::WindowConfig) a training window's past is
//! replaced, for both persons, by that start: [`rest_row`] at the position and facing where the
//! person's real past ends, the trajectory past held still there. The future (the target) is
//! untouched, so the model learns to leave the T-pose for the pose the speech asks for.

use super::trajectory::{row_yaw, trajectory_row};
use crate::layout::{JOINTS, MOTION_DIM, ROOT, TRAJ_DIM, encode_motion_frame};
use crate::rotation::{Quat, Vec3};

/// The T-pose (every local rotation the identity) standing at floor position `(x, z)` facing
/// `yaw` (radians about +Y, 0 faces +Z), as a motion row with both feet in contact;
/// `root_height` is the rig's root offset (`Skeleton::offset(0).y`), where the T-pose's toes
/// touch the floor.
pub fn rest_row(root_height: f64, x: f64, z: f64, yaw: f64) -> Vec<f32> {
    let mut rotations = vec![Quat::IDENTITY; JOINTS];
    rotations[0] = Quat::from_axis_angle(Vec3::Y, yaw);
    let mut row = vec![0.0; MOTION_DIM];
    encode_motion_frame(
        &rotations,
        Vec3::new(x, root_height, z),
        [1.0, 1.0],
        &mut row,
    );
    row
}

/// Replaces the first `past` frames of one person's world-space motion rows
/// (`[>= past, 395]`) and trajectory rows (`[>= past, 8]`) by the T-pose start where the real
/// past ends: the root position of its last motion row, the facing of its last trajectory row.
pub fn replace_past(root_height: f64, motion: &mut [f32], trajectory: &mut [f32], past: usize) {
    if past == 0 {
        return;
    }
    let last = &motion[(past - 1) * MOTION_DIM..past * MOTION_DIM];
    let (x, z) = (f64::from(last[ROOT.start]), f64::from(last[ROOT.start + 2]));
    let yaw = row_yaw(&trajectory[(past - 1) * TRAJ_DIM..past * TRAJ_DIM]);
    let row = rest_row(root_height, x, z, yaw);
    let path = trajectory_row(x, z, yaw);
    for r in motion[..past * MOTION_DIM].chunks_exact_mut(MOTION_DIM) {
        r.copy_from_slice(&row);
    }
    for r in trajectory[..past * TRAJ_DIM].chunks_exact_mut(TRAJ_DIM) {
        r.copy_from_slice(&path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::forward_kinematics;
    use crate::layout::decode_motion_frame;
    use crate::skeleton::Skeleton;

    #[test]
    fn the_rest_row_stands_on_the_floor_facing_its_yaw() {
        let rig = Skeleton::mixamo();
        let row = rest_row(rig.offset(0).y, 1.0, -2.0, std::f64::consts::FRAC_PI_2);
        let f = decode_motion_frame(&row);
        let p = forward_kinematics(&rig, &f.rotations, f.root).positions;
        let lowest = p.iter().map(|v| v.y).fold(f64::INFINITY, f64::min);
        assert!(lowest.abs() < 0.03, "lowest joint at {lowest} m");
        assert_eq!(f.contact, [1.0, 1.0]);
        // The data pipeline's facing (from the hips) of the rest row is its yaw.
        let path = crate::dataset::trajectory::trajectory(&rig, &[p], 0.0);
        assert!((row_yaw(&path[0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!((path[0][0], path[0][1]), (1.0, -2.0));
    }

    #[test]
    fn replacing_the_past_keeps_the_future_and_holds_the_start_still() {
        let (past, future) = (3, 2);
        let mut motion: Vec<f32> = (0..(past + future) * MOTION_DIM)
            .map(|i| (i % 17) as f32 * 0.1)
            .collect();
        let mut trajectory: Vec<f32> = (0..past + future)
            .flat_map(|t| trajectory_row(t as f64, 2.0 * t as f64, 0.3 * t as f64))
            .collect();
        let (m0, t0) = (motion.clone(), trajectory.clone());
        replace_past(1.0, &mut motion, &mut trajectory, past);
        assert_eq!(motion[past * MOTION_DIM..], m0[past * MOTION_DIM..]);
        assert_eq!(trajectory[past * TRAJ_DIM..], t0[past * TRAJ_DIM..]);
        let last = &m0[(past - 1) * MOTION_DIM..past * MOTION_DIM];
        for r in motion[..past * MOTION_DIM].chunks_exact(MOTION_DIM) {
            assert_eq!(r[ROOT.start], last[ROOT.start]);
            assert_eq!(r[ROOT.start + 1], 1.0);
            assert_eq!(r[ROOT.start + 2], last[ROOT.start + 2]);
        }
        // Held at the motion's last root position, facing the trajectory's last facing.
        let (x, z) = (f64::from(last[ROOT.start]), f64::from(last[ROOT.start + 2]));
        for r in trajectory[..past * TRAJ_DIM].chunks_exact(TRAJ_DIM) {
            assert_eq!(r, &trajectory_row(x, z, 0.6)[..]);
        }
    }
}
