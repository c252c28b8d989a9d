//! Conversion between [`Bvh`] files and [`Motion`] clips.
//!
//! BVH semantics (SPEC 3.1): rotation channels are Euler angles in degrees, applied in the
//! order they are listed (`Zrotation Xrotation Yrotation` = `Rz * Rx * Ry`); a joint's
//! position channels replace its OFFSET (components without a channel keep the OFFSET's
//! value); file units are scaled to metres by a caller-given factor (0.01 for cm).

use super::{Motion, MotionError};
use crate::bvh::{Bvh, BvhJoint, Channel};
use crate::rotation::{Euler, EulerOrder, Quat, Vec3};
use crate::skeleton::{Joint, Skeleton, SkeletonError};

/// Why a BVH file cannot become a clip.
#[derive(Debug, thiserror::Error)]
pub enum MotionBvhError {
    #[error("the BVH hierarchy is not a valid skeleton: {0}")]
    Skeleton(#[from] SkeletonError),
    #[error("the BVH motion is not a valid clip: {0}")]
    Motion(#[from] MotionError),
    #[error("the scale factor must be positive and finite, got {0}")]
    BadScale(f64),
}

fn axis_vector(axis: usize) -> Vec3 {
    match axis {
        0 => Vec3::X,
        1 => Vec3::Y,
        _ => Vec3::Z,
    }
}

impl Motion {
    /// Reads a clip from a parsed BVH file; `scale` converts file units to metres (0.01 for
    /// files in centimetres).
    pub fn from_bvh(bvh: &Bvh, scale: f64) -> Result<Motion, MotionBvhError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(MotionBvhError::BadScale(scale));
        }
        let joints: Vec<Joint> = bvh
            .joints
            .iter()
            .map(|j| Joint { name: j.name.clone(), parent: j.parent, offset: Vec3::from_array(j.offset) * scale })
            .collect();
        let skeleton = Skeleton::new(joints)?;
        let n = skeleton.len();
        let starts = bvh.channel_offsets();
        let has_joint_translations = bvh.joints.iter().skip(1).any(|j| j.channels.iter().any(|c| c.is_position()));
        let frames = bvh.num_frames;
        let mut rotations = Vec::with_capacity(frames * n);
        let mut root = Vec::with_capacity(frames);
        let mut translations = has_joint_translations.then(|| Vec::with_capacity(frames * n));
        for f in 0..frames {
            let values = bvh.frame(f);
            for (j, joint) in bvh.joints.iter().enumerate() {
                let mut q = Quat::IDENTITY;
                let mut pos = joint.offset;
                for (k, ch) in joint.channels.iter().enumerate() {
                    let v = values[starts[j] + k];
                    if ch.is_rotation() {
                        q = q * Quat::from_axis_angle(axis_vector(ch.axis()), v.to_radians());
                    } else {
                        pos[ch.axis()] = v;
                    }
                }
                rotations.push(q);
                let pos = Vec3::from_array(pos) * scale;
                if j == 0 {
                    root.push(pos);
                }
                if let Some(t) = translations.as_mut() {
                    t.push(pos);
                }
            }
        }
        Ok(Motion::with_translations(skeleton, bvh.fps(), rotations, root, translations)?)
    }

    /// Writes the clip as BVH: the root with `Xposition Yposition Zposition` and rotations in
    /// `order`, every other joint with rotations in `order` (plus positions when the clip has
    /// per-frame joint translations); lengths multiplied by `scale` (100 for centimetres).
    /// Leaf joints get an End Site half their own bone's length along it.
    pub fn to_bvh(&self, order: EulerOrder, scale: f64) -> Bvh {
        let axes = order.axes();
        let rot_channels: Vec<Channel> = axes.iter().map(|&a| Channel::rotation(a)).collect();
        let pos_channels = [Channel::Xposition, Channel::Yposition, Channel::Zposition];
        let s = &self.skeleton;
        let with_positions = |j: usize| j == 0 || self.translations.is_some();
        let joints: Vec<BvhJoint> = (0..s.len())
            .map(|j| {
                let mut channels = Vec::with_capacity(6);
                if with_positions(j) {
                    channels.extend(pos_channels);
                }
                channels.extend(rot_channels.iter().copied());
                let leaf = s.children(j).is_empty();
                let end_site = (leaf && j > 0).then(|| (s.offset(j) * (0.5 * scale)).to_array());
                BvhJoint {
                    name: s.name(j).to_string(),
                    parent: s.parent(j),
                    offset: (s.offset(j) * scale).to_array(),
                    channels,
                    end_site,
                }
            })
            .collect();
        let mut motion = Vec::new();
        for f in 0..self.num_frames() {
            for (j, q) in self.rotations(f).iter().enumerate() {
                if with_positions(j) {
                    let p = match self.translations(f) {
                        Some(t) => t[j],
                        None => self.root(f),
                    };
                    motion.extend((p * scale).to_array());
                }
                motion.extend(Euler::from_quat(*q, order).to_degrees());
            }
        }
        Bvh { joints, frame_time: 1.0 / self.fps, num_frames: self.num_frames(), motion }
    }
}
