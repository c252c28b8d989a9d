//! Constraints of the pair on each window's control paths (issue 23; not in the paper):
//! personal space and the leash to where the conversation started.
//!
//! - [`keep_apart`]: wherever the two blended control paths `P_blend` come closer than
//!   `min_distance`, both are pushed apart along the line between them by half the deficit
//!   each (the whole deficit on the generated person when the other is given). The motion
//!   model follows its path, so the roots keep about that distance: without it the trained
//!   model of `experiments/longrun.toml` let a facing pair creep into each other within a
//!   minute (roots 2 mm apart), where the ground truth stops at 0.4-0.8 m.
//! - [`leash_targets`]: when the pair's midpoint has left the circle of `radius` metres about
//!   its start midpoint (the persons' anchors), the trajectory model gets a target for each
//!   person without a target of its own: its last position moved towards home, so that the
//!   midpoint heads back to half the radius, by at most `max_step` metres per window. The
//!   trajectory model learned targets (the window's end position, given half the time in
//!   training), so the pair walks back as it walks anywhere. Inside the circle the targets
//!   stay as the user gave them (the null token when none).

use dyad_data::dataset::trajectory::{row_yaw, trajectory_row};
use dyad_data::layout::TRAJ_DIM;

/// Pushes the two paths apart frame by frame so that their positions are at least
/// `min_distance` apart (module docs); `movable[i]` false keeps person i's path (a given
/// person). Facings are kept. `min_distance <= 0` changes nothing.
pub fn keep_apart(paths: &mut [Vec<[f32; TRAJ_DIM]>; 2], movable: [bool; 2], min_distance: f64) {
    if min_distance <= 0.0 || !movable.iter().any(|&m| m) {
        return;
    }
    let share = match movable {
        [true, true] => [0.5, 0.5],
        [true, false] => [1.0, 0.0],
        _ => [0.0, 1.0],
    };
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
