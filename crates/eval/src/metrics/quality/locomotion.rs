//! Locomotion: how much a person walks, from its root's floor path.
//!
//! Per person: the root's floor projection `(x, 0, z)`, Gaussian-smoothed with sigma 3 frames,
//! and its speed by central differences ([`super::signal`]), m/s; the smoothing removes
//! per-frame root jitter, which would otherwise read as walking.
//!
//! - **standing fraction**: the fraction of person-frames with that speed below 0.05 m/s
//!   ([`STANDING_SPEED`]), in [0, 1].
//! - **root speed**: the mean of that speed over person-frames, m/s.

use dyad_data::skeleton::Skeleton;

use super::signal::{SMOOTH_SIGMA, floor, mean, smooth, speed, velocity};
use crate::error::MetricError;
use crate::metrics::{check_clips, root_joint};
use crate::positions::JointPositions;

/// Below this smoothed root speed a person stands, m/s.
pub const STANDING_SPEED: f64 = 0.05;

/// The smoothed floor velocity of the root per frame (module docs), m/s.
pub fn root_velocity(skeleton: &Skeleton, clip: &JointPositions) -> Vec<dyad_data::rotation::Vec3> {
    let root = root_joint(skeleton);
    let path: Vec<_> = (0..clip.frames())
        .map(|f| floor(clip.at(f, root)))
        .collect();
    velocity(&smooth(&path, SMOOTH_SIGMA), clip.fps())
}

/// The smoothed floor speed of the root per frame, m/s.
pub fn root_speed_per_frame(skeleton: &Skeleton, clip: &JointPositions) -> Vec<f64> {
    let root = root_joint(skeleton);
    let path: Vec<_> = (0..clip.frames())
        .map(|f| floor(clip.at(f, root)))
        .collect();
    speed(&smooth(&path, SMOOTH_SIGMA), clip.fps())
}

/// Standing fraction and mean root speed (module docs) of every person in `clips`.
pub fn locomotion(
    skeleton: &Skeleton,
    clips: &[&JointPositions],
) -> Result<(f64, f64), MetricError> {
    check_clips("locomotion", skeleton, clips.iter().copied())?;
    let speeds: Vec<f64> = clips
        .iter()
        .flat_map(|c| root_speed_per_frame(skeleton, c))
        .collect();
    let standing = speeds.iter().filter(|&&s| s < STANDING_SPEED).count();
    let mean_speed = mean(&speeds).ok_or(MetricError::TooFew {
        metric: "locomotion",
        what: "frames",
        need: 1,
        got: 0,
    })?;
    Ok((standing as f64 / speeds.len() as f64, mean_speed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{FPS, placed};

    #[test]
    fn standing_then_walking_at_a_known_speed() {
        let rig = Skeleton::mixamo();
        let still = placed(&rig, 90, |_| (0.5, -1.0, 0.3));
        assert_eq!(locomotion(&rig, &[&still]).unwrap(), (1.0, 0.0));
        // Walking along z at 0.8 m/s: every frame moves (the clamped ends slow down to about
        // half, still above 0.05 m/s), mean speed just under 0.8.
        let walk = placed(&rig, 300, |f| (0.0, 0.8 * f as f64 / FPS, 0.0));
        let (standing, speed) = locomotion(&rig, &[&walk]).unwrap();
        assert_eq!(standing, 0.0);
        assert!(speed > 0.75 && speed <= 0.8 + 1e-9, "{speed}");
        // Pooled over persons: half of the person-frames stand.
        let (standing, _) = locomotion(&rig, &[&still.slice(0, 90), &walk.slice(0, 90)]).unwrap();
        assert!((standing - 0.5).abs() < 1e-12);
        // A root jittering by +-5 mm per frame stands: the smoothing removes it.
        let jitter = placed(&rig, 90, |f| {
            (if f % 2 == 0 { 0.005 } else { -0.005 }, 0.0, 0.0)
        });
        assert_eq!(locomotion(&rig, &[&jitter]).unwrap().0, 1.0);
    }
}
