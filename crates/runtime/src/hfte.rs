//! Trajectory blending (SPEC 6, supplementary "Trajectory Blending"):
//! `P_blend = alpha * p + (1 - alpha) * HFTE(p_self)`.
//!
//! `p` is the input path of the window's future frames (from the trajectory model, a user
//! file, a target or the ground truth); `p_self` is the person's self-predicted path: the path
//! of the frames the previous window generated for this window's first `F - play` frames but
//! did not play (the supplementary's "Runtime Strategy"), extended by HFTE, CAMDM's heuristic
//! future trajectory extension, from its last P points (the paper's last 10) to F frames; in the
//! first window HFTE extends the start's path ([`crate::generator`]).
//!
//! HFTE, as SPEC 6 states it: `E[j] = 2 P[last] - P[last-1-j]` (a point reflection through the
//! last point, which continues the current velocity and mirrors the curvature), then the second
//! half of `E` is reflected again through its midpoint. We read "reflected through its
//! midpoint" as a mirror across the path's tangent line at the midpoint (the "curve flip" of
//! the paper's supplementary): a straight walk continues straight, and a turn that the point
//! reflection bent the other way turns back in its original direction. The extension is
//! repeated from the newest points until F frames exist. Facing angles are extended and
//! mirrored the same way and the blended facing is re-orthonormalised (its 6D taken back to a
//! yaw rotation). A path of a single point (or none) extends by standing still.

use dyad_data::dataset::trajectory::{row_yaw, trajectory_row};
use dyad_data::layout::TRAJ_DIM;

/// One path point: floor position and yaw (unwrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    x: f64,
    z: f64,
    yaw: f64,
}

fn points(path: &[[f32; TRAJ_DIM]]) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::with_capacity(path.len());
    for row in path {
        let mut yaw = row_yaw(row);
        if let Some(prev) = out.last() {
            // Unwrap: the nearest equivalent angle to the previous one.
            let tau = std::f64::consts::TAU;
            yaw -= ((yaw - prev.yaw) / tau).round() * tau;
        }
        out.push(Point {
            x: f64::from(row[0]),
            z: f64::from(row[1]),
            yaw,
        });
    }
    out
}

/// Mirrors `p` across the line through `pivot` with direction angle `phi` (the yaw convention:
/// angle 0 is +Z, `atan2(x, z)`).
fn mirror(p: Point, pivot: Point, phi: f64) -> Point {
    let (dx, dz) = (p.x - pivot.x, p.z - pivot.z);
    // Unit direction of the line in (x, z): (sin phi, cos phi).
    let (ux, uz) = (phi.sin(), phi.cos());
    let along = dx * ux + dz * uz;
    let (px, pz) = (along * ux, along * uz);
    Point {
        x: pivot.x + 2.0 * px - dx,
        z: pivot.z + 2.0 * pz - dz,
        yaw: 2.0 * phi - p.yaw,
    }
}

/// One HFTE extension of `hist` (at least two points): `hist.len() - 1` new points.
fn extend_once(hist: &[Point]) -> Vec<Point> {
    let n = hist.len();
    let last = hist[n - 1];
    let mut e: Vec<Point> = (0..n - 1)
        .map(|j| {
            let q = hist[n - 2 - j];
            Point {
                x: 2.0 * last.x - q.x,
                z: 2.0 * last.z - q.z,
                yaw: 2.0 * last.yaw - q.yaw,
            }
        })
        .collect();
    let mid = e.len() / 2;
    if mid >= 1 && mid < e.len() {
        let (a, b) = (e[mid - 1], e[mid]);
        let (dx, dz) = (b.x - a.x, b.z - a.z);
        if dx.hypot(dz) > 1e-9 {
            let phi = dx.atan2(dz);
            for p in &mut e[mid..] {
                *p = mirror(*p, a, phi);
            }
        }
    }
    e
}

/// HFTE: `frames` future rows extending `path` (rows of 8: x, z, facing 6D).
pub fn hfte(path: &[[f32; TRAJ_DIM]], frames: usize) -> Vec<[f32; TRAJ_DIM]> {
    let mut hist = points(path);
    let Some(&last) = hist.last() else {
        return vec![trajectory_row(0.0, 0.0, 0.0); frames];
    };
    let window = hist.len();
    let mut out: Vec<Point> = Vec::with_capacity(frames);
    if window < 2 {
        out.resize(frames, last);
    }
    while out.len() < frames {
        let recent = &hist[hist.len() - window..];
        let e = extend_once(recent);
        hist.extend_from_slice(&e);
        out.extend(e);
    }
    out.truncate(frames);
    out.iter()
        .map(|p| trajectory_row(p.x, p.z, p.yaw))
        .collect()
}

/// `alpha * input + (1 - alpha) * own`, row by row; the blended facing 6D is turned back into
/// a proper yaw rotation. `alpha = 1` is the input alone ("w/o blending").
pub fn blend(
    input: &[[f32; TRAJ_DIM]],
    own: &[[f32; TRAJ_DIM]],
    alpha: f32,
) -> Vec<[f32; TRAJ_DIM]> {
    input
        .iter()
        .zip(own)
        .map(|(p, q)| {
            if alpha >= 1.0 {
                return *p;
            }
            let mix: Vec<f64> = p
                .iter()
                .zip(q)
                .map(|(&a, &b)| f64::from(alpha * a + (1.0 - alpha) * b))
                .collect();
            // Ry(a)'s first row is (cos a, 0, sin a): the yaw of the blended rows.
            let yaw = if mix[2].hypot(mix[4]) > 1e-9 {
                mix[4].atan2(mix[2])
            } else {
                row_yaw(p)
            };
            trajectory_row(mix[0], mix[1], yaw)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[(f64, f64, f64)]) -> Vec<[f32; TRAJ_DIM]> {
        points
            .iter()
            .map(|&(x, z, yaw)| trajectory_row(x, z, yaw))
            .collect()
    }

    #[test]
    fn a_straight_walk_continues_at_the_same_speed() {
        // 10 frames walking +Z at 0.04 m/frame, facing +Z.
        let p = path(
            &(0..10)
                .map(|i| (0.0, 0.04 * i as f64, 0.0))
                .collect::<Vec<_>>(),
        );
        let e = hfte(&p, 45);
        assert_eq!(e.len(), 45);
        for (j, row) in e.iter().enumerate() {
            let want = 0.04 * (9 + j + 1) as f64;
            assert!(row[0].abs() < 1e-6, "x {j}: {}", row[0]);
            assert!(
                (f64::from(row[1]) - want).abs() < 1e-5,
                "z {j}: {} vs {want}",
                row[1]
            );
            assert!(row_yaw(row).abs() < 1e-6);
        }
    }

    #[test]
    fn point_reflection_matches_the_formula_on_the_first_half() {
        // A curved path: E[j] = 2 P[last] - P[last-1-j] for j below the midpoint.
        let pts: Vec<(f64, f64, f64)> = (0..10)
            .map(|i| {
                let t = i as f64 * 0.1;
                (t.sin(), t * t, 0.05 * i as f64)
            })
            .collect();
        let p = path(&pts);
        let e = hfte(&p, 9);
        let last = pts[9];
        for (j, row) in e.iter().enumerate().take(4) {
            let q = pts[8 - j];
            assert!(
                (f64::from(row[0]) - (2.0 * last.0 - q.0)).abs() < 1e-5,
                "x {j}"
            );
            assert!(
                (f64::from(row[1]) - (2.0 * last.1 - q.1)).abs() < 1e-5,
                "z {j}"
            );
            assert!(
                (row_yaw(row) - (2.0 * last.2 - q.2)).abs() < 1e-5,
                "yaw {j}"
            );
        }
    }

    #[test]
    fn the_second_half_turns_the_way_the_input_turned() {
        // An arc turning towards +x (heading angle increasing): the point reflection bends the
        // first half of the extension the other way; the mirrored second half bends back.
        let pts: Vec<(f64, f64, f64)> = (0..10)
            .map(|i| {
                let a = 0.05 * i as f64;
                (1.0 - a.cos(), a.sin(), a)
            })
            .collect();
        let e = hfte(&path(&pts), 9);
        let heading = |a: &[f32; TRAJ_DIM], b: &[f32; TRAJ_DIM]| {
            f64::from(b[0] - a[0]).atan2(f64::from(b[1] - a[1]))
        };
        let first = heading(&e[1], &e[2]) - heading(&e[0], &e[1]);
        let second = heading(&e[7], &e[8]) - heading(&e[6], &e[7]);
        assert!(
            first < 0.0,
            "the point reflection mirrors the curvature: {first}"
        );
        assert!(
            second > 0.0,
            "the second half turns as the input did: {second}"
        );
    }

    #[test]
    fn standing_still_stays_and_blending_weights_the_input() {
        let p = path(&[(1.0, 2.0, 0.3); 10]);
        let e = hfte(&p, 45);
        assert!(
            e.iter()
                .all(|r| (r[0] - 1.0).abs() < 1e-6 && (r[1] - 2.0).abs() < 1e-6)
        );
        let input = path(&[(3.0, 2.0, 0.3); 45]);
        let b = blend(&input, &e, 0.25);
        assert!((b[0][0] - 1.5).abs() < 1e-6, "{}", b[0][0]);
        assert_eq!(blend(&input, &e, 1.0), input);
        // Blended facings are proper rotations.
        let turned = path(&[(0.0, 0.0, 1.2); 45]);
        let b = blend(&turned, &e, 0.5);
        let n = f64::from(b[0][2]).hypot(f64::from(b[0][4]));
        assert!((n - 1.0).abs() < 1e-6);
        assert!((row_yaw(&b[0]) - 0.75).abs() < 1e-5, "{}", row_yaw(&b[0]));
    }
}
