//! Motion rows in world space: the T-pose start, canonical 6D, FK positions and root paths.
//!
//! The runtime keeps every person's played frames as motion rows (`[395]`, SPEC 2 layout) in
//! *world* coordinates: root x/z where the person stands, root rotation in the world. The
//! two-person step normalises them per window ([`dyad_data::dataset::Normalisation`]) and maps
//! its output back.

use dyad_data::dataset::trajectory::{TRAJECTORY_SIGMA, trajectory, trajectory_row};
use dyad_data::fk::forward_kinematics;
use dyad_data::layout::{
    CONTACT, MOTION_DIM, ROOT, TRAJ_DIM, decode_motion_frame, encode_motion_frame,
};
use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;

/// Where a person stands and faces at the start: floor position (x, z) in metres and facing
/// as a yaw angle about +Y in radians (0 faces +Z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub x: f64,
    pub z: f64,
    pub yaw: f64,
}

impl Placement {
    /// The default two-person start: 1.5 m apart on the x axis, facing each other.
    pub fn facing_pair(distance: f64) -> [Placement; 2] {
        let h = distance / 2.0;
        [
            Placement {
                x: -h,
                z: 0.0,
                yaw: std::f64::consts::FRAC_PI_2,
            },
            Placement {
                x: h,
                z: 0.0,
                yaw: -std::f64::consts::FRAC_PI_2,
            },
        ]
    }
}

/// The rig's T-pose (every local rotation the identity) standing at `at`, as a motion row
/// with both feet in contact: the start the trainer's rest-start augmentation shows too
/// ([`dyad_data::dataset::rest_start`]).
pub fn rest_row(skeleton: &Skeleton, at: Placement) -> Vec<f32> {
    dyad_data::dataset::rest_start::rest_row(skeleton.offset(0).y, at.x, at.z, at.yaw)
}

/// The row with its 6D columns re-orthonormalised (decoded by Gram-Schmidt and encoded again),
/// so that every played frame holds proper rotations.
pub fn canonical_row(row: &[f32]) -> Vec<f32> {
    let frame = decode_motion_frame(row);
    let mut out = vec![0.0; MOTION_DIM];
    encode_motion_frame(&frame.rotations, frame.root, frame.contact, &mut out);
    out
}

/// World joint positions of each row, `[frames][65]`.
pub fn positions(skeleton: &Skeleton, rows: &[Vec<f32>]) -> Vec<Vec<Vec3>> {
    rows.iter()
        .map(|r| {
            let f = decode_motion_frame(r);
            forward_kinematics(skeleton, &f.rotations, f.root).positions
        })
        .collect()
}

/// The planar root path (x, z, facing 6D) of `rows`, computed as the data pipeline computes
/// trajectories (facing from the hips, the causal local-linear smoothing with sigma 5 frames,
/// [`dyad_data::dataset::trajectory::causal_smooth`]: a frame's value reads it and the 15
/// before it only, so a live stream computes the value training computed).
pub fn root_path(skeleton: &Skeleton, rows: &[Vec<f32>]) -> Vec<[f32; TRAJ_DIM]> {
    trajectory(skeleton, &positions(skeleton, rows), TRAJECTORY_SIGMA)
}

/// The activity level ([`dyad_data::dataset::activity`]) of world-space motion rows of one or
/// two persons at `fps`: their root paths as the data pipeline computes them, the mean path
/// length per second on the 0-10 scale. `dyad eval` sets each clip's level from its ground
/// truth this way.
pub fn activity_level(skeleton: &Skeleton, persons: &[&[Vec<f32>]], fps: f64) -> f32 {
    let paths: Vec<Vec<f32>> = persons
        .iter()
        .map(|rows| root_path(skeleton, rows).into_iter().flatten().collect())
        .collect();
    let refs: Vec<&[f32]> = paths.iter().map(Vec::as_slice).collect();
    dyad_data::dataset::activity::clip_activity(&refs, fps)
}

/// The root's floor position (x, z) of a row.
pub fn root_xz(row: &[f32]) -> (f64, f64) {
    (f64::from(row[ROOT.start]), f64::from(row[ROOT.start + 2]))
}

/// Contact labels of a row.
pub fn contacts(row: &[f32]) -> [f32; 2] {
    [row[CONTACT.start], row[CONTACT.start + 1]]
}

/// World-space motion rows of a clip on the rig (contacts labelled from its FK as the data
/// pipeline labels them); e.g. a given partner read from a BVH file.
pub fn motion_rows(motion: &dyad_data::motion::Motion) -> Vec<Vec<f32>> {
    let positions = motion.world_positions();
    let contacts = dyad_data::dataset::contacts::foot_contacts(motion.skeleton(), &positions);
    (0..motion.num_frames())
        .map(|f| {
            let mut row = vec![0.0; MOTION_DIM];
            encode_motion_frame(motion.rotations(f), motion.root(f), contacts[f], &mut row);
            row
        })
        .collect()
}

/// Per frame: whether the person speaks, from its speech rows (`[frames * 29]`): the frame's
/// mel energy (mean of the exp of the log-mel bands) above 10 % of the clip's 95th percentile
/// and above an absolute floor, held for 5 frames so short gaps between syllables stay
/// "speaking". Used by the previews.
pub fn speaking(speech: &[f32]) -> Vec<bool> {
    use dyad_data::layout::{MEL, SPEECH_DIM};
    let energy: Vec<f64> = speech
        .chunks_exact(SPEECH_DIM)
        .map(|r| r[MEL].iter().map(|&v| f64::from(v).exp()).sum::<f64>() / MEL.len() as f64)
        .collect();
    let mut sorted = energy.clone();
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted
        .get((sorted.len() as f64 * 0.95) as usize)
        .copied()
        .unwrap_or(0.0);
    let threshold = (0.1 * p95).max(1e-4);
    let on: Vec<bool> = energy.iter().map(|&e| e > threshold).collect();
    (0..on.len())
        .map(|i| on[i.saturating_sub(4)..=i].iter().any(|&b| b))
        .collect()
}

/// A stationary path: `frames` rows at (x, z) facing `yaw`.
pub fn standing_path(x: f64, z: f64, yaw: f64, frames: usize) -> Vec<[f32; TRAJ_DIM]> {
    vec![trajectory_row(x, z, yaw); frames]
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::dataset::trajectory::row_yaw;

    #[test]
    fn the_rest_row_stands_on_the_floor_where_placed() {
        let rig = Skeleton::mixamo();
        let at = Placement {
            x: 1.0,
            z: -2.0,
            yaw: 0.7,
        };
        let row = rest_row(&rig, at);
        let p = &positions(&rig, std::slice::from_ref(&row))[0];
        let lowest = p.iter().map(|v| v.y).fold(f64::INFINITY, f64::min);
        assert!(lowest.abs() < 1e-6, "{lowest}");
        assert_eq!(root_xz(&row), (1.0, -2.0));
        let path = root_path(&rig, &[row.clone(), row]);
        assert!((row_yaw(&path[0]) - 0.7).abs() < 1e-5);
        assert!((f64::from(path[0][0]) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn the_activity_level_of_rows_is_the_mean_walking_speed_on_the_scale() {
        // A walks 0.75 m/s for 61 frames (2 s), B stands: mean 0.375 m/s -> 2.5.
        let rig = Skeleton::mixamo();
        let rows = |speed: f64| -> Vec<Vec<f32>> {
            (0..61)
                .map(|t| {
                    let at = Placement {
                        x: speed * t as f64 / 30.0,
                        z: 0.0,
                        yaw: 0.0,
                    };
                    rest_row(&rig, at)
                })
                .collect()
        };
        let (a, b) = (rows(0.75), rows(0.0));
        assert!((activity_level(&rig, &[&a, &b], 30.0) - 2.5).abs() < 1e-4);
    }

    #[test]
    fn the_default_pair_faces_each_other() {
        let [a, b] = Placement::facing_pair(1.5);
        assert!((b.x - a.x - 1.5).abs() < 1e-12);
        // A at -x faces +x (yaw +90 deg), B faces -x.
        assert!(a.yaw.sin() > 0.99 && b.yaw.sin() < -0.99);
    }
}
