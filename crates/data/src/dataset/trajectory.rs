//! Planar trajectories (SPEC 2): per frame the root's floor position (x, z) and the facing
//! direction as the 6D of the yaw rotation — 8 values ([`crate::layout::TRAJ_DIM`]).
//!
//! Facing comes from the hips: `across = LeftUpLeg - RightUpLeg`,
//! `forward = normalize(cross(across, up))` projected on the floor. Positions and directions
//! are smoothed with a Gaussian (sigma 5 frames by default, edges clamped), directions
//! renormalised.

use crate::layout::TRAJ_DIM;
use crate::rotation::{Quat, Rot6d, Vec3};
use crate::skeleton::Skeleton;

/// Default smoothing sigma in frames.
pub const TRAJECTORY_SIGMA: f64 = 5.0;

/// Gaussian smoothing of a sequence of vectors, clamping at the edges; `sigma <= 0` copies.
pub fn gaussian_smooth(values: &[Vec3], sigma: f64) -> Vec<Vec3> {
    if sigma <= 0.0 || values.len() < 2 {
        return values.to_vec();
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let weights: Vec<f64> = (-radius..=radius)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let n = values.len() as isize;
    (0..n)
        .map(|i| {
            let mut acc = Vec3::ZERO;
            for (w, k) in weights.iter().zip(-radius..=radius) {
                acc += values[(i + k).clamp(0, n - 1) as usize] * *w;
            }
            acc / total
        })
        .collect()
}

/// The yaw angle (about +Y) that turns +Z onto the floor direction `forward`.
pub fn yaw_of(forward: Vec3) -> f64 {
    forward.x.atan2(forward.z)
}

/// One trajectory row from a floor position and a yaw angle.
pub fn trajectory_row(x: f64, z: f64, yaw: f64) -> [f32; TRAJ_DIM] {
    let r6 = Rot6d::from_quat(Quat::from_axis_angle(Vec3::Y, yaw)).0;
    [x, z, r6[0], r6[1], r6[2], r6[3], r6[4], r6[5]].map(|v| v as f32)
}

/// The yaw angle stored in a trajectory row's facing 6D.
pub fn row_yaw(row: &[f32]) -> f64 {
    // Ry(a) has first row (cos a, 0, sin a).
    f64::from(row[4]).atan2(f64::from(row[2]))
}

/// Trajectory rows `[frames][8]` from world positions `[frames][joints]`.
pub fn trajectory(
    skeleton: &Skeleton,
    positions: &[Vec<Vec3>],
    sigma: f64,
) -> Vec<[f32; TRAJ_DIM]> {
    let (l, r) = (
        skeleton.index_of("LeftUpLeg"),
        skeleton.index_of("RightUpLeg"),
    );
    let floor: Vec<Vec3> = positions
        .iter()
        .map(|p| Vec3::new(p[0].x, 0.0, p[0].z))
        .collect();
    let facing: Vec<Vec3> = positions
        .iter()
        .map(|p| match (l, r) {
            (Some(l), Some(r)) => {
                let f = (p[l] - p[r]).cross(Vec3::Y);
                Vec3::new(f.x, 0.0, f.z).try_normalize().unwrap_or(Vec3::Z)
            }
            _ => Vec3::Z,
        })
        .collect();
    let floor = gaussian_smooth(&floor, sigma);
    let facing = gaussian_smooth(&facing, sigma);
    floor
        .iter()
        .zip(&facing)
        .map(|(p, f)| trajectory_row(p.x, p.z, yaw_of(f.try_normalize().unwrap_or(Vec3::Z))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::Motion;

    #[test]
    fn rest_pose_faces_plus_z_and_turning_turns_the_facing() {
        let rig = Skeleton::mixamo();
        let rest = Motion::rest(rig.clone(), 30.0, 4).unwrap();
        let tr = trajectory(&rig, &rest.world_positions(), 5.0);
        assert!(row_yaw(&tr[0]).abs() < 1e-6);
        assert!((tr[0][2] - 1.0).abs() < 1e-6, "6D of identity");
        let n = rig.len();
        let mut rots = vec![Quat::IDENTITY; 4 * n];
        for f in 0..4 {
            rots[f * n] = Quat::from_axis_angle(Vec3::Y, 1.0);
        }
        let turned =
            Motion::new(rig.clone(), 30.0, rots, vec![Vec3::new(2.0, 1.0, -1.0); 4]).unwrap();
        let tr = trajectory(&rig, &turned.world_positions(), 5.0);
        assert!((row_yaw(&tr[2]) - 1.0).abs() < 1e-5);
        assert!((tr[2][0] - 2.0).abs() < 1e-6 && (tr[2][1] + 1.0).abs() < 1e-6);
    }

    #[test]
    fn smoothing_keeps_constants_and_lines_and_damps_noise() {
        let line: Vec<Vec3> = (0..40).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect();
        let s = gaussian_smooth(&line, 5.0);
        // Interior points of a straight line are unchanged by a symmetric kernel.
        for (i, p) in s.iter().enumerate().take(24).skip(16) {
            assert!((p.x - i as f64).abs() < 1e-9);
        }
        let zigzag: Vec<Vec3> = (0..40)
            .map(|i| Vec3::new(if i % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0))
            .collect();
        assert!(gaussian_smooth(&zigzag, 5.0)[20].x.abs() < 1e-3);
    }
}
