//! The retargeting solver: world-space rotations of mapped joints with rest-pose correction
//! and bone-direction matching (SPEC 3.1).
//!
//! For every mapped target joint `t` driven by source joint `s`, and every *bone* of `t` (the
//! segment from `t` to the first mapped joint down each child branch; a chain such as
//! Spine -> Spine2 over an unmapped joint is one bone):
//!
//! 1. **Rest correction** `C_t`: the rotation that takes `t`'s rest bone directions onto the
//!    source's rest directions of the corresponding bones — exact for the primary bone (the
//!    one continuing the incoming bone; for the root, the one pointing most upwards), the twist
//!    about it fitted to the other bones in the least-squares sense. This absorbs T-pose vs
//!    A-pose and different bone axes.
//! 2. Per frame, the target world rotation starts as `G_t = G_s * C_t` (source rest rotations
//!    are the identity in BVH), which keeps the source's twist.
//! 3. **Direction matching** (every joint but the root): `G_t` is swung by the smallest
//!    rotation that points the primary bone exactly along the source's current segment. This
//!    folds in the rotations of source joints the map skips (BEAT's Spine2, Neck1).
//!
//! Unmapped target joints keep the rest pose (identity local rotation). Local rotations are
//! `G_parent^-1 * G_t`. The root translation is the source root joint's world position times
//! the leg-length ratio (target hip height / source hip height at rest).

use crate::fk::forward_kinematics;
use crate::motion::{Motion, MotionError};
use crate::rotation::{Quat, Vec3};
use crate::skeleton::Skeleton;

/// One bone of the target between two mapped joints, with its source counterpart.
#[derive(Debug, Clone)]
pub(crate) struct Bone {
    pub from: usize,
    pub to: usize,
    /// Target rest vector from `from` to `to` (world = local at rest).
    pub rest: Vec3,
    /// The joint it starts from has other bones (or is the root): only reported.
    pub branch: bool,
}

/// Everything about a (source rig, map, target rig) triple that does not change per frame.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub target: Skeleton,
    pub source_of: Vec<Option<usize>>,
    pub correction: Vec<Quat>,
    /// Index into `bones` of each joint's primary bone.
    pub primary: Vec<Option<usize>>,
    pub bones: Vec<Bone>,
    pub ratio: f64,
}

/// First mapped joints down each child branch of `t`.
fn mapped_below(target: &Skeleton, source_of: &[Option<usize>], t: usize, out: &mut Vec<usize>) {
    for c in target.children(t) {
        if source_of[c].is_some() {
            out.push(c);
        } else {
            mapped_below(target, source_of, c, out);
        }
    }
}

/// Height of joint `j` above the lowest joint in the rest pose.
fn height_above_floor(skeleton: &Skeleton, j: usize) -> f64 {
    let p = skeleton.rest_positions_from_root();
    let lowest = p.iter().map(|v| v.y).fold(f64::MAX, f64::min);
    p[j].y - lowest
}

impl Plan {
    pub fn new(source: &Skeleton, target: &Skeleton, source_of: Vec<Option<usize>>) -> Plan {
        let n = target.len();
        let t_rest = target.rest_positions_from_root();
        let s_rest = source.rest_positions_from_root();
        let mut bones = Vec::new();
        let mut primary = vec![None; n];
        let mut correction = vec![Quat::IDENTITY; n];
        for t in 0..n {
            let Some(s) = source_of[t] else {
                if let Some(p) = target.parent(t) {
                    correction[t] = correction[p];
                }
                continue;
            };
            let mut ends = Vec::new();
            mapped_below(target, &source_of, t, &mut ends);
            if ends.is_empty() {
                // A mapped leaf: keep the correction of the nearest ancestor.
                correction[t] = target.parent(t).map_or(Quat::IDENTITY, |p| correction[p]);
                continue;
            }
            // The incoming direction picks the primary bone: the straightest continuation.
            let incoming = match target.parent(t) {
                None => Vec3::Y,
                Some(_) => {
                    let mut a = target.parent(t);
                    while let Some(p) = a {
                        if source_of[p].is_some() {
                            break;
                        }
                        a = target.parent(p);
                    }
                    (t_rest[t] - t_rest[a.unwrap_or(0)]).normalize_or_zero()
                }
            };
            let first = bones.len();
            let branch = ends.len() > 1 || t == 0;
            for &d in &ends {
                bones.push(Bone {
                    from: t,
                    to: d,
                    rest: t_rest[d] - t_rest[t],
                    branch,
                });
            }
            let best = (first..bones.len())
                .max_by(|&a, &b| {
                    let ca = bones[a].rest.normalize_or_zero().dot(incoming);
                    let cb = bones[b].rest.normalize_or_zero().dot(incoming);
                    ca.total_cmp(&cb)
                })
                .expect("at least one bone");
            primary[t] = Some(best);
            let src_dir = |d: usize| {
                let sd = source_of[d].expect("bones end at mapped joints");
                s_rest[sd] - s_rest[s]
            };
            // Primary exactly, twist about it fitted to the other bones.
            let q1 = Quat::from_rotation_arc(bones[best].rest, src_dir(bones[best].to));
            let axis = src_dir(bones[best].to).normalize_or_zero();
            let (mut num, mut den) = (0.0, 0.0);
            for (b, bone) in bones.iter().enumerate().skip(first) {
                if b == best {
                    continue;
                }
                let x = q1.rotate(bone.rest);
                let y = src_dir(bone.to);
                let xp = x - axis * axis.dot(x);
                let yp = y - axis * axis.dot(y);
                num += xp.cross(yp).dot(axis);
                den += xp.dot(yp);
            }
            let twist = if num == 0.0 && den == 0.0 {
                0.0
            } else {
                num.atan2(den)
            };
            correction[t] = (Quat::from_axis_angle(axis, twist) * q1).normalize();
        }
        let root_src = source_of[0].expect("maps are checked to drive the root");
        let (ht, hs) = (
            height_above_floor(target, 0),
            height_above_floor(source, root_src),
        );
        let ratio = if hs > 1e-9 && ht > 1e-9 { ht / hs } else { 1.0 };
        Plan {
            target: target.clone(),
            source_of,
            correction,
            primary,
            bones,
            ratio,
        }
    }

    /// Solves one frame from the source's world pose: target local rotations and root.
    pub fn solve_frame(&self, s_pos: &[Vec3], s_rot: &[Quat]) -> (Vec<Quat>, Vec3) {
        let n = self.target.len();
        let mut world = vec![Quat::IDENTITY; n];
        let mut local = vec![Quat::IDENTITY; n];
        for t in 0..n {
            let parent_world = self.target.parent(t).map_or(Quat::IDENTITY, |p| world[p]);
            world[t] = match self.source_of[t] {
                None => parent_world,
                Some(s) => {
                    let mut g = s_rot[s] * self.correction[t];
                    if let (Some(b), true) = (self.primary[t], t != 0) {
                        let bone = &self.bones[b];
                        let want = s_pos[self.source_of[bone.to].expect("mapped")] - s_pos[s];
                        g = Quat::from_rotation_arc(g.rotate(bone.rest), want) * g;
                    }
                    g.normalize()
                }
            };
            local[t] = if t == 0 {
                world[0]
            } else {
                (parent_world.conjugate() * world[t]).normalize()
            };
        }
        let root_src = self.source_of[0].expect("maps are checked to drive the root");
        (local, s_pos[root_src] * self.ratio)
    }

    /// Retargets a whole clip.
    pub fn apply(&self, source: &Motion) -> Result<Motion, MotionError> {
        let frames = source.num_frames();
        let mut rotations = Vec::with_capacity(frames * self.target.len());
        let mut roots = Vec::with_capacity(frames);
        for f in 0..frames {
            let pose = source.pose(f);
            let (local, root) = self.solve_frame(&pose.positions, &pose.rotations);
            rotations.extend(local);
            roots.push(root);
        }
        Motion::new(self.target.clone(), source.fps(), rotations, roots)
    }

    /// Angle in degrees between each bone's direction after retargeting and the source's, for
    /// one frame.
    pub fn bone_errors(&self, s_pos: &[Vec3], t_local: &[Quat], t_root: Vec3) -> Vec<f64> {
        let pose = forward_kinematics(&self.target, t_local, t_root);
        self.bones
            .iter()
            .map(|b| {
                let want = s_pos[self.source_of[b.to].expect("mapped")]
                    - s_pos[self.source_of[b.from].expect("mapped")];
                let got = pose.positions[b.to] - pose.positions[b.from];
                got.angle_to(want).to_degrees()
            })
            .collect()
    }
}
