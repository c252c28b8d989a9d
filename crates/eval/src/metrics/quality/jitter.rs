//! Jitter: how hard the upper body shakes, as the distribution of its joints' jerk and
//! acceleration on the raw (unsmoothed) positions.
//!
//! Per person and upper-body joint (the 11 joints of BA, [`Skeleton::upper_body`]), the
//! magnitude of the third difference (jerk, m/s^3) and of the second difference
//! (acceleration, m/s^2) at every frame where it is defined ([`super::signal`]); the figures
//! are the median and the 95th percentile of all those values pooled over joints, frames and
//! persons. Smooth motion has a small jerk, per-frame noise a huge one (jerk grows with
//! `fps^3`): white noise of 1 cm at 30 fps has a median jerk near 1,000 m/s^3 where human
//! motion has a few m/s^3.

use dyad_data::skeleton::Skeleton;

use super::signal::{acceleration_magnitudes, jerk_magnitudes, percentile};
use crate::error::MetricError;
use crate::metrics::check_clips;
use crate::positions::JointPositions;

/// The four jitter figures of a set of persons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jitter {
    /// Median upper-body joint jerk, m/s^3.
    pub jerk_p50: f64,
    /// 95th percentile of the upper-body joint jerk, m/s^3.
    pub jerk_p95: f64,
    /// Median upper-body joint acceleration, m/s^2.
    pub accel_p50: f64,
    /// 95th percentile of the upper-body joint acceleration, m/s^2.
    pub accel_p95: f64,
}

/// The jitter figures (module docs) of every person in `clips`; an error when no person has
/// the four frames a jerk needs.
pub fn jitter(skeleton: &Skeleton, clips: &[&JointPositions]) -> Result<Jitter, MetricError> {
    check_clips("jitter", skeleton, clips.iter().copied())?;
    let joints = skeleton.upper_body();
    if joints.is_empty() {
        return Err(MetricError::MissingJoint {
            metric: "jitter",
            joint: "Spine2 (the upper-body joints of BA)".into(),
        });
    }
    let (mut jerk, mut accel) = (Vec::new(), Vec::new());
    for c in clips {
        for &j in &joints {
            let p: Vec<_> = (0..c.frames()).map(|f| c.at(f, j)).collect();
            jerk.extend(jerk_magnitudes(&p, c.fps()));
            accel.extend(acceleration_magnitudes(&p, c.fps()));
        }
    }
    let too_few = || MetricError::TooFew {
        metric: "jitter",
        what: "persons with 4 or more frames",
        need: 1,
        got: 0,
    };
    Ok(Jitter {
        jerk_p50: percentile(&jerk, 0.5).ok_or_else(too_few)?,
        jerk_p95: percentile(&jerk, 0.95).ok_or_else(too_few)?,
        accel_p50: percentile(&accel, 0.5).ok_or_else(too_few)?,
        accel_p95: percentile(&accel, 0.95).ok_or_else(too_few)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{posed, rest_frames};
    use dyad_data::rotation::Vec3;

    #[test]
    fn a_cubic_sway_has_its_known_jerk_and_a_still_pose_none() {
        let rig = Skeleton::mixamo();
        // Every joint moves along x as 0.5 t^3: jerk 3 m/s^3, acceleration 3 t m/s^2.
        let fps = 30.0;
        let clip = posed(&rig, 60, |f, _, p| {
            let t = f as f64 / fps;
            p + Vec3::new(0.5 * t * t * t, 0.0, 0.0)
        });
        let j = jitter(&rig, &[&clip]).unwrap();
        assert!((j.jerk_p50 - 3.0).abs() < 1e-6, "{j:?}");
        assert!((j.jerk_p95 - 3.0).abs() < 1e-6, "{j:?}");
        // Acceleration at frames 1..=58: 3 t, median at t = 29.5 / 30 s.
        assert!((j.accel_p50 - 3.0 * 29.5 / 30.0).abs() < 1e-6, "{j:?}");
        // p95 of the 11 x 58 pooled values: sorted index 0.95 * 637 = 605.15, between the
        // values 605 and 606, both frame 56's (11 joints a frame): 3 * 56 / 30.
        assert!((j.accel_p95 - 3.0 * 56.0 / 30.0).abs() < 1e-6, "{j:?}");
        let still = JointPositions::from_frames(rig.len(), fps, &rest_frames(&rig, 30));
        let s = jitter(&rig, &[&still]).unwrap();
        assert!(s.jerk_p50 < 1e-9 && s.accel_p95 < 1e-9, "{s:?}");
        let short = still.slice(0, 3);
        assert!(jitter(&rig, &[&short]).is_err());
    }

    #[test]
    fn per_frame_jitter_of_the_upper_body_counts_and_of_the_legs_does_not() {
        let rig = Skeleton::mixamo();
        let upper = &rig.upper_body();
        // +-1 cm along x, alternating every frame: jerk |1 + 3 + 3 + 1| cm * 30^3 = 2160
        // m/s^3, acceleration |1 + 2 + 1| cm * 30^2 = 36 m/s^2 on every frame.
        let shake = |on_upper: bool| {
            posed(&rig, 40, move |f, j, p| {
                let sign = if f % 2 == 0 { 1.0 } else { -1.0 };
                if upper.contains(&j) == on_upper {
                    p + Vec3::new(0.01 * sign, 0.0, 0.0)
                } else {
                    p
                }
            })
        };
        let j = jitter(&rig, &[&shake(true)]).unwrap();
        for v in [j.jerk_p50, j.jerk_p95] {
            assert!((v - 2160.0).abs() < 1e-6, "{j:?}");
        }
        for v in [j.accel_p50, j.accel_p95] {
            assert!((v - 36.0).abs() < 1e-6, "{j:?}");
        }
        let legs = jitter(&rig, &[&shake(false)]).unwrap();
        assert!(legs.jerk_p95 < 1e-9 && legs.accel_p95 < 1e-9, "{legs:?}");
    }
}
