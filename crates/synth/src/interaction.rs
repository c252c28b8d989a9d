//! Scripted physical interactions: where both persons' hands go, in the shared world frame.
//!
//! In: the scene (events and root poses) and the rig. Out: per event a meeting point, and
//! for any person, hand and time a world-space wrist target with a blend weight (0 outside
//! the event, smoothstep up over the reach, 1 during contact, smoothstep down over the
//! release), a pole direction for the elbow and a forward lean of the torso.
//!
//! * Handshake: both right wrists 3.5 cm either side of the meeting point (the midpoint of
//!   the two right shoulders, at 1.1 m), pumped together +-3 cm at 2 Hz during contact.
//! * High-five: both right wrists 3 cm either side of the right shoulders' midpoint at 1.62 m.
//! * Hug: each person's hands on the partner's back (10 cm behind the partner's root,
//!   11 cm to either side; person 0 high at 1.30 m, person 1 low at 1.12 m); the meeting
//!   point is between the chests at 1.2 m.
//! * Wave: the right wrist beside the head (in the chest frame), swinging sideways +-7 cm at
//!   2.5 Hz; no contact and no meeting point.
//!
//! Roots stand still during events (the scene puts them in `stand`/`face` phases), so the
//! meeting point computed from the rest-pose shoulders at contact start holds throughout.

use super::config::InteractionKind;
use super::scene::{Event, Scene};
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;
use std::f64::consts::{PI, TAU};

/// A hand's target during an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandTarget {
    pub position: Vec3,
    pub weight: f64,
    /// Elbow pole direction (world).
    pub pole: Vec3,
}

/// The events of a scene with their meeting points.
#[derive(Debug, Clone, PartialEq)]
pub struct Interactions {
    pub events: Vec<(Event, Option<Vec3>)>,
    right_shoulder: Vec3,
}

fn smoothstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Blend weight of an event at `t`.
pub fn envelope(e: &Event, t: f64) -> f64 {
    if t < e.span.start || t >= e.span.end {
        0.0
    } else if t < e.contact.start {
        smoothstep((t - e.span.start) / (e.contact.start - e.span.start))
    } else if t < e.contact.end {
        1.0
    } else {
        smoothstep((e.span.end - t) / (e.span.end - e.contact.end))
    }
}

fn root_at(scene: &Scene, p: usize, t: f64) -> (Vec3, Quat) {
    let (x, z, yaw) = scene.pose_at(p, t);
    (Vec3::new(x, 0.0, z), Quat::from_axis_angle(Vec3::Y, yaw))
}

impl Interactions {
    pub fn new(scene: &Scene, rig: &Skeleton) -> Interactions {
        let rel = rig.rest_positions_from_root();
        let arm = rig
            .index_of("RightArm")
            .expect("the synthetic rig is the Mixamo rig");
        let right_shoulder = rel[arm] + Vec3::new(0.0, rig.offset(0).y, 0.0);
        let mut me = Interactions {
            events: Vec::new(),
            right_shoulder,
        };
        let events = scene
            .events
            .iter()
            .map(|e| (*e, me.meeting_point(scene, e)))
            .collect();
        me.events = events;
        me
    }

    fn shoulder_mid(&self, scene: &Scene, t: f64) -> Vec3 {
        let s = |p: usize| {
            let (r, q) = root_at(scene, p, t);
            r + q.rotate(self.right_shoulder)
        };
        (s(0) + s(1)) * 0.5
    }

    fn meeting_point(&self, scene: &Scene, e: &Event) -> Option<Vec3> {
        let t = e.contact.start;
        let at = |y: f64, mut p: Vec3| {
            p.y = y;
            p
        };
        match e.kind {
            InteractionKind::Wave => None,
            InteractionKind::Handshake => Some(at(1.1, self.shoulder_mid(scene, t))),
            InteractionKind::HighFive => Some(at(1.62, self.shoulder_mid(scene, t))),
            InteractionKind::Hug => Some(at(
                1.2,
                (root_at(scene, 0, t).0 + root_at(scene, 1, t).0) * 0.5,
            )),
        }
    }

    /// Torso lean (radians forward) of `person` at `t`.
    pub fn lean(&self, t: f64) -> f64 {
        self.events
            .iter()
            .map(|(e, _)| {
                let deg = match e.kind {
                    InteractionKind::Handshake => 8.0,
                    InteractionKind::HighFive => 4.0,
                    InteractionKind::Hug => 14.0,
                    InteractionKind::Wave => 0.0,
                };
                envelope(e, t) * deg * PI / 180.0
            })
            .sum()
    }

    /// The target of `hand` (0 left, 1 right) of `person` at `t`, if an event drives it.
    /// `chest` is the person's chest joint position and rotation (for the wave).
    pub fn hand(
        &self,
        scene: &Scene,
        person: usize,
        hand: usize,
        t: f64,
        chest: (Vec3, Quat),
    ) -> Option<HandTarget> {
        let (e, meet) = self.events.iter().find(|(e, _)| e.span.contains(t))?;
        let weight = envelope(e, t);
        let (own, q) = root_at(scene, person, t);
        let (other, oq) = root_at(scene, 1 - person, t);
        let towards_self = (own - other).normalize_or_zero();
        let side = if hand == 0 { 1.0 } else { -1.0 };
        let down_out = q.rotate(Vec3::new(side * 0.5, -1.0, -0.4));
        let in_contact = e.contact.contains(t);
        let position = match (e.kind, meet) {
            (InteractionKind::Handshake, Some(m)) if hand == 1 => {
                let pump = if in_contact {
                    0.03 * (TAU * 2.0 * (t - e.contact.start)).sin()
                } else {
                    0.0
                };
                *m + towards_self * 0.035 + Vec3::new(0.0, pump, 0.0)
            }
            (InteractionKind::HighFive, Some(m)) if hand == 1 => *m + towards_self * 0.03,
            (InteractionKind::Hug, Some(_)) => {
                let y = if person == 0 { 1.30 } else { 1.12 };
                // On the partner's back, on the side this hand reaches around.
                let lateral = oq.rotate(Vec3::new(-side * 0.11, 0.0, -0.10));
                other + lateral + Vec3::new(0.0, y, 0.0)
            }
            (InteractionKind::Wave, _) if hand == 1 => {
                let swing = if in_contact {
                    0.07 * (TAU * 2.5 * (t - e.contact.start)).sin()
                } else {
                    0.0
                };
                chest.0 + chest.1.rotate(Vec3::new(-0.30 + swing, 0.22, 0.12))
            }
            _ => return None,
        };
        let pole = match e.kind {
            InteractionKind::Hug => q.rotate(Vec3::new(side, -0.3, 0.0)),
            InteractionKind::Wave => q.rotate(Vec3::new(side, -1.0, 0.0)),
            _ => down_out,
        };
        Some(HandTarget {
            position,
            weight,
            pole,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SynthConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn handshake_targets_meet_between_the_persons_within_arm_reach() {
        let cfg = SynthConfig {
            interactions: vec![InteractionKind::Handshake],
            ..Default::default()
        };
        let scene = Scene::conversation(&mut ChaCha8Rng::seed_from_u64(9), 16.0, &cfg);
        let rig = Skeleton::mixamo();
        let it = Interactions::new(&scene, &rig);
        let (e, m) = it
            .events
            .iter()
            .find(|(e, _)| e.kind == InteractionKind::Handshake)
            .unwrap();
        let m = m.unwrap();
        let t = e.contact.start + 0.3;
        let chest = (Vec3::ZERO, Quat::IDENTITY);
        let a = it.hand(&scene, 0, 1, t, chest).unwrap();
        let b = it.hand(&scene, 1, 1, t, chest).unwrap();
        assert_eq!((a.weight, b.weight), (1.0, 1.0));
        assert!(((a.position - b.position).norm() - 0.07).abs() < 1e-9);
        assert!(
            it.hand(&scene, 0, 0, t, chest).is_none(),
            "the left hand is free"
        );
        // The meeting point lies between the two roots.
        let (r0, _) = root_at(&scene, 0, t);
        let (r1, _) = root_at(&scene, 1, t);
        let mid = (r0 + r1) * 0.5;
        assert!(Vec3::new(m.x - mid.x, 0.0, m.z - mid.z).norm() < 0.05);
        assert_eq!(envelope(e, e.span.start - 0.01), 0.0);
        assert!(it.lean(t) > 0.1);
    }
}
