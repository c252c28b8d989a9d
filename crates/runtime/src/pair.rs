//! Constraints of the pair on each window's control paths (issue 23; not in the paper):
//! personal space and the leash to where the conversation started.
//!
//! - [`keep_apart`]: wherever the two blended control paths `P_blend` come closer than
//!   `min_distance`, both are pushed apart along the line between them by half the deficit
//!   each (the whole deficit on the generated person when the other is given). The motion
//!   model follows its path only roughly (its roots came up to 0.25 m closer than their
//!   paths), so the default, 0.6 m, is a little under the synthetic conversations' handshake
//!   distance (0.65 m): without it the trained model of `experiments/longrun.toml` let a
//!   facing pair creep into each other within a minute (roots 2 mm apart), where the ground
//!   truth stops at 0.4-0.8 m; with 0.45 m the roots still came to 0.21 m.
//! - [`leash_targets`]: when the pair's midpoint has left the circle of `radius` metres about
//!   its start midpoint (the persons' anchors), the trajectory model gets a target for each
//!   person without a target of its own: its last position moved towards home, so that the
//!   midpoint heads back to half the radius, by at most `max_step` metres per window. The
//!   trajectory model learned targets (the window's end position, given half the time in
//!   training), so the pair walks back as it walks anywhere. Inside the circle the targets
//!   stay as the user gave them (the null token when none). The trajectory model follows such
//!   targets only slowly (about 3 cm/s on the longrun model), so [`leash_paths`] also moves
//!   both blended control paths towards home at up to `max_step` per window, ramped over the
//!   window's frames (facings kept: the persons step back rather than turn).
//! - [`guard_roots`]: both act through the models, which follow their inputs only roughly
//!   (the model of `experiments/longrun.toml` puts its root 4-6 cm ahead of its control path
//!   on average, more when two persons face each other up close), so the generated frames get
//!   a last guard: per frame, roots closer than `GUARD_SHARE` (0.55) of the personal space are
//!   moved apart along their line, and a midpoint farther than `GUARD_REACH` (1.5) times the
//!   leash from home is moved back onto that circle. A move translates the whole body (the
//!   pose is kept; the feet slide by the move, which the battery's skate figure counts). With
//!   the defaults (0.6 m, 2 m) the roots are never closer than 0.33 m (a margin over the
//!   battery's 0.3 m for the rounding of written files) and the midpoint never farther than
//!   3 m from where the pair started. The generator guards a window's frames before it plays
//!   them and again after dead blending, which moves the seam's frames.

use dyad_data::dataset::trajectory::{row_yaw, trajectory_row};
use dyad_data::layout::{ROOT, TRAJ_DIM};

/// The roots are kept at least this share of the personal space apart ([`guard_roots`]).
pub const GUARD_SHARE: f64 = 0.55;
/// The midpoint is kept within this many leash radii of home ([`guard_roots`]).
pub const GUARD_REACH: f64 = 1.5;

/// How much of a separation each person takes: half each, or all on the movable one.
fn shares(movable: [bool; 2]) -> [f64; 2] {
    match movable {
        [true, true] => [0.5, 0.5],
        [true, false] => [1.0, 0.0],
        [false, true] => [0.0, 1.0],
        [false, false] => [0.0, 0.0],
    }
}

/// Pushes the two paths apart frame by frame so that their positions are at least
/// `min_distance` apart (module docs); `movable[i]` false keeps person i's path (a given
/// person). Facings are kept. `min_distance <= 0` changes nothing.
pub fn keep_apart(paths: &mut [Vec<[f32; TRAJ_DIM]>; 2], movable: [bool; 2], min_distance: f64) {
    if min_distance <= 0.0 || !movable.iter().any(|&m| m) {
        return;
    }
    let share = shares(movable);
    let [a, b] = paths;
    for (ra, rb) in a.iter_mut().zip(b.iter_mut()) {
        let (dx, dz) = (f64::from(rb[0] - ra[0]), f64::from(rb[1] - ra[1]));
        let d = dx.hypot(dz);
        if d >= min_distance {
            continue;
        }
        // The line between them; coincident points are separated along x.
        let (ux, uz) = if d > 1e-9 {
            (dx / d, dz / d)
        } else {
            (1.0, 0.0)
        };
        let deficit = min_distance - d;
        for (row, sign, w) in [(&mut *ra, -1.0, share[0]), (&mut *rb, 1.0, share[1])] {
            if w > 0.0 {
                let x = f64::from(row[0]) + sign * w * deficit * ux;
                let z = f64::from(row[1]) + sign * w * deficit * uz;
                *row = trajectory_row(x, z, row_yaw(row));
            }
        }
    }
}

/// The trajectory model's targets with the leash (module docs): `anchor` holds both persons'
/// start rows, `last` their last past rows, `user` the targets the user gave.
pub fn leash_targets(
    anchor: &[[f32; TRAJ_DIM]; 2],
    last: [[f32; TRAJ_DIM]; 2],
    user: [Option<(f64, f64)>; 2],
    radius: f64,
    max_step: f64,
) -> [Option<(f64, f64)>; 2] {
    let mid = |rows: [[f32; TRAJ_DIM]; 2]| {
        (
            0.5 * f64::from(rows[0][0] + rows[1][0]),
            0.5 * f64::from(rows[0][1] + rows[1][1]),
        )
    };
    let (home, now) = (mid(*anchor), mid(last));
    let (dx, dz) = (now.0 - home.0, now.1 - home.1);
    let away = dx.hypot(dz);
    if !(radius > 0.0 && away > radius) {
        return user;
    }
    let step = (away - 0.5 * radius).min(max_step);
    let (ux, uz) = (dx / away, dz / away);
    std::array::from_fn(|i| {
        user[i].or_else(|| {
            let (x, z) = (f64::from(last[i][0]), f64::from(last[i][1]));
            Some((x - step * ux, z - step * uz))
        })
    })
}

/// The leash on the two control paths (module docs): when the pair's midpoint at the window
/// start (`last`, the persons' last past rows) is farther than `radius` from the anchors'
/// midpoint, frame `k` of both paths (of `n`) moves towards home by
/// `min(away - radius / 2, max_step) * (k + 1) / n`. `radius <= 0` changes nothing.
pub fn leash_paths(
    paths: &mut [Vec<[f32; TRAJ_DIM]>; 2],
    anchor: &[[f32; TRAJ_DIM]; 2],
    last: [[f32; TRAJ_DIM]; 2],
    radius: f64,
    max_step: f64,
) {
    let mid = |rows: [[f32; TRAJ_DIM]; 2]| {
        (
            0.5 * f64::from(rows[0][0] + rows[1][0]),
            0.5 * f64::from(rows[0][1] + rows[1][1]),
        )
    };
    let (home, now) = (mid(*anchor), mid(last));
    let (dx, dz) = (now.0 - home.0, now.1 - home.1);
    let away = dx.hypot(dz);
    if !(radius > 0.0 && away > radius) {
        return;
    }
    let step = (away - 0.5 * radius).min(max_step);
    let (ux, uz) = (dx / away, dz / away);
    for path in paths.iter_mut() {
        let n = path.len() as f64;
        for (k, row) in path.iter_mut().enumerate() {
            let back = step * (k + 1) as f64 / n;
            let (x, z) = (f64::from(row[0]) - back * ux, f64::from(row[1]) - back * uz);
            *row = trajectory_row(x, z, row_yaw(row));
        }
    }
}

/// The last guard on generated frames (module docs): per frame `k`, `frames[i][k]` (world
/// motion rows) is translated on the floor so that the two roots are at least
/// `GUARD_SHARE * min_distance` apart (moving only `movable` persons) and, when both persons
/// are movable, the roots' midpoint is at most `GUARD_REACH * leash` from `home`. A zero
/// `min_distance` or `leash` turns its part off. Frames past the shorter person are kept.
pub fn guard_roots(
    frames: [&mut [Vec<f32>]; 2],
    movable: [bool; 2],
    home: (f64, f64),
    min_distance: f64,
    leash: f64,
) {
    let share = shares(movable);
    let (near, reach) = (GUARD_SHARE * min_distance, GUARD_REACH * leash);
    let [a, b] = frames;
    let xz = |r: &[f32]| (f64::from(r[ROOT.start]), f64::from(r[ROOT.start + 2]));
    let shift = |r: &mut [f32], dx: f64, dz: f64| {
        r[ROOT.start] = (f64::from(r[ROOT.start]) + dx) as f32;
        r[ROOT.start + 2] = (f64::from(r[ROOT.start + 2]) + dz) as f32;
    };
    for (ra, rb) in a.iter_mut().zip(b.iter_mut()) {
        let ((xa, za), (xb, zb)) = (xz(ra), xz(rb));
        let (dx, dz) = (xb - xa, zb - za);
        let d = dx.hypot(dz);
        if near > 0.0 && d < near {
            let (ux, uz) = if d > 1e-9 {
                (dx / d, dz / d)
            } else {
                (1.0, 0.0)
            };
            let deficit = near - d;
            shift(ra, -share[0] * deficit * ux, -share[0] * deficit * uz);
            shift(rb, share[1] * deficit * ux, share[1] * deficit * uz);
        }
        if reach > 0.0 && movable == [true, true] {
            let ((xa, za), (xb, zb)) = (xz(ra), xz(rb));
            let (mx, mz) = (0.5 * (xa + xb) - home.0, 0.5 * (za + zb) - home.1);
            let away = mx.hypot(mz);
            if away > reach {
                let k = (away - reach) / away;
                shift(ra, -k * mx, -k * mz);
                shift(rb, -k * mx, -k * mz);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, z: f64) -> [f32; TRAJ_DIM] {
        trajectory_row(x, z, 0.4)
    }

    #[test]
    fn close_paths_are_pushed_apart_along_their_line_and_far_ones_kept() {
        let mut paths = [
            vec![at(0.0, 0.0), at(0.0, 0.0)],
            vec![at(0.3, 0.4), at(3.0, 0.0)],
        ];
        keep_apart(&mut paths, [true, true], 0.9);
        // Frame 0: 0.5 m apart, 0.4 short: each moves 0.2 m along (0.6, 0.8).
        let close = |a: f32, b: f64| (f64::from(a) - b).abs() < 1e-6;
        assert!(close(paths[0][0][0], -0.12) && close(paths[0][0][1], -0.16));
        assert!(close(paths[1][0][0], 0.42) && close(paths[1][0][1], 0.56));
        assert!((row_yaw(&paths[0][0]) - 0.4).abs() < 1e-6, "facing kept");
        // Frame 1 is 3 m apart: unchanged.
        assert_eq!(paths[1][1], at(3.0, 0.0));
        // A given B stays; A takes the whole 0.4 m.
        let mut given = [vec![at(0.0, 0.0)], vec![at(0.3, 0.4)]];
        keep_apart(&mut given, [true, false], 0.9);
        assert!(close(given[0][0][0], -0.24) && close(given[0][0][1], -0.32));
        assert_eq!(given[1][0], at(0.3, 0.4));
        // Off.
        let mut off = [vec![at(0.0, 0.0)], vec![at(0.1, 0.0)]];
        keep_apart(&mut off, [true, true], 0.0);
        assert_eq!(off[1][0], at(0.1, 0.0));
    }

    fn row(x: f64, z: f64) -> Vec<f32> {
        let mut r = vec![0.0; dyad_data::layout::MOTION_DIM];
        r[ROOT.start] = x as f32;
        r[ROOT.start + 1] = 0.9;
        r[ROOT.start + 2] = z as f32;
        r
    }

    #[test]
    fn the_guard_keeps_roots_apart_and_the_midpoint_near_home() {
        // Frame 0: roots 0.1 m apart (< 0.33): 0.115 m more each along x. Frame 1: the pair's
        // midpoint 4 m out along z (> 3): both back by 1 m. Frame 2: fine, untouched.
        let mut a = vec![row(0.0, 0.0), row(-0.5, 4.0), row(-0.5, 1.0)];
        let mut b = vec![row(0.1, 0.0), row(0.5, 4.0), row(0.5, 1.0)];
        let before = (a[2].clone(), b[2].clone());
        guard_roots([&mut a, &mut b], [true, true], (0.0, 0.0), 0.6, 2.0);
        let close = |v: f32, w: f64| (f64::from(v) - w).abs() < 1e-6;
        assert!(close(a[0][ROOT.start], -0.115) && close(b[0][ROOT.start], 0.215));
        assert!(close(a[1][ROOT.start + 2], 3.0) && close(b[1][ROOT.start + 2], 3.0));
        assert_eq!((a[2].clone(), b[2].clone()), before);
        assert_eq!(a[0][ROOT.start + 1], 0.9, "height kept");
        // A given B: A takes the whole separation and no leash applies.
        let mut a = vec![row(0.0, 0.0), row(-0.5, 4.0)];
        let mut b = vec![row(0.1, 0.0), row(0.5, 4.0)];
        guard_roots([&mut a, &mut b], [true, false], (0.0, 0.0), 0.6, 2.0);
        assert!(close(a[0][ROOT.start], -0.23) && close(b[0][ROOT.start], 0.1));
        assert!(close(a[1][ROOT.start + 2], 4.0));
    }

    #[test]
    fn the_leashed_paths_step_back_over_the_window() {
        let anchor = [at(-0.75, 0.0), at(0.75, 0.0)];
        let last = [at(-0.75, 3.0), at(0.75, 3.0)];
        let mut paths = [vec![at(-0.75, 3.0); 4], vec![at(0.75, 3.0); 4]];
        leash_paths(&mut paths, &anchor, last, 2.0, 0.4);
        // 3 m out: 2 m wanted, 0.4 m allowed, ramped over 4 frames along -z.
        for (k, row) in paths[1].iter().enumerate() {
            let want = 3.0 - 0.4 * (k + 1) as f64 / 4.0;
            assert!((f64::from(row[1]) - want).abs() < 1e-6, "{k}: {}", row[1]);
            assert!((f64::from(row[0]) - 0.75).abs() < 1e-6);
            assert!((row_yaw(row) - 0.4).abs() < 1e-6);
        }
        let mut near = [vec![at(-0.75, 1.0); 4], vec![at(0.75, 1.0); 4]];
        let before = near.clone();
        leash_paths(
            &mut near,
            &anchor,
            [at(-0.75, 1.0), at(0.75, 1.0)],
            2.0,
            0.4,
        );
        assert_eq!(near, before, "inside the circle");
    }

    #[test]
    fn the_leash_pulls_the_pair_home_only_outside_its_radius() {
        let anchor = [at(-0.75, 0.0), at(0.75, 0.0)];
        // The midpoint 3 m from home along +z, radius 2: back to 1 m, but at most 0.75 m.
        let last = [at(-0.75, 3.0), at(0.75, 3.0)];
        let t = leash_targets(&anchor, last, [None, None], 2.0, 0.75);
        assert_eq!(t, [Some((-0.75, 2.25)), Some((0.75, 2.25))]);
        // A target of the user's own stays.
        let t = leash_targets(&anchor, last, [Some((5.0, 5.0)), None], 2.0, 0.75);
        assert_eq!(t, [Some((5.0, 5.0)), Some((0.75, 2.25))]);
        // 1.1 m from home is inside the circle; 2.1 m out wants 1.1 m back to half the
        // radius and gets the cap, 0.75 m.
        let near = [at(-0.75, 1.1), at(0.75, 1.1)];
        assert_eq!(
            leash_targets(&anchor, near, [None, None], 2.0, 0.75),
            [None, None],
            "inside the circle: no target"
        );
        let t = leash_targets(
            &anchor,
            [at(-0.75, 2.1), at(0.75, 2.1)],
            [None, None],
            2.0,
            0.75,
        );
        let [Some((_, z)), _] = t else {
            panic!("{t:?}")
        };
        assert!((z - 2.1 + 0.75).abs() < 1e-6, "{z}");
        assert_eq!(
            leash_targets(&anchor, last, [None, None], 0.0, 0.75),
            [None, None]
        );
    }
}
