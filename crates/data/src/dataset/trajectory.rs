//! Planar trajectories (SPEC 2): per frame the root's floor position (x, z) and the facing
//! direction as the 6D of the yaw rotation — 8 values ([`crate::layout::TRAJ_DIM`]).
//!
//! Facing comes from the hips: `across = LeftUpLeg - RightUpLeg`,
//! `forward = normalize(cross(across, up))` projected on the floor. Positions and directions
//! are smoothed by [`causal_smooth`], directions renormalised.
//!
//! ## One smoothing for training and the live runtime (issue 23)
//! The runtime computes the path of the frames it has played, so the smoothed value of frame
//! `t` may read frames `<= t` only; the data pipeline computes the training clips' paths with
//! the same function, so the model never sees a past or a future path smoothed differently
//! from what the runtime feeds it, and a path computed over a prefix of a clip equals the whole
//! clip's path on that prefix. The filter is a *causal local-linear* fit: at frame `t` a line
//! `a + b (k - t)` is fitted by weighted least squares to frames `t - R ..= t` (`R = ceil(3
//! sigma)`, weights `exp(-(t - k)^2 / (2 sigma^2))`, fewer frames at the start of a sequence)
//! and the smoothed value is `a`. Constants and constant-velocity walks come out exact (no lag,
//! the full end velocity), which matters because HFTE extrapolates from the last points. The
//! centred Gaussian this replaces could not be computed live: at the last frame its clamped
//! edge lagged a 0.7 m/s walk by 4.6 cm and halved its end velocity. The price of reading
//! only the past: white noise keeps 31 % of its variance (the centred Gaussian: 6 %) and sway
//! between 0.5 and 2 Hz is passed with a gain up to 1.19 (at 3 Hz 0.74, 4 Hz 0.53), at sigma
//! 5.

use crate::layout::TRAJ_DIM;
use crate::rotation::{Quat, Rot6d, Vec3};
use crate::skeleton::Skeleton;

/// Default smoothing sigma in frames.
pub const TRAJECTORY_SIGMA: f64 = 5.0;

/// Frames before `t` that [`causal_smooth`] reads at `sigma`: `ceil(3 sigma)` (0 for
/// `sigma <= 0`). A live caller keeps at least this many frames of history.
pub fn smoothing_reach(sigma: f64) -> usize {
    if sigma <= 0.0 {
        0
    } else {
        (3.0 * sigma).ceil() as usize
    }
}

/// The weights `c[k]` (`k` frames back, `k = 0..n`) of the causal local-linear fit over `n`
/// frames: `sum c = 1` and `sum c k = 0`, so constants and lines are kept exactly.
fn causal_weights(sigma: f64, n: usize) -> Vec<f64> {
    if n < 2 {
        return vec![1.0; n];
    }
    let w: Vec<f64> = (0..n)
        .map(|k| (-((k * k) as f64) / (2.0 * sigma * sigma)).exp())
        .collect();
    // tau = -k: the fitted line's abscissa relative to frame t.
    let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for (k, &wk) in w.iter().enumerate() {
        let tau = -(k as f64);
        s0 += wk;
        s1 += wk * tau;
        s2 += wk * tau * tau;
    }
    let det = s0 * s2 - s1 * s1;
    w.iter()
        .enumerate()
        .map(|(k, &wk)| wk * (s2 + s1 * k as f64) / det)
        .collect()
}

/// Causal local-linear smoothing of a sequence of vectors (module docs): value `t` reads
/// values `t - smoothing_reach(sigma) ..= t` only. `sigma <= 0` copies.
pub fn causal_smooth(values: &[Vec3], sigma: f64) -> Vec<Vec3> {
    let reach = smoothing_reach(sigma);
    if reach == 0 || values.len() < 2 {
        return values.to_vec();
    }
    let tables: Vec<Vec<f64>> = (0..=reach + 1).map(|n| causal_weights(sigma, n)).collect();
    (0..values.len())
        .map(|t| {
            let c = &tables[(t + 1).min(reach + 1)];
            c.iter()
                .enumerate()
                .fold(Vec3::ZERO, |acc, (k, &ck)| acc + values[t - k] * ck)
        })
        .collect()
}

/// Centred Gaussian smoothing of a whole sequence, clamping at the edges; `sigma <= 0`
/// copies. For offline analysis of finished clips (the evaluator's quality battery); it reads
/// `ceil(3 sigma)` frames ahead, so trajectories, which the live runtime must compute too, use
/// [`causal_smooth`] (module docs; before issue 23 trajectories used this one).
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
    let floor = causal_smooth(&floor, sigma);
    let facing = causal_smooth(&facing, sigma);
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
    fn smoothing_keeps_constants_and_a_walk_has_no_lag_at_its_end() {
        // A 0.7 m/s walk along x (30 fps): the last point and the end velocity are exact. The
        // centred Gaussian with clamped edges (before issue 23) lagged by 4.6 cm there and
        // halved the end velocity.
        let step = 0.7 / 30.0;
        let walk: Vec<Vec3> = (0..40)
            .map(|i| Vec3::new(step * i as f64, 0.0, 2.0))
            .collect();
        let s = causal_smooth(&walk, 5.0);
        for (i, p) in s.iter().enumerate() {
            assert!((p.x - step * i as f64).abs() < 1e-12, "frame {i}: {}", p.x);
            assert!((p.z - 2.0).abs() < 1e-12);
        }
        let end_velocity = (s[39].x - s[38].x) * 30.0;
        assert!((end_velocity - 0.7).abs() < 1e-9, "{end_velocity}");
        // A zigzag (the highest frequency) is damped to a fifth.
        let zigzag: Vec<Vec3> = (0..40)
            .map(|i| Vec3::new(if i % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0))
            .collect();
        let z = causal_smooth(&zigzag, 5.0);
        assert!(z[30].x.abs() < 0.2 && z[31].x.abs() < 0.2, "{}", z[30].x);
    }

    #[test]
    fn centred_smoothing_keeps_lines_inside_and_damps_noise() {
        let line: Vec<Vec3> = (0..40).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect();
        let s = gaussian_smooth(&line, 5.0);
        // Interior points of a straight line are unchanged by a symmetric kernel; the clamped
        // end lags (what the causal smoothing of trajectories avoids).
        for (i, p) in s.iter().enumerate().take(24).skip(16) {
            assert!((p.x - i as f64).abs() < 1e-9);
        }
        assert!(39.0 - s[39].x > 1.9, "{}", s[39].x);
        let zigzag: Vec<Vec3> = (0..40)
            .map(|i| Vec3::new(if i % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0))
            .collect();
        assert!(gaussian_smooth(&zigzag, 5.0)[20].x.abs() < 1e-3);
    }

    #[test]
    fn smoothing_reads_only_the_past() {
        // A live stream computes the path of a prefix: it must equal the whole clip's path
        // there, whatever follows (the centred Gaussian read 15 frames ahead).
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut noise = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng % 1000) as f64 / 1000.0
        };
        let clip: Vec<Vec3> = (0..60).map(|_| Vec3::new(noise(), 0.0, noise())).collect();
        let whole = causal_smooth(&clip, 5.0);
        for n in [1, 2, 7, 16, 17, 45] {
            assert_eq!(causal_smooth(&clip[..n], 5.0), whole[..n], "prefix {n}");
        }
        // Frame t reads t - 15 ..= t: a change 16 frames back does not reach it.
        let mut changed = clip.clone();
        changed[30] = Vec3::new(50.0, 0.0, 50.0);
        let other = causal_smooth(&changed, 5.0);
        assert_eq!(other[46], whole[46]);
        assert_ne!(other[45], whole[45]);
        assert_eq!(smoothing_reach(5.0), 15);
    }
}
