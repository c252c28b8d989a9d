//! Skeletons: joint names, parents and rest offsets, and the built-in 65-joint Mixamo rig
//! (SPEC 2).
//!
//! A [`Skeleton`] is data: code asks it for joints by name or by group ([`Skeleton::feet`],
//! [`Skeleton::hands`], ...) instead of indexing with magic numbers. Joints are stored so that
//! every parent comes before its children, which lets FK run in one forward pass.
//!
//! The rest pose is the pose with every local rotation at identity: joint `j` sits at its
//! parent's position plus `offset[j]`; the root sits at its own offset (for the Mixamo rig,
//! the hips at the height that puts the lowest toe joint on the floor, y = 0).

use crate::rotation::Vec3;
use std::collections::HashMap;

mod mixamo;
use mixamo::MIXAMO;

/// One joint: its name, its parent (None for the root) and its rest offset from the parent
/// in metres (for the root: its rest position).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: Vec3,
}

/// Why a joint list is not a valid skeleton.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SkeletonError {
    #[error("a skeleton needs at least one joint")]
    Empty,
    #[error("joint {index} (`{name}`) is a second root; only joint 0 may have no parent")]
    SecondRoot { index: usize, name: String },
    #[error("joint {index} (`{name}`) has parent {parent}, which does not come before it")]
    ParentNotBefore {
        index: usize,
        name: String,
        parent: usize,
    },
    #[error("joint name `{0}` appears twice")]
    DuplicateName(String),
    #[error("joint `{name}` has a non-finite offset {offset:?}")]
    NonFiniteOffset { name: String, offset: [f64; 3] },
}

/// Which side of the body a joint is on, from its name (`Left*` / `Right*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// A validated joint hierarchy (parents before children, unique names, finite offsets).
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    joints: Vec<Joint>,
    index: HashMap<String, usize>,
}

/// Upper-body joints used by beat alignment (SPEC 7): spine, neck, head, and per side
/// shoulder, arm, forearm, hand.
const UPPER_BODY: [&str; 11] = [
    "Spine2",
    "Neck",
    "Head",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
];

impl Skeleton {
    /// Validates and builds a skeleton.
    pub fn new(joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        if joints.is_empty() {
            return Err(SkeletonError::Empty);
        }
        let mut index = HashMap::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            match j.parent {
                None if i > 0 => {
                    return Err(SkeletonError::SecondRoot {
                        index: i,
                        name: j.name.clone(),
                    });
                }
                Some(p) if p >= i => {
                    return Err(SkeletonError::ParentNotBefore {
                        index: i,
                        name: j.name.clone(),
                        parent: p,
                    });
                }
                _ => {}
            }
            if i == 0 && j.parent.is_some() {
                return Err(SkeletonError::ParentNotBefore {
                    index: 0,
                    name: j.name.clone(),
                    parent: 0,
                });
            }
            if !j.offset.is_finite() {
                return Err(SkeletonError::NonFiniteOffset {
                    name: j.name.clone(),
                    offset: j.offset.to_array(),
                });
            }
            if index.insert(j.name.clone(), i).is_some() {
                return Err(SkeletonError::DuplicateName(j.name.clone()));
            }
        }
        Ok(Self { joints, index })
    }

    /// The built-in 65-joint Mixamo rig (SPEC 2), hips placed so that the lowest joint at
    /// rest touches the floor (y = 0).
    pub fn mixamo() -> Self {
        let mut joints: Vec<Joint> = MIXAMO
            .iter()
            .map(|&(name, parent, o)| Joint {
                name: name.to_string(),
                parent,
                offset: Vec3::from_array(o),
            })
            .collect();
        let skel =
            Skeleton::new(joints.clone()).expect("the built-in Mixamo table is a valid hierarchy");
        joints[0].offset = Vec3::new(0.0, skel.hip_height(), 0.0);
        Skeleton::new(joints).expect("moving the root keeps the hierarchy valid")
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    pub fn joint(&self, i: usize) -> &Joint {
        &self.joints[i]
    }

    pub fn name(&self, i: usize) -> &str {
        &self.joints[i].name
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    pub fn parent(&self, i: usize) -> Option<usize> {
        self.joints[i].parent
    }

    pub fn offset(&self, i: usize) -> Vec3 {
        self.joints[i].offset
    }

    /// Direct children of joint `i`, in order.
    pub fn children(&self, i: usize) -> Vec<usize> {
        (i + 1..self.len())
            .filter(|&c| self.joints[c].parent == Some(i))
            .collect()
    }

    /// Whether `ancestor` lies on the path from `joint` to the root (a joint is its own
    /// ancestor).
    pub fn is_ancestor(&self, ancestor: usize, mut joint: usize) -> bool {
        loop {
            if joint == ancestor {
                return true;
            }
            match self.joints[joint].parent {
                Some(p) => joint = p,
                None => return false,
            }
        }
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    pub fn by_name(&self, name: &str) -> Option<&Joint> {
        self.index_of(name).map(|i| &self.joints[i])
    }

    /// Indices of the named joints that exist in this skeleton, in the order given.
    pub fn group(&self, names: &[&str]) -> Vec<usize> {
        names.iter().filter_map(|n| self.index_of(n)).collect()
    }

    /// Ankles: `[LeftFoot, RightFoot]`.
    pub fn feet(&self) -> Vec<usize> {
        self.group(&["LeftFoot", "RightFoot"])
    }

    /// Toe joints of one side (`ToeBase`, `Toe_End`): the joints that define foot contact
    /// (SPEC 2).
    pub fn toes(&self, side: Side) -> Vec<usize> {
        match side {
            Side::Left => self.group(&["LeftToeBase", "LeftToe_End"]),
            Side::Right => self.group(&["RightToeBase", "RightToe_End"]),
        }
    }

    /// Wrists: `[LeftHand, RightHand]`.
    pub fn hands(&self) -> Vec<usize> {
        self.group(&["LeftHand", "RightHand"])
    }

    /// The 11 upper-body joints of the beat-alignment metric (SPEC 7).
    pub fn upper_body(&self) -> Vec<usize> {
        self.group(&UPPER_BODY)
    }

    /// The side of joint `i` from its name.
    pub fn side(&self, i: usize) -> Option<Side> {
        let n = self.name(i);
        if n.starts_with("Left") {
            Some(Side::Left)
        } else if n.starts_with("Right") {
            Some(Side::Right)
        } else {
            None
        }
    }

    /// For every joint, its mirror partner (`LeftX` <-> `RightX`), or itself for joints on
    /// the midline or without a partner.
    pub fn mirror_map(&self) -> Vec<usize> {
        (0..self.len())
            .map(|i| {
                let n = self.name(i);
                let other = if let Some(rest) = n.strip_prefix("Left") {
                    format!("Right{rest}")
                } else if let Some(rest) = n.strip_prefix("Right") {
                    format!("Left{rest}")
                } else {
                    return i;
                };
                self.index_of(&other).unwrap_or(i)
            })
            .collect()
    }

    /// Rest-pose joint positions relative to the root (identity rotations: offsets summed).
    pub fn rest_positions_from_root(&self) -> Vec<Vec3> {
        let mut p = vec![Vec3::ZERO; self.len()];
        for (i, j) in self.joints.iter().enumerate().skip(1) {
            let parent = j
                .parent
                .expect("validated: every joint but the root has a parent");
            p[i] = p[parent] + j.offset;
        }
        p
    }

    /// How far the root sits above the lowest joint in the rest pose: the leg length used
    /// to scale root translation when retargeting (SPEC 3.1).
    pub fn hip_height(&self) -> f64 {
        let p = self.rest_positions_from_root();
        -p.iter().map(|v| v.y).fold(0.0, f64::min)
    }

    /// Height of the rest pose: highest minus lowest joint.
    pub fn rest_height(&self) -> f64 {
        let p = self.rest_positions_from_root();
        let (lo, hi) = p.iter().fold((f64::MAX, f64::MIN), |(lo, hi), v| {
            (lo.min(v.y), hi.max(v.y))
        });
        hi - lo
    }

    /// The same hierarchy with every offset multiplied by `factor` (unit changes, e.g. cm to m).
    pub fn scaled(&self, factor: f64) -> Skeleton {
        let joints = self
            .joints
            .iter()
            .map(|j| Joint {
                offset: j.offset * factor,
                ..j.clone()
            })
            .collect();
        Skeleton::new(joints).expect("scaling offsets keeps a valid hierarchy valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixamo_rig_matches_the_spec_order_and_parents() {
        let s = Skeleton::mixamo();
        assert_eq!(s.len(), 65);
        let expect = [
            (0, "Hips", None),
            (6, "HeadTop_End", Some(5)),
            (7, "LeftShoulder", Some(3)),
            (10, "LeftHand", Some(9)),
            (11, "LeftHandMiddle1", Some(10)),
            (15, "LeftHandThumb1", Some(10)),
            (19, "LeftHandIndex1", Some(10)),
            (23, "LeftHandRing1", Some(10)),
            (27, "LeftHandPinky1", Some(10)),
            (30, "LeftHandPinky4", Some(29)),
            (31, "RightShoulder", Some(3)),
            (34, "RightHand", Some(33)),
            (35, "RightHandMiddle1", Some(34)),
            (54, "RightHandPinky4", Some(53)),
            (55, "RightUpLeg", Some(0)),
            (59, "RightToe_End", Some(58)),
            (60, "LeftUpLeg", Some(0)),
            (64, "LeftToe_End", Some(63)),
        ];
        for (i, name, parent) in expect {
            assert_eq!(s.name(i), name);
            assert_eq!(s.parent(i), parent, "{name}");
        }
    }

    #[test]
    fn mixamo_rest_pose_is_a_standing_t_pose_in_metres() {
        let s = Skeleton::mixamo();
        let p = s.rest_positions_from_root();
        let root = s.offset(0);
        let lowest = p.iter().map(|v| v.y + root.y).fold(f64::MAX, f64::min);
        assert!(lowest.abs() < 1e-12, "lowest joint on the floor: {lowest}");
        assert!((0.95..1.05).contains(&root.y), "hip height {}", root.y);
        assert!(
            (1.7..1.9).contains(&s.rest_height()),
            "height {}",
            s.rest_height()
        );
        // T-pose: the left hand is far out on +X, level with the shoulder.
        let (lh, ls) = (
            s.index_of("LeftHand").unwrap(),
            s.index_of("LeftShoulder").unwrap(),
        );
        assert!(p[lh].x > 0.6 && (p[lh].y - p[ls].y).abs() < 0.05);
        // Feet point forward (+Z) from the ankle.
        let (lf, lt) = (
            s.index_of("LeftFoot").unwrap(),
            s.index_of("LeftToe_End").unwrap(),
        );
        assert!(p[lt].z - p[lf].z > 0.15);
    }

    #[test]
    fn groups_and_mirroring_come_from_names() {
        let s = Skeleton::mixamo();
        assert_eq!(s.feet().len(), 2);
        assert_eq!(
            s.hands(),
            vec![
                s.index_of("LeftHand").unwrap(),
                s.index_of("RightHand").unwrap()
            ]
        );
        assert_eq!(s.upper_body().len(), 11);
        assert_eq!(s.toes(Side::Left).len(), 2);
        let m = s.mirror_map();
        for i in 0..s.len() {
            assert_eq!(m[m[i]], i);
            let o = (s.offset(i), s.offset(m[i]));
            if i != 0 {
                // The rig is symmetric to 0.1 mm, mirrored in X.
                assert!((o.0.x + o.1.x).abs() < 1e-4 || m[i] == i, "{}", s.name(i));
                assert!((o.0.y - o.1.y).abs() < 1e-4, "{}", s.name(i));
            }
        }
        assert_eq!(s.side(s.index_of("RightArm").unwrap()), Some(Side::Right));
        assert_eq!(s.side(0), None);
    }

    #[test]
    fn invalid_hierarchies_are_rejected() {
        let j = |name: &str, parent| Joint {
            name: name.into(),
            parent,
            offset: Vec3::ZERO,
        };
        assert_eq!(Skeleton::new(vec![]), Err(SkeletonError::Empty));
        assert!(matches!(
            Skeleton::new(vec![j("a", None), j("b", None)]),
            Err(SkeletonError::SecondRoot { .. })
        ));
        assert!(matches!(
            Skeleton::new(vec![j("a", None), j("b", Some(1))]),
            Err(SkeletonError::ParentNotBefore { .. })
        ));
        assert!(matches!(
            Skeleton::new(vec![j("a", None), j("a", Some(0))]),
            Err(SkeletonError::DuplicateName(_))
        ));
        let nan = Joint {
            name: "n".into(),
            parent: Some(0),
            offset: Vec3::new(f64::NAN, 0.0, 0.0),
        };
        assert!(matches!(
            Skeleton::new(vec![j("a", None), nan]),
            Err(SkeletonError::NonFiniteOffset { .. })
        ));
    }

    #[test]
    fn rest_offsets_match_the_reference_bvh_when_present() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/data/mixamo_ybot_tpose.bvh"
        );
        let Ok(text) = std::fs::read_to_string(path) else {
            eprintln!("skipped: {path} not found");
            return;
        };
        // Independent of our BVH reader: pick OFFSET lines following JOINT lines by hand.
        let s = Skeleton::mixamo();
        let mut lines = text.lines().map(str::trim);
        let mut checked = 0;
        while let Some(l) = lines.next() {
            let Some(name) = l.strip_prefix("JOINT mixamorig:") else {
                continue;
            };
            let Some(i) = s.index_of(name) else { continue };
            lines.next(); // "{"
            let off: Vec<f64> = lines
                .next()
                .unwrap()
                .split_whitespace()
                .skip(1)
                .map(|v| v.parse().unwrap())
                .collect();
            let o = s.offset(i);
            assert!(
                (o - Vec3::new(off[0], off[1], off[2]) / 100.0).norm() < 1e-9,
                "{name}"
            );
            checked += 1;
        }
        assert_eq!(checked, 64);
    }
}
