//! The activity level f of a pair (SPEC 4.4, supplementary "Trajectory Prediction": "the
//! statistical moving distance of the two persons ... normalised as a scalar", in [0, 10]).
//!
//! f is a *global* level of a conversation, not of a moment: the mean over the persons of
//! their root path length on the floor (the smoothed trajectory, [`super::trajectory`]) divided
//! by the clip's duration, mapped linearly so that [`ACTIVITY_FULL_SPEED`] m/s is 10, clamped
//! to [0, 10]. Where it is used (issue 23):
//! - training: every window of a clip carries its clip's level ([`super::WindowDataset`]);
//!   before issue 23 each window carried the speed of its own 45 future frames, which told
//!   G_traj when to move rather than how lively the whole conversation is;
//! - evaluation (`dyad eval`): each ground-truth clip's own level, as a user who wants that
//!   conversation would set it;
//! - `dyad generate`: the user's `--activity`, by default the median level of the training
//!   data's two-person clips, stored in every checkpoint and bundle (`activity_median` of the
//!   inference manifest). A model trained before issue 23 has no median; it falls back to its
//!   stored `activity_mean`, the mean of its per-window levels.

use crate::layout::TRAJ_DIM;

/// Walking speed (m/s) that maps to activity level 10.
pub const ACTIVITY_FULL_SPEED: f64 = 1.5;

/// The floor path length (metres) of trajectory rows `[frames * 8]`.
pub fn path_length(trajectory: &[f32]) -> f64 {
    trajectory
        .chunks_exact(TRAJ_DIM)
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| f64::from(w[1][0] - w[0][0]).hypot(f64::from(w[1][1] - w[0][1])))
        .sum()
}

/// The level of a mean speed (m/s): `10 * speed / ACTIVITY_FULL_SPEED`, clamped to [0, 10].
pub fn level_of_speed(speed: f64) -> f32 {
    (10.0 * speed / ACTIVITY_FULL_SPEED).clamp(0.0, 10.0) as f32
}

/// The activity level of a clip from each person's trajectory rows (`[frames * 8]` each, the
/// same frame count) at `fps` (module docs). A clip of fewer than two frames is 0.
pub fn clip_activity(persons: &[&[f32]], fps: f64) -> f32 {
    let frames = persons.first().map_or(0, |p| p.len() / TRAJ_DIM);
    if frames < 2 || persons.is_empty() {
        return 0.0;
    }
    let seconds = (frames - 1) as f64 / fps;
    let mean_length = persons.iter().map(|p| path_length(p)).sum::<f64>() / persons.len() as f64;
    level_of_speed(mean_length / seconds)
}

/// The median of `levels` (the mean of the two middle values for an even count); `None` when
/// empty.
pub fn median(levels: &[f32]) -> Option<f32> {
    let mut sorted: Vec<f32> = levels.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return None;
    }
    sorted.sort_by(f32::total_cmp);
    let n = sorted.len();
    Some(if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::trajectory::trajectory_row;

    fn walk(frames: usize, metres_per_frame: f64) -> Vec<f32> {
        (0..frames)
            .flat_map(|t| trajectory_row(metres_per_frame * t as f64, 1.0, 0.3))
            .collect()
    }

    #[test]
    fn the_level_is_the_pairs_mean_speed_on_the_scale() {
        // A walks 0.3 m/s for 100 frames, B stands: mean 0.15 m/s -> 10 * 0.15 / 1.5 = 1.
        let (a, b) = (walk(101, 0.01), walk(101, 0.0));
        assert!((clip_activity(&[&a, &b], 30.0) - 1.0).abs() < 1e-5);
        // 3 m/s is past the top of the scale.
        assert_eq!(clip_activity(&[&walk(31, 0.1)], 30.0), 10.0);
        assert_eq!(clip_activity(&[&walk(1, 0.1)], 30.0), 0.0);
        assert!((path_length(&walk(11, 0.02)) - 0.2).abs() < 1e-6);
    }

    #[test]
    fn medians_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
