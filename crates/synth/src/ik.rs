//! Analytic two-bone IK (shoulder-elbow-wrist, hip-knee-ankle) in world space.
//!
//! In: the limb's root joint position, a target for its end joint and a pole direction (where
//! the middle joint should point). Out: world rotations of the upper and lower bone that put
//! the end joint on the target (or as close as the limb reaches), to be turned into local
//! rotations with `local = parent_world^-1 * world` (as [`dyad_data::fk::world_to_local`]).
//!
//! The middle joint comes from the law of cosines: with `d = |target - root|`, it lies
//! `a = (l1^2 - l2^2 + d^2) / (2d)` along the root-target line and `h = sqrt(l1^2 - a^2)`
//! off it, towards the pole. The upper bone's world rotation maps the rest frame
//! (bone direction, rest hinge axis) onto the solved frame (bone direction, `upper x lower`),
//! so the joint bends about its own rest hinge axis: the elbow's hinge is vertical in the
//! T-pose (the forearm folds forward), the knee's is lateral (the shin folds back).

use dyad_data::rotation::{Mat3, Quat, Vec3};
use dyad_data::skeleton::Skeleton;

/// A two-bone chain of a skeleton and its rest geometry.
#[derive(Debug, Clone)]
pub struct Limb {
    pub upper: usize,
    pub lower: usize,
    pub end: usize,
    upper_len: f64,
    lower_len: f64,
    /// Rest direction of the upper bone (upper -> lower joint).
    rest_upper: Vec3,
    /// Rest direction of the lower bone (lower -> end joint).
    rest_lower: Vec3,
    /// Rest hinge axis: the middle joint folds the lower bone about it.
    rest_hinge: Vec3,
}

/// A solved limb.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimbPose {
    pub upper: Quat,
    pub lower: Quat,
    /// Where the middle joint ends up.
    pub middle: Vec3,
    /// Where the end joint ends up (the target when reachable).
    pub end: Vec3,
}

impl Limb {
    /// The chain `upper -> lower -> end` (each the parent of the next); `fold` is the rest
    /// direction the lower bone turns towards when the middle joint bends (+Z, forward, for
    /// elbows; -Z for knees). Returns `None` if the joints do not form such a chain.
    pub fn new(rig: &Skeleton, upper: &str, lower: &str, end: &str, fold: Vec3) -> Option<Limb> {
        let (u, l, e) = (
            rig.index_of(upper)?,
            rig.index_of(lower)?,
            rig.index_of(end)?,
        );
        if rig.parent(l) != Some(u) || rig.parent(e) != Some(l) {
            return None;
        }
        let (ou, ol) = (rig.offset(l), rig.offset(e));
        let rest_upper = ou.try_normalize()?;
        let rest_lower = ol.try_normalize()?;
        let rest_hinge = rest_upper.cross(fold).try_normalize()?;
        Some(Limb {
            upper: u,
            lower: l,
            end: e,
            upper_len: ou.norm(),
            lower_len: ol.norm(),
            rest_upper,
            rest_lower,
            rest_hinge,
        })
    }

    /// Full reach (both bones straight).
    pub fn reach(&self) -> f64 {
        self.upper_len + self.lower_len
    }

    /// Solves for `target` from the limb root at `root`, bending towards `pole`.
    pub fn solve(&self, root: Vec3, target: Vec3, pole: Vec3) -> LimbPose {
        let (l1, l2) = (self.upper_len, self.lower_len);
        let to = target - root;
        let dir = to.try_normalize().unwrap_or(Vec3::new(0.0, -1.0, 0.0));
        let d = to
            .norm()
            .clamp((l1 - l2).abs() + 1e-6, (l1 + l2) * (1.0 - 1e-9));
        let a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
        let h = (l1 * l1 - a * a).max(0.0).sqrt();
        let side = (pole - dir * dir.dot(pole))
            .try_normalize()
            .unwrap_or_else(|| dir.any_orthogonal());
        let middle = root + dir * a + side * h;
        let end = root + dir * d;
        let up = (middle - root).normalize_or_zero();
        let low = (end - middle).normalize_or_zero();
        // The hinge of the solved pose; for a straight limb, the one the pole implies.
        let hinge = up
            .cross(low)
            .try_normalize()
            .unwrap_or_else(|| up.cross(-side).normalize_or_zero());
        let rest = Mat3::from_cols(
            self.rest_upper,
            self.rest_hinge,
            self.rest_upper.cross(self.rest_hinge),
        );
        let now = Mat3::from_cols(up, hinge, up.cross(hinge));
        let upper = Quat::from_mat3(&(now * rest.transpose()));
        // Fold the lower bone about the hinge so that it points exactly at the end joint.
        let lower =
            (Quat::from_rotation_arc(upper.rotate(self.rest_lower), low) * upper).normalize();
        LimbPose {
            upper,
            lower,
            middle,
            end,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::fk::{forward_kinematics, forward_kinematics_rest};

    fn solve_in_rig(limb: &Limb, rig: &Skeleton, target: Vec3, pole: Vec3) -> (Vec3, Quat) {
        let rest = forward_kinematics_rest(rig);
        let pose = limb.solve(rest.positions[limb.upper], target, pole);
        let mut world = rest.rotations.clone();
        world[limb.upper] = pose.upper;
        world[limb.lower] = pose.lower;
        world[limb.end] = pose.lower;
        let local = dyad_data::fk::world_to_local(rig, &world);
        let fk = forward_kinematics(rig, &local, rig.offset(0));
        (fk.positions[limb.end], local[limb.lower])
    }

    #[test]
    fn reachable_targets_are_reached_exactly_through_fk() {
        let rig = Skeleton::mixamo();
        let arm = Limb::new(&rig, "LeftArm", "LeftForeArm", "LeftHand", Vec3::Z).unwrap();
        let shoulder = forward_kinematics_rest(&rig).positions[arm.upper];
        for target in [
            Vec3::new(0.3, -0.3, 0.3),
            Vec3::new(0.1, -0.5, 0.1),
            Vec3::new(-0.1, 0.1, 0.35),
        ] {
            let (end, elbow) =
                solve_in_rig(&arm, &rig, shoulder + target, Vec3::new(0.4, -1.0, -0.5));
            assert!(
                (end - (shoulder + target)).norm() < 1e-9,
                "{target:?}: {end:?}"
            );
            // The elbow bends about its rest hinge (-Y for the left arm): a pure hinge rotation.
            let aa = elbow.to_axis_angle();
            assert!(
                aa.axis.dot(Vec3::new(0.0, -1.0, 0.0)) > 0.999 || aa.angle < 1e-6,
                "{aa:?}"
            );
        }
    }

    #[test]
    fn unreachable_targets_straighten_the_limb_towards_them() {
        let rig = Skeleton::mixamo();
        let leg = Limb::new(&rig, "LeftUpLeg", "LeftLeg", "LeftFoot", -Vec3::Z).unwrap();
        let hip = forward_kinematics_rest(&rig).positions[leg.upper];
        let far = hip + Vec3::new(0.0, -2.0, 0.0);
        let (end, _) = solve_in_rig(&leg, &rig, far, Vec3::Z);
        assert!(((end - hip).norm() - leg.reach()).abs() < 1e-6);
        assert!(
            (end - hip)
                .normalize_or_zero()
                .dot(Vec3::new(0.0, -1.0, 0.0))
                > 0.9999
        );
        // The knee points along the pole (forward) when bent.
        let pose = leg.solve(hip, hip + Vec3::new(0.0, -0.7, 0.0), Vec3::Z);
        assert!(pose.middle.z - hip.z > 0.1, "{:?}", pose.middle);
        assert!(Limb::new(&rig, "LeftUpLeg", "LeftFoot", "LeftToeBase", Vec3::Z).is_none());
    }
}
