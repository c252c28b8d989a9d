//! Gesture size: how fast the hands move relative to the body, and whether they move more
//! while the person speaks than while it listens.
//!
//! Per person and hand (LeftHand, RightHand): the hand's offset from the root,
//! `r[f] = hand[f] - root[f]` (world axes, so walking does not count but turning the whole
//! body does), Gaussian-smoothed with sigma 3 frames, then its speed by central differences
//! (m/s; [`super::signal`]). The smoothing keeps gestures (0.3-2 Hz) and removes per-frame
//! jitter, so a shaking but otherwise frozen body has small hand speeds.
//!
//! - **hand speed p50 / p95**: the median and 95th percentile of those speeds, pooled over
//!   both hands, frames and persons (m/s).
//! - **speak/listen ratio**: per person-frame the mean speed of its two hands; the mean over
//!   the frames where the person's own voice is active ([`super::voice`]) divided by the
//!   mean over the frames where it is not, pooled over persons (dimensionless; 1 = the hands
//!   ignore the own voice).

use dyad_data::skeleton::Skeleton;

use super::signal::{SMOOTH_SIGMA, mean, percentile, smooth, speed};
use crate::error::MetricError;
use crate::metrics::{check_clips, joints_by_name, root_joint};
use crate::positions::{JointPositions, PersonSample};

/// The hands whose speed is measured.
pub const HAND_JOINTS: [&str; 2] = ["LeftHand", "RightHand"];

/// Smoothed root-relative speed of each hand per frame, `[hand][frame]`, m/s.
pub fn hand_speeds(
    skeleton: &Skeleton,
    clip: &JointPositions,
) -> Result<[Vec<f64>; 2], MetricError> {
    let hands = joints_by_name("hand speed", skeleton, &HAND_JOINTS)?;
    let root = root_joint(skeleton);
    Ok([hands[0], hands[1]].map(|h| {
        let rel: Vec<_> = (0..clip.frames())
            .map(|f| clip.at(f, h) - clip.at(f, root))
            .collect();
        speed(&smooth(&rel, SMOOTH_SIGMA), clip.fps())
    }))
}

/// Median and 95th percentile of the smoothed root-relative hand speed (module docs), m/s.
pub fn hand_speed_percentiles(
    skeleton: &Skeleton,
    clips: &[&JointPositions],
) -> Result<(f64, f64), MetricError> {
    check_clips("hand speed", skeleton, clips.iter().copied())?;
    let mut all = Vec::new();
    for c in clips {
        let [l, r] = hand_speeds(skeleton, c)?;
        all.extend(l);
        all.extend(r);
    }
    match (percentile(&all, 0.5), percentile(&all, 0.95)) {
        (Some(p50), Some(p95)) => Ok((p50, p95)),
        _ => Err(MetricError::TooFew {
            metric: "hand speed",
            what: "frames",
            need: 1,
            got: 0,
        }),
    }
}

/// The speak/listen ratio of the hand speed (module docs). An error when the persons never
/// speak or never listen (nothing to compare) or their hands never move while listening.
pub fn speak_listen_ratio(
    skeleton: &Skeleton,
    persons: &[&PersonSample],
) -> Result<f64, MetricError> {
    check_clips(
        "speak/listen",
        skeleton,
        persons.iter().map(|p| &p.positions),
    )?;
    let (mut speaking, mut listening) = (Vec::new(), Vec::new());
    for p in persons {
        let [l, r] = hand_speeds(skeleton, &p.positions)?;
        for (f, &active) in p.voice.iter().enumerate().take(l.len()) {
            let v = 0.5 * (l[f] + r[f]);
            if active {
                speaking.push(v);
            } else {
                listening.push(v);
            }
        }
    }
    let too_few = |what| MetricError::TooFew {
        metric: "speak/listen",
        what,
        need: 1,
        got: 0,
    };
    let s = mean(&speaking).ok_or_else(|| too_few("frames with the own voice active"))?;
    let l = mean(&listening).ok_or_else(|| too_few("frames with the own voice silent"))?;
    if l <= 0.0 {
        return Err(too_few("listening frames with moving hands"));
    }
    Ok(s / l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{FPS, posed};
    use dyad_data::rotation::Vec3;

    fn is_hand(rig: &Skeleton, j: usize) -> bool {
        HAND_JOINTS.iter().any(|n| rig.index_of(n) == Some(j))
    }

    #[test]
    fn a_hand_circling_at_a_known_speed_and_walking_does_not_count() {
        let rig = Skeleton::mixamo();
        // Both hands circle with radius 0.2 m at 1 rad/s (speed 0.2 m/s) while the whole body
        // walks along x at 1 m/s: the root-relative speed is the circle's, 0.2 m/s (the
        // Gaussian shrinks a circle's radius by exp(-w^2 sigma^2 / 2), w = 1/30 rad/frame).
        let clip = posed(&rig, 300, |f, j, p| {
            let t = f as f64 / FPS;
            let walk = Vec3::new(t, 0.0, 0.0);
            if is_hand(&rig, j) {
                p + walk + Vec3::new(0.2 * t.cos(), 0.2 * t.sin(), 0.0)
            } else {
                p + walk
            }
        });
        let (p50, p95) = hand_speed_percentiles(&rig, &[&clip]).unwrap();
        let shrink = (-(3.0f64 / 30.0).powi(2) / 2.0).exp();
        assert!((p50 - 0.2 * shrink).abs() < 2e-3, "{p50}");
        assert!(p95 < 0.2 + 1e-3, "{p95}");
    }

    #[test]
    fn hands_twice_as_fast_while_speaking_give_two() {
        let rig = Skeleton::mixamo();
        // Hands swing at 2 rad/s for the first 150 frames, 1 rad/s after; the voice is on for
        // the first 150 frames. Same amplitude: the speed doubles, so the ratio is about 2.
        let clip = posed(&rig, 300, |f, j, p| {
            let t = f as f64 / FPS;
            let phase = if f < 150 {
                2.0 * t
            } else {
                1.0 * (t - 5.0) + 10.0
            };
            if is_hand(&rig, j) {
                p + Vec3::new(0.1 * phase.sin(), 0.1 * phase.cos(), 0.0)
            } else {
                p
            }
        });
        let voice: Vec<bool> = (0..300).map(|f| f < 150).collect();
        let person = PersonSample {
            positions: clip,
            audio_beats: vec![],
            voice,
        };
        let ratio = speak_listen_ratio(&rig, &[&person]).unwrap();
        assert!((ratio - 2.0).abs() < 0.08, "{ratio}");
        let silent = PersonSample {
            voice: vec![false; 300],
            ..person.clone()
        };
        assert!(speak_listen_ratio(&rig, &[&silent]).is_err());
    }
}
