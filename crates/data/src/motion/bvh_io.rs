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

fn rotation_channel(axis: usize) -> Channel {
    match axis {
        0 => Channel::Xrotation,
        1 => Channel::Yrotation,
        _ => Channel::Zrotation,
    }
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
            .map(|j| Joint {
                name: j.name.clone(),
                parent: j.parent,
                offset: Vec3::from_array(j.offset) * scale,
            })
            .collect();
        let skeleton = Skeleton::new(joints)?;
        let n = skeleton.len();
        let starts = bvh.channel_offsets();
        let has_joint_translations = bvh
            .joints
            .iter()
            .skip(1)
            .any(|j| j.channels.iter().any(|c| c.is_position()));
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
        Ok(Motion::with_translations(
            skeleton,
            bvh.fps(),
            rotations,
            root,
            translations,
        )?)
    }

    /// Writes the clip as BVH: the root with `Xposition Yposition Zposition` and rotations in
    /// `order`, every other joint with rotations in `order` (plus positions when the clip has
    /// per-frame joint translations); lengths multiplied by `scale` (100 for centimetres).
    /// Leaf joints get an End Site half their own bone's length along it.
    pub fn to_bvh(&self, order: EulerOrder, scale: f64) -> Bvh {
        let axes = order.axes();
        let rot_channels: Vec<Channel> = axes.iter().map(|&a| rotation_channel(a)).collect();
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
        Bvh {
            joints,
            frame_time: 1.0 / self.fps,
            num_frames: self.num_frames(),
            motion,
        }
    }
}

/// A guess of a BVH file's length unit from its rest height, for files whose unit is not
/// given: a person is 1.2-2.3 m tall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitGuess {
    /// Multiply file lengths by this to get metres.
    pub scale: f64,
    pub unit: &'static str,
    /// Rest height in file units.
    pub rest_height: f64,
}

/// Guesses the unit (m, cm, mm, inches, feet) from the rest pose height; `None` when the
/// height fits no unit (the caller should ask for `--scale`).
pub fn guess_unit(bvh: &Bvh) -> Option<UnitGuess> {
    let mut pos: Vec<[f64; 3]> = Vec::with_capacity(bvh.joints.len());
    for j in &bvh.joints {
        let base = j
            .parent
            .and_then(|p| pos.get(p).copied())
            .unwrap_or([0.0; 3]);
        pos.push([
            base[0] + j.offset[0],
            base[1] + j.offset[1],
            base[2] + j.offset[2],
        ]);
    }
    let (lo, hi) = pos.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    let h = hi - lo;
    let units: [(&str, f64); 5] = [
        ("m", 1.0),
        ("cm", 0.01),
        ("mm", 0.001),
        ("in", 0.0254),
        ("ft", 0.3048),
    ];
    units
        .into_iter()
        .find(|(_, s)| (1.2..2.3).contains(&(h * s)))
        .map(|(unit, scale)| UnitGuess {
            scale,
            unit,
            rest_height: h,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_channels_on_inner_joints_replace_offsets() {
        let text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n \
                    JOINT b\n {\n  OFFSET 0 10 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  \
                    End Site\n  {\n   OFFSET 0 5 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\
                    1 2 3 0 0 0 0 20 0 90 0 0\n";
        let m = Motion::from_bvh(&crate::bvh::parse(text).unwrap(), 0.01).unwrap();
        let pose = m.pose(0);
        assert!((pose.positions[0] - Vec3::new(0.01, 0.02, 0.03)).norm() < 1e-12);
        // b's channels say (0, 20, 0) cm instead of its OFFSET (0, 10, 0).
        assert!((pose.positions[1] - Vec3::new(0.01, 0.22, 0.03)).norm() < 1e-12);
        assert!(
            pose.rotations[1].angle_to(Quat::from_axis_angle(Vec3::Z, std::f64::consts::FRAC_PI_2))
                < 1e-12
        );
    }
}
