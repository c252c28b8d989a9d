//! Hand-made motion for the battery's tests: the 65-joint rest pose moved by a known rule.

use dyad_data::fk::forward_kinematics_rest;
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;

use crate::positions::JointPositions;

/// The test frame rate.
pub const FPS: f64 = 30.0;

/// `frames` copies of the rest pose (toes on the floor, facing +z).
pub fn rest_frames(rig: &Skeleton, frames: usize) -> Vec<Vec<Vec3>> {
    vec![forward_kinematics_rest(rig).positions; frames]
}

/// The rest pose with joint `j` at frame `f` moved to `rule(f, j, rest[j])`, at 30 fps.
pub fn posed(
    rig: &Skeleton,
    frames: usize,
    rule: impl Fn(usize, usize, Vec3) -> Vec3,
) -> JointPositions {
    let rest = forward_kinematics_rest(rig).positions;
    let out: Vec<Vec<Vec3>> = (0..frames)
        .map(|f| {
            rest.iter()
                .enumerate()
                .map(|(j, &p)| rule(f, j, p))
                .collect()
        })
        .collect();
    JointPositions::from_frames(rig.len(), FPS, &out)
}

/// The rest pose turned by `yaw(f)` about +y around its root and its root put on the floor
/// point `(x(f), z(f))`: `place(f) = (x, z, yaw)`. Yaw 0 faces +z, yaw 90 deg faces +x.
pub fn placed(
    rig: &Skeleton,
    frames: usize,
    place: impl Fn(usize) -> (f64, f64, f64),
) -> JointPositions {
    let rest = forward_kinematics_rest(rig).positions;
    let root = rest[0];
    posed(rig, frames, |f, j, _| {
        let (x, z, yaw) = place(f);
        let q = Quat::from_axis_angle(Vec3::Y, yaw);
        let local = rest[j] - Vec3::new(root.x, 0.0, root.z);
        q.rotate(local) + Vec3::new(x, 0.0, z)
    })
}

/// A seeded uniform number in [-1, 1) (splitmix64), for noise in tests.
pub fn noise(seed: u64, i: u64) -> f64 {
    use dyad_fs::seed::{GOLDEN, MIX, finalise};
    // The key's constants are SplitMix64's own, as they were before they met in dyad_fs.
    let key = seed
        .wrapping_mul(GOLDEN)
        .wrapping_add(i.wrapping_mul(MIX[0]))
        .wrapping_add(MIX[1]);
    (finalise(key) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}
