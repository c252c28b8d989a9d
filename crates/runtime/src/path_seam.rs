//! The path seam (issue 24, dyad's addition; `docs/runtime.md`, "The path seam"): the
//! trajectory model's sampled path is moved to start where the person's own path continues,
//! so the blended control path does not jump at every window.

use dyad_data::layout::TRAJ_DIM;

/// The default [`LoopConfig::path_seam`]: the whole 45-frame window. Measured on three
/// benchmark models (docs/runtime.md, "The path seam"): median jerk -26 to -43 %.
pub const PATH_SEAM: usize = 45;

/// Moves `input` (a sampled path, world space) by the floor offset from its first row to
/// `start` (where the person's own path continues), fading the offset out with a smoothstep
/// over `frames` frames: row k moves by `(1 - smoothstep(k / frames)) * offset`. Positions only;
/// the facing is the input's. Unchanged with `frames = 0`.
///
/// Why (issue 24): the trajectory model's first sampled row is off the person's path by its
/// error (centimetres), so `P_blend` jumps by `alpha` times that at every window; with the root
/// on the control path (`model.root_from_trajectory`) the jump becomes a jerk spike at every
/// window's first frames that dead blending spreads over only 8 frames.
pub fn path_seam(input: &mut [[f32; TRAJ_DIM]], start: &[f32; TRAJ_DIM], frames: usize) {
    let (Some(first), true) = (input.first().copied(), frames > 0) else {
        return;
    };
    let (dx, dz) = (start[0] - first[0], start[1] - first[1]);
    for (k, row) in input.iter_mut().enumerate() {
        let x = (k as f32 / frames as f32).min(1.0);
        let w = 1.0 - x * x * (3.0 - 2.0 * x);
        row[0] += w * dx;
        row[1] += w * dz;
    }
}

#[cfg(test)]
mod tests {
    use super::path_seam;
    use dyad_data::dataset::trajectory::trajectory_row;

    #[test]
    fn the_path_seam_starts_the_path_at_the_own_path_and_fades_out() {
        // A straight walk along +x from (1, 2); the own path continues at (1.1, 1.9).
        let walk = |k: usize| trajectory_row(1.0 + 0.02 * k as f64, 2.0, 0.3);
        let mut path: Vec<_> = (0..10).map(walk).collect();
        let start = trajectory_row(1.1, 1.9, 0.0);
        path_seam(&mut path, &start, 4);
        // Row 0 moves by the whole offset (0.1, -0.1); row 2 by half (smoothstep(0.5) = 0.5);
        // rows 4.. not at all; the facing is the path's own.
        assert!((path[0][0] - 1.1).abs() < 1e-6 && (path[0][1] - 1.9).abs() < 1e-6);
        assert!((path[2][0] - (1.04 + 0.05)).abs() < 1e-6, "{}", path[2][0]);
        assert!((path[2][1] - 1.95).abs() < 1e-6);
        for (k, row) in path.iter().enumerate().skip(4) {
            assert_eq!(*row, walk(k), "row {k}");
        }
        assert_eq!(path[1][2..], walk(1)[2..]);
        // The offset shrinks monotonically; 0 frames leave the path as it is.
        let shifts: Vec<f32> = (0..5).map(|k| path[k][1] - 2.0).collect();
        assert!(shifts.windows(2).all(|w| w[0] <= w[1]), "{shifts:?}");
        let mut same: Vec<_> = (0..10).map(walk).collect();
        path_seam(&mut same, &start, 0);
        assert_eq!(same, (0..10).map(walk).collect::<Vec<_>>());
    }
}
