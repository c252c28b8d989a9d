//! Forward kinematics on the CPU, in `f64`, for any [`Skeleton`].
//!
//! Local joint rotations plus the root translation go in; world positions and world
//! rotations of every joint come out. Semantics (BVH, SPEC 3.1):
//! `world_rot[root] = local[root]`, `world_pos[root] = root_translation` (the translation
//! replaces the root's offset); for every other joint
//! `world_rot[j] = world_rot[parent] * local[j]` and
//! `world_pos[j] = world_pos[parent] + world_rot[parent] * offset[j]`.
//! The tensor FK layer of `dyad-model` implements the same formulas and is tested against
//! this one.

use crate::rotation::{Quat, Vec3};
use crate::skeleton::Skeleton;

/// World-space joint positions (metres) and rotations of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    pub positions: Vec<Vec3>,
    pub rotations: Vec<Quat>,
}

/// FK of one frame with the skeleton's rest offsets.
///
/// # Panics
/// If `local.len() != skeleton.len()` (a programming error, not bad input).
pub fn forward_kinematics(skeleton: &Skeleton, local: &[Quat], root_translation: Vec3) -> Pose {
    forward_kinematics_with(skeleton, local, root_translation, |j| skeleton.offset(j))
}

/// FK of one frame where joint offsets may vary per frame (BVH joints with position
/// channels: their channels replace the OFFSET).
pub fn forward_kinematics_with(
    skeleton: &Skeleton,
    local: &[Quat],
    root_translation: Vec3,
    offset: impl Fn(usize) -> Vec3,
) -> Pose {
    assert_eq!(local.len(), skeleton.len(), "one local rotation per joint");
    let n = skeleton.len();
    let mut positions = vec![Vec3::ZERO; n];
    let mut rotations = vec![Quat::IDENTITY; n];
    positions[0] = root_translation;
    rotations[0] = local[0];
    for j in 1..n {
        let p = skeleton
            .parent(j)
            .expect("validated skeleton: only joint 0 is a root");
        positions[j] = positions[p] + rotations[p].rotate(offset(j));
        rotations[j] = rotations[p] * local[j];
    }
    Pose {
        positions,
        rotations,
    }
}

/// The rest pose: identity rotations, the root at its own offset.
pub fn forward_kinematics_rest(skeleton: &Skeleton) -> Pose {
    forward_kinematics(
        skeleton,
        &vec![Quat::IDENTITY; skeleton.len()],
        skeleton.offset(0),
    )
}

/// Local rotations from world rotations: `local[j] = world[parent]^-1 * world[j]`.
pub fn world_to_local(skeleton: &Skeleton, world: &[Quat]) -> Vec<Quat> {
    (0..skeleton.len())
        .map(|j| match skeleton.parent(j) {
            None => world[j],
            Some(p) => (world[p].conjugate() * world[j]).normalize(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::testing::random_quats;
    use crate::skeleton::Joint;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn rest_pose_gives_the_rest_joint_positions() {
        let s = Skeleton::mixamo();
        let pose = forward_kinematics_rest(&s);
        let rel = s.rest_positions_from_root();
        assert_eq!((pose.positions.len(), rel.len()), (s.len(), s.len()));
        for ((position, rotation), rel) in pose.positions.iter().zip(&pose.rotations).zip(&rel) {
            assert!((*position - (*rel + s.offset(0))).norm() < 1e-12);
            assert_eq!(*rotation, Quat::IDENTITY);
        }
        // Hand-computed: LeftHand = Hips + Spine + Spine1 + Spine2 + LeftShoulder + LeftArm
        // + LeftForeArm + LeftHand offsets.
        let chain = [
            "Spine",
            "Spine1",
            "Spine2",
            "LeftShoulder",
            "LeftArm",
            "LeftForeArm",
            "LeftHand",
        ];
        let sum = chain
            .iter()
            .fold(s.offset(0), |acc, n| acc + s.by_name(n).unwrap().offset);
        assert!((pose.positions[s.index_of("LeftHand").unwrap()] - sum).norm() < 1e-12);
    }

    #[test]
    fn hand_computed_two_bone_arm() {
        let joints = vec![
            Joint {
                name: "root".into(),
                parent: None,
                offset: Vec3::ZERO,
            },
            Joint {
                name: "elbow".into(),
                parent: Some(0),
                offset: Vec3::new(1.0, 0.0, 0.0),
            },
            Joint {
                name: "wrist".into(),
                parent: Some(1),
                offset: Vec3::new(1.0, 0.0, 0.0),
            },
        ];
        let s = Skeleton::new(joints).unwrap();
        // Root turns 90 degrees about Z, elbow another 90: the wrist ends at (-1, 1, 0) + root.
        let q = Quat::from_axis_angle(Vec3::Z, FRAC_PI_2);
        let pose = forward_kinematics(&s, &[q, q, Quat::IDENTITY], Vec3::new(0.0, 0.0, 2.0));
        assert!((pose.positions[1] - Vec3::new(0.0, 1.0, 2.0)).norm() < 1e-12);
        assert!((pose.positions[2] - Vec3::new(-1.0, 1.0, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn rotating_the_root_moves_the_body_rigidly() {
        let s = Skeleton::mixamo();
        let mut local = random_quats(11, s.len());
        let a = forward_kinematics(&s, &local, Vec3::new(0.2, 1.0, -0.3));
        let spin = Quat::from_axis_angle(Vec3::Y, 0.7);
        local[0] = spin * local[0];
        let b = forward_kinematics(&s, &local, Vec3::new(0.2, 1.0, -0.3));
        let root = a.positions[0];
        for j in 0..s.len() {
            let expect = root + spin.rotate(a.positions[j] - root);
            assert!((b.positions[j] - expect).norm() < 1e-9);
        }
    }

    #[test]
    fn world_to_local_inverts_fk_rotations() {
        let s = Skeleton::mixamo();
        let local = random_quats(12, s.len());
        let pose = forward_kinematics(&s, &local, Vec3::ZERO);
        let back = world_to_local(&s, &pose.rotations);
        for (a, b) in local.iter().zip(&back) {
            assert!(a.angle_to(*b) < 1e-9);
        }
    }
}
