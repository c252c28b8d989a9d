//! Reference rigs other than the 65-joint target, built from it: used by the synthetic BEAT
//! layout (SPEC 3.3) and by the retargeting tests, so that loaders and retargeting meet a
//! skeleton that really differs from Mixamo.

use dyad_data::fk::forward_kinematics_rest;
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::{Joint, Skeleton};
use std::collections::HashMap;

/// Builds a skeleton from joints given by world rest positions.
struct RigBuilder {
    joints: Vec<Joint>,
    world: Vec<Vec3>,
    index: HashMap<String, usize>,
}

impl RigBuilder {
    fn new(root: &str, at: Vec3) -> Self {
        let joints = vec![Joint {
            name: root.into(),
            parent: None,
            offset: at,
        }];
        Self {
            joints,
            world: vec![at],
            index: HashMap::from([(root.to_string(), 0)]),
        }
    }

    fn add(&mut self, name: &str, parent: &str, at: Vec3) {
        let p = self.index[parent];
        self.index.insert(name.to_string(), self.joints.len());
        self.joints.push(Joint {
            name: name.into(),
            parent: Some(p),
            offset: at - self.world[p],
        });
        self.world.push(at);
    }

    fn build(self) -> Skeleton {
        Skeleton::new(self.joints).expect("rig builders add parents before children")
    }
}

/// A BEAT / ZEGGS-style 75-joint rig (SPEC 3.1 names), in **centimetres**, in an **A-pose**
/// (arms 45 degrees down instead of Mixamo's T-pose), 6% taller than the Y-Bot, with the
/// extra spine and neck joints (`Spine3`, `Neck1`) and the twist-end leaves (`ArmEnd`,
/// `ForeArmEnd`, `UpLegEnd`, `LegEnd`) of the real rig.
pub fn beat_like() -> Skeleton {
    let rig = Skeleton::mixamo();
    let rest = forward_kinematics_rest(&rig).positions;
    let scale = 106.0; // metres -> cm, and 6% taller
    let mut pos: HashMap<&str, Vec3> = rig.names().zip(rest.iter().map(|p| *p * scale)).collect();
    // A-pose: swing each arm (and hand and fingers) down 45 degrees about the shoulder joint.
    for (side, angle) in [
        ("Left", -std::f64::consts::FRAC_PI_4),
        ("Right", std::f64::consts::FRAC_PI_4),
    ] {
        let arm = rig
            .index_of(&format!("{side}Arm"))
            .expect("the Mixamo rig has both arms");
        let pivot = pos[rig.name(arm)];
        let q = Quat::from_axis_angle(Vec3::Z, angle);
        for j in 0..rig.len() {
            if j != arm && rig.is_ancestor(arm, j) {
                let p = pos
                    .get_mut(rig.name(j))
                    .expect("every rig joint has a position");
                *p = pivot + q.rotate(*p - pivot);
            }
        }
    }
    let at = |n: &str| pos[n];
    let between = |a: &str, b: &str, t: f64| pos[a].lerp(pos[b], t);

    let mut b = RigBuilder::new("Hips", at("Hips"));
    b.add("Spine", "Hips", at("Spine"));
    b.add("Spine1", "Spine", at("Spine1"));
    b.add("Spine2", "Spine1", between("Spine1", "Spine2", 0.5));
    b.add("Spine3", "Spine2", at("Spine2"));
    b.add("Neck", "Spine3", at("Neck"));
    b.add("Neck1", "Neck", between("Neck", "Head", 0.5));
    b.add("Head", "Neck1", at("Head"));
    b.add("HeadEnd", "Head", at("HeadTop_End"));
    for side in ["Right", "Left"] {
        let n = |j: &str| format!("{side}{j}");
        b.add(&n("Shoulder"), "Spine3", at(&n("Shoulder")));
        b.add(&n("Arm"), &n("Shoulder"), at(&n("Arm")));
        b.add(&n("ForeArm"), &n("Arm"), at(&n("ForeArm")));
        b.add(&n("Hand"), &n("ForeArm"), at(&n("Hand")));
        for finger in ["Thumb", "Index", "Middle", "Ring", "Pinky"] {
            let mut parent = n("Hand");
            for k in 1..=4 {
                let name = format!("{side}Hand{finger}{k}");
                b.add(&name, &parent, at(&name));
                parent = name;
            }
        }
        b.add(
            &n("ForeArmEnd"),
            &n("ForeArm"),
            between(&n("ForeArm"), &n("Hand"), 0.85),
        );
        b.add(
            &n("ArmEnd"),
            &n("Arm"),
            between(&n("Arm"), &n("ForeArm"), 0.85),
        );
    }
    for side in ["Right", "Left"] {
        let n = |j: &str| format!("{side}{j}");
        b.add(&n("UpLeg"), "Hips", at(&n("UpLeg")));
        b.add(&n("Leg"), &n("UpLeg"), at(&n("Leg")));
        b.add(&n("Foot"), &n("Leg"), at(&n("Foot")));
        b.add(&n("ToeBase"), &n("Foot"), at(&n("ToeBase")));
        b.add(&n("ToeBaseEnd"), &n("ToeBase"), at(&n("Toe_End")));
        b.add(
            &n("LegEnd"),
            &n("Leg"),
            between(&n("Leg"), &n("Foot"), 0.85),
        );
        b.add(
            &n("UpLegEnd"),
            &n("UpLeg"),
            between(&n("UpLeg"), &n("Leg"), 0.85),
        );
    }
    b.build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beat_like_has_the_75_spec_joints_in_an_a_pose() {
        let s = beat_like();
        assert_eq!(s.len(), 75);
        for n in [
            "Spine3",
            "Neck1",
            "HeadEnd",
            "LeftForeArmEnd",
            "RightArmEnd",
            "LeftToeBaseEnd",
            "RightLegEnd",
            "LeftUpLegEnd",
            "RightHandPinky4",
        ] {
            assert!(s.index_of(n).is_some(), "{n}");
        }
        let p = forward_kinematics_rest(&s).positions;
        let (arm, hand) = (
            s.index_of("LeftArm").unwrap(),
            s.index_of("LeftHand").unwrap(),
        );
        let d = (p[hand] - p[arm]).normalize_or_zero();
        assert!(
            (d.y + std::f64::consts::FRAC_1_SQRT_2).abs() < 0.02,
            "arm points 45 degrees down: {d:?}"
        );
        // Centimetres: about 1.9 m tall.
        assert!(
            (180.0..200.0).contains(&s.rest_height()),
            "{}",
            s.rest_height()
        );
    }
}
