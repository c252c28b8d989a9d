//! Assembles one person's full-body clip on the 65-joint rig from the planned parts.
//!
//! In: the scene (root path), the person's scripts, gesture plan, foot plan, nods, look yaws
//! and the interactions. Out: a [`Motion`] at the requested frame rate, roots in the scene's
//! world frame (metres).
//!
//! Per frame: the hips get the root yaw; the spine, neck and head share the look yaw
//! (25/25/20/10/20 %: the shoulders turn with most of the look, so a turn towards the
//! partner shows in the upper body) and the nod pitch (the spine 45 % shared over its three
//! joints, neck 30 %, head 40 %), the spine also the event lean and a slow breathing sway; FK
//! of that gives the shoulders, hips and chest frame. Each wrist target is the gesture offset
//! (the rest offset outside gestures; the speaker gestures standing and walking) plus, while
//! walking, an arm swing that follows the opposite foot (7.5 cm at most), in the chest frame,
//! blended towards an interaction's world target by its weight; each ankle target comes from
//! the foot plan with the foot kept
//! flat at its planned yaw. Two-bone IK ([`super::ik`]) solves arms and legs in world space,
//! and `local = parent_world^-1 * world` brings them back to local rotations. The four
//! fingers are relaxed (each of their first three joints curled 12-22 degrees towards the
//! palm, about the rest Z axis: the T-pose palms face down); thumbs and toes stay at rest.

use super::gait::{Feet, LegRig};
use super::gesture::GesturePlan;
use super::ik::Limb;
use super::interaction::Interactions;
use super::scene::Scene;
use dyad_data::fk::forward_kinematics;
use dyad_data::motion::{Motion, MotionError};
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;
use std::f64::consts::TAU;

/// The joints of the Mixamo rig the animator drives.
pub struct BodyRig {
    pub rig: Skeleton,
    pub arms: [Limb; 2],
    pub legs: LegRig,
    spine: [usize; 3],
    neck: usize,
    head: usize,
    clavicles: [usize; 2],
    chest: usize,
    /// Finger joints (not thumbs, not the `*4` tips) with the side they are on: relaxed curl.
    fingers: Vec<(usize, f64)>,
}

impl BodyRig {
    /// The 65-joint Mixamo rig with its limbs.
    pub fn mixamo() -> BodyRig {
        let rig = Skeleton::mixamo();
        let arm = |s: &str| {
            Limb::new(
                &rig,
                &format!("{s}Arm"),
                &format!("{s}ForeArm"),
                &format!("{s}Hand"),
                Vec3::Z,
            )
            .expect("Mixamo arms are chains")
        };
        let j = |n: &str| rig.index_of(n).expect("a Mixamo joint");
        BodyRig {
            arms: [arm("Left"), arm("Right")],
            legs: LegRig::new(&rig).expect("Mixamo legs are chains"),
            spine: [j("Spine"), j("Spine1"), j("Spine2")],
            neck: j("Neck"),
            head: j("Head"),
            clavicles: [j("LeftShoulder"), j("RightShoulder")],
            chest: j("Spine2"),
            fingers: ["Left", "Right"]
                .iter()
                .flat_map(|side| {
                    ["Index", "Middle", "Ring", "Pinky"]
                        .into_iter()
                        .flat_map(move |f| (1..=3).map(move |k| format!("{side}Hand{f}{k}")))
                })
                .map(|n| (j(&n), if n.starts_with("Left") { -1.0 } else { 1.0 }))
                .collect(),
            rig,
        }
    }

    /// Converts a body-local point (x lateral, positive left; y height above the floor;
    /// z forward) into an offset from the chest joint at rest.
    pub fn chest_offset(&self, body: Vec3) -> Vec3 {
        let rel = self.rig.rest_positions_from_root();
        let chest = rel[self.chest] + Vec3::new(0.0, self.rig.offset(0).y, 0.0);
        body - chest
    }
}

/// Everything that drives one person.
pub struct Performance<'a> {
    pub scene: &'a Scene,
    pub person: usize,
    pub gestures: &'a GesturePlan,
    pub feet: &'a Feet,
    pub nods: &'a [f64],
    pub look: &'a [f64],
    pub interactions: &'a Interactions,
    /// Phase of the breathing sway.
    pub breath_phase: f64,
    /// Relaxed finger curl per finger joint, radians.
    pub finger_curl: f64,
}

fn yaw(a: f64) -> Quat {
    Quat::from_axis_angle(Vec3::Y, a)
}

fn pitch(a: f64) -> Quat {
    Quat::from_axis_angle(Vec3::X, a)
}

/// Animates `frames` frames at `fps`.
pub fn animate(
    body: &BodyRig,
    p: &Performance,
    fps: f64,
    frames: usize,
) -> Result<Motion, MotionError> {
    let rig = &body.rig;
    let n = rig.len();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut roots = Vec::with_capacity(frames);
    let rest_pole = [Vec3::new(0.5, -1.0, -0.6), Vec3::new(-0.5, -1.0, -0.6)];
    for f in 0..frames {
        let t = f as f64 / fps;
        let (x, z, heading) = p.scene.pose_at(p.person, t);
        let hips = yaw(heading);
        let root = Vec3::new(x, p.feet.hip_height[f], z);
        let mut local = vec![Quat::IDENTITY; n];
        local[0] = hips;
        let lean = p.interactions.lean(t);
        let breath = 0.015 * (TAU * t / 4.0 + p.breath_phase).sin();
        let look = p.look[f];
        for (j, share) in body.spine.iter().zip([0.25, 0.25, 0.20]) {
            local[*j] = yaw(look * share) * pitch((lean + breath + 0.45 * p.nods[f]) / 3.0);
        }
        local[body.neck] = yaw(look * 0.10) * pitch(p.nods[f] * 0.3);
        local[body.head] = yaw(look * 0.20) * pitch(p.nods[f] * 0.4);
        for &(j, side) in &body.fingers {
            // Left fingers point +X: curling towards the palm (-Y) is a negative turn about Z.
            local[j] = Quat::from_axis_angle(Vec3::Z, side * p.finger_curl);
        }
        let pose = forward_kinematics(rig, &local, root);
        let chest = (pose.positions[body.chest], pose.rotations[body.chest]);
        let standing = p.scene.standing_weight(t);
        for (hand, arm) in body.arms.iter().enumerate() {
            // Arm swing: this hand forward when the opposite foot is forward.
            let other_foot = p.feet.ankle[1 - hand][f];
            let forward = hips.rotate(Vec3::Z);
            let swing = 0.5 * 0.35 * (other_foot - root).dot(forward);
            let swing = Vec3::new(0.0, 0.0, swing.clamp(-0.075, 0.075)) * (1.0 - standing);
            let offset = p.gestures.offset(hand, t) + swing;
            let mut target = chest.0 + chest.1.rotate(offset);
            let mut pole = chest.1.rotate(rest_pole[hand]);
            if let Some(h) = p.interactions.hand(p.scene, p.person, hand, t, chest) {
                target = target.lerp(h.position, h.weight);
                pole = pole.lerp(h.pole, h.weight);
            }
            let sol = arm.solve(pose.positions[arm.upper], target, pole);
            local[arm.upper] =
                (pose.rotations[body.clavicles[hand]].conjugate() * sol.upper).normalize();
            local[arm.lower] = (sol.upper.conjugate() * sol.lower).normalize();
        }
        for (side, leg) in body.legs.legs.iter().enumerate() {
            let forward = hips.rotate(Vec3::Z);
            let outward = hips.rotate(Vec3::new(if side == 0 { 0.15 } else { -0.15 }, 0.0, 0.0));
            let sol = leg.solve(
                pose.positions[leg.upper],
                p.feet.ankle[side][f],
                forward + outward,
            );
            local[leg.upper] = (hips.conjugate() * sol.upper).normalize();
            local[leg.lower] = (sol.upper.conjugate() * sol.lower).normalize();
            local[leg.end] = (sol.lower.conjugate() * yaw(p.feet.yaw[side][f])).normalize();
        }
        rotations.extend(local);
        roots.push(root);
    }
    Motion::new(rig.clone(), fps, rotations, roots)
}
