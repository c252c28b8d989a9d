//! Turn taking: when the partner starts to speak, does the new listener turn its upper body
//! towards it?
//!
//! Per person and frame, the floor facings of the hips (`(LeftUpLeg - RightUpLeg) x y`, as
//! [`super::facing`]) and of the shoulders (`(LeftShoulder - RightShoulder) x y`), each
//! vector Gaussian-smoothed with sigma 3 frames. The *twist* is the signed angle (degrees,
//! positive to the left) of the shoulders' facing from the hips'; the *bearing* of the
//! partner is the signed angle of the floor direction to its root from the hips' facing. Both
//! are relative to the body, so a body that the scene turns (walking, turning on the spot)
//! does not count, only the upper body turning on it — what a head turning towards someone
//! looks like from outside (the neck and head follow the shoulders; their own yaw is not
//! visible in joint positions).
//!
//! A *turn change* is a frame `t0` on which person Y's own voice becomes active after at least
//! 0.5 s of silence ([`QUIET_BEFORE_S`]) and stays active for at least 0.5 s of the second
//! after, while person X's voice was active for at least 0.5 s of the 1.5 s before
//! ([`SPOKE_FOR_S`], [`SPOKE_WITHIN_S`]: both hold a turn; a backchannel is shorter), with a
//! full second of clip after it: X becomes the listener of the new speaker Y. It *needs a turn* when Y's bearing from X is at least 20 deg to one side
//! ([`NEEDS_TURN_DEG`]; face to face there is nothing to turn), and X *responds* when its
//! twist moves at least 10 deg ([`TURN_DEG`]) towards that side on some frame within 1 s after
//! `t0` ([`RESPONSE_S`]).
//!
//! **turn response**: the fraction of the turn changes that need a turn on which the listener
//! responds, over both directions of every pair, in [0, 1]. Undefined without such turn
//! changes.

use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;

use super::signal::{SMOOTH_SIGMA, floor, smooth};
use crate::error::MetricError;
use crate::metrics::{check_clips, joints_by_name, root_joint};
use crate::positions::{JointPositions, PersonSample};

/// The new speaker was silent at least this long before a turn change, seconds.
pub const QUIET_BEFORE_S: f64 = 0.5;
/// The new listener's voice was active for [`SPOKE_FOR_S`] of this long before a turn
/// change, seconds.
pub const SPOKE_WITHIN_S: f64 = 1.5;
/// ... seconds of it.
pub const SPOKE_FOR_S: f64 = 0.5;
/// A turn change needs a turn when the new speaker is at least this far to one side, degrees.
pub const NEEDS_TURN_DEG: f64 = 20.0;
/// The listener responds when its twist moves at least this towards the speaker, degrees.
pub const TURN_DEG: f64 = 10.0;
/// ... within this long after the turn change, seconds.
pub const RESPONSE_S: f64 = 1.0;

/// The signed angle from floor direction `from` to `to`, degrees, positive to the left
/// (counter-clockwise seen from above, +z towards +x).
fn signed(from: Vec3, to: Vec3) -> f64 {
    let cross = from.z * to.x - from.x * to.z;
    cross.atan2(from.x * to.x + from.z * to.z).to_degrees()
}

/// Smoothed floor facing of the line from joint `l` to joint `r` (module docs).
fn facing(clip: &JointPositions, l: usize, r: usize, n: usize) -> Vec<Vec3> {
    let raw: Vec<Vec3> = (0..n)
        .map(|f| floor((clip.at(f, l) - clip.at(f, r)).cross(Vec3::Y)).normalize_or_zero())
        .collect();
    smooth(&raw, SMOOTH_SIGMA)
}

/// Per frame, `me`'s twist and the bearing of `partner` (module docs), degrees.
pub fn twist_and_bearing(
    skeleton: &Skeleton,
    me: &JointPositions,
    partner: &JointPositions,
) -> Result<(Vec<f64>, Vec<f64>), MetricError> {
    let j = joints_by_name(
        "turn response",
        skeleton,
        &["LeftUpLeg", "RightUpLeg", "LeftShoulder", "RightShoulder"],
    )?;
    let root = root_joint(skeleton);
    let n = me.frames().min(partner.frames());
    let (hips, shoulders) = (facing(me, j[0], j[1], n), facing(me, j[2], j[3], n));
    let twist = (0..n).map(|f| signed(hips[f], shoulders[f])).collect();
    let bearing = (0..n)
        .map(|f| signed(hips[f], floor(partner.at(f, root) - me.at(f, root))))
        .collect();
    Ok((twist, bearing))
}

/// The turn changes from `speaker` (X, becoming the listener) to `next` (Y) (module docs):
/// the frames `t0`.
pub fn turn_changes(speaker: &[bool], next: &[bool], fps: f64) -> Vec<usize> {
    let n = speaker.len().min(next.len());
    let quiet = (QUIET_BEFORE_S * fps).round() as usize;
    let within = (SPOKE_WITHIN_S * fps).round() as usize;
    let held = (SPOKE_FOR_S * fps).round() as usize;
    let after = (RESPONSE_S * fps).round() as usize;
    (quiet.max(within)..n.saturating_sub(after))
        .filter(|&t| next[t] && next[t - quiet..t].iter().all(|&v| !v))
        .filter(|&t| speaker[t - within..t].iter().filter(|&&v| v).count() >= held)
        .filter(|&t| next[t..t + after].iter().filter(|&&v| v).count() >= held)
        .collect()
}

/// The turn response (module docs) of `pairs`.
pub fn turn_response(
    skeleton: &Skeleton,
    pairs: &[(&PersonSample, &PersonSample)],
) -> Result<f64, MetricError> {
    check_clips(
        "turn response",
        skeleton,
        pairs.iter().flat_map(|(a, b)| [&a.positions, &b.positions]),
    )?;
    let (mut needed, mut responded) = (0usize, 0usize);
    for (a, b) in pairs {
        for (x, y) in [(a, b), (b, a)] {
            let fps = x.positions.fps();
            let (twist, bearing) = twist_and_bearing(skeleton, &x.positions, &y.positions)?;
            let after = (RESPONSE_S * fps).round() as usize;
            for t0 in turn_changes(&x.voice, &y.voice, fps) {
                if t0 + after >= twist.len() || bearing[t0].abs() < NEEDS_TURN_DEG {
                    continue;
                }
                needed += 1;
                let side = bearing[t0].signum();
                let turned = twist[t0 + 1..=t0 + after]
                    .iter()
                    .map(|&w| side * (w - twist[t0]))
                    .fold(f64::NEG_INFINITY, f64::max);
                if turned >= TURN_DEG {
                    responded += 1;
                }
            }
        }
    }
    if needed == 0 {
        return Err(MetricError::TooFew {
            metric: "turn response",
            what: "turn changes with the new speaker 20 deg or more to the listener's side",
            need: 1,
            got: 0,
        });
    }
    Ok(responded as f64 / needed as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::quality::testing::{FPS, placed};
    use std::f64::consts::FRAC_PI_2;

    fn person(positions: JointPositions, voice: Vec<bool>) -> PersonSample {
        PersonSample {
            positions,
            audio_beats: vec![],
            voice,
        }
    }

    #[test]
    fn turn_changes_need_a_quiet_new_speaker_and_a_recent_old_one() {
        // X speaks 0..40, Y from 60 (quiet for 20 frames before): one change at 60 (X was
        // active on 25 of the 45 frames before).
        let x: Vec<bool> = (0..150).map(|f| f < 40).collect();
        let y: Vec<bool> = (0..150).map(|f| f >= 60).collect();
        assert_eq!(turn_changes(&x, &y, FPS), vec![60]);
        // X stopped long before Y starts (4 active frames in the 1.5 s before): none.
        let late: Vec<bool> = (0..150).map(|f| f >= 81).collect();
        assert!(turn_changes(&x, &late, FPS).is_empty());
        // X only said a short backchannel (8 frames) before Y's turn, or Y only answers with
        // one: not a turn change.
        let backchannel: Vec<bool> = (0..150).map(|f| (45..53).contains(&f)).collect();
        let after: Vec<bool> = (0..150).map(|f| f >= 70).collect();
        assert!(turn_changes(&backchannel, &after, FPS).is_empty());
        let short: Vec<bool> = (0..150).map(|f| (60..68).contains(&f)).collect();
        assert!(turn_changes(&x, &short, FPS).is_empty());
        // Too close to the end of the clip for a second of response.
        let end: Vec<bool> = (0..150).map(|f| f >= 130).collect();
        let x2: Vec<bool> = (0..150).map(|f| (100..120).contains(&f)).collect();
        assert!(turn_changes(&x2, &end, FPS).is_empty());
    }

    #[test]
    fn a_listener_whose_upper_body_turns_to_the_new_speaker_responds() {
        let rig = Skeleton::mixamo();
        let frames = 150;
        let spine = rig.index_of("Spine").unwrap();
        // X at the origin faces +z; Y stands 1.2 m to its left side (+x is X's left: the rest
        // pose faces +z with its left hip at +x), bearing +90 deg. From frame 60 (the turn
        // change) X twists its upper body (every joint below Spine) by `twist(f)` about the
        // vertical through its root.
        let body = |twist: &dyn Fn(usize) -> f64| {
            crate::metrics::quality::testing::posed(&rig, frames, |f, j, p| {
                if rig.is_ancestor(spine, j) {
                    let q = dyad_data::rotation::Quat::from_axis_angle(Vec3::Y, twist(f));
                    let root = Vec3::new(0.0, p.y, 0.0);
                    q.rotate(p - root) + root
                } else {
                    p
                }
            })
        };
        let towards = |f: usize| ((f as f64 - 60.0) / 15.0).clamp(0.0, 1.0) * 30f64.to_radians();
        let y = placed(&rig, frames, |_| (1.2, 0.0, -FRAC_PI_2));
        let x_voice: Vec<bool> = (0..frames).map(|f| f < 40).collect();
        let y_voice: Vec<bool> = (0..frames).map(|f| f >= 60).collect();
        let sy = person(y, y_voice);
        let turner = person(body(&towards), x_voice.clone());
        let (twist, bearing) = twist_and_bearing(&rig, &turner.positions, &sy.positions).unwrap();
        assert!((bearing[70] - 90.0).abs() < 1e-3, "{}", bearing[70]);
        assert!(
            (twist[100] - 30.0).abs() < 1e-3 && twist[20].abs() < 1e-3,
            "{} {}",
            twist[100],
            twist[20]
        );
        assert_eq!(turn_response(&rig, &[(&turner, &sy)]).unwrap(), 1.0);
        // Twisting away, or not at all, is no response.
        let away = person(body(&|f| -towards(f)), x_voice.clone());
        assert_eq!(turn_response(&rig, &[(&away, &sy)]).unwrap(), 0.0);
        let statue = person(body(&|_| 0.0), x_voice.clone());
        assert_eq!(turn_response(&rig, &[(&statue, &sy)]).unwrap(), 0.0);
        // The whole body turned by the scene (walking round) is not a twist.
        let spun = person(
            placed(&rig, frames, |f| (0.0, 0.0, towards(f))),
            x_voice.clone(),
        );
        assert_eq!(turn_response(&rig, &[(&spun, &sy)]).unwrap(), 0.0);
        // Y straight ahead: nothing to turn, no value.
        let ahead = person(
            placed(&rig, frames, |_| (0.0, 1.2, FRAC_PI_2 * 2.0)),
            vec![],
        );
        let ahead = PersonSample {
            voice: sy.voice.clone(),
            ..ahead
        };
        assert!(turn_response(&rig, &[(&statue, &ahead)]).is_err());
    }
}
