//! Dead blending at clip seams (SPEC 6; Holden, "Dead Blending", 2023; supplementary "Motion
//! Clip Transition").
//!
//! When a new window's frames start, the previous clip's last played pose is *extrapolated*
//! with its last velocity (per joint: angular velocity of the local rotation; the root:
//! linear velocity), the velocity decaying exponentially with a half-life, and the new clip is
//! cross-faded in from that extrapolation over `M` frames with a smoothstep weight. Frame `i`
//! (1-based) of the new clip becomes `slerp(extrapolated(i), new(i), smoothstep(i / M))`, so
//! frame `M` is the new clip's own. Contacts are the new clip's.

use dyad_data::layout::{MOTION_DIM, decode_motion_frame, encode_motion_frame};
use dyad_data::rotation::Quat;

/// Dead-blending settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadBlend {
    /// Cross-fade length M in frames (0 = off: clips are concatenated as they are).
    pub frames: usize,
    /// Half-life of the extrapolated velocity, in frames.
    pub halflife: f64,
}

impl Default for DeadBlend {
    fn default() -> Self {
        Self {
            frames: 8,
            halflife: 3.0,
        }
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl DeadBlend {
    /// Blends the first `self.frames` rows of `clip` (world-space motion rows) from the
    /// extrapolation of `previous` (the last two played rows, older first) in place. A clip
    /// shorter than `M` (the last window of a stream) gets the first frames of the same
    /// schedule: its frame `i` is weighted `smoothstep(i / M)`, never the new clip's own pose at
    /// once.
    pub fn apply(&self, previous: [&[f32]; 2], clip: &mut [Vec<f32>]) {
        let m = self.frames.min(clip.len());
        if m == 0 {
            return;
        }
        let (before, last) = (
            decode_motion_frame(previous[0]),
            decode_motion_frame(previous[1]),
        );
        // Per-frame velocities of the last played frame.
        let spin: Vec<_> = last
            .rotations
            .iter()
            .zip(&before.rotations)
            .map(|(q1, q0)| (*q1 * q0.conjugate()).canonical().to_rotation_vector())
            .collect();
        let root_velocity = last.root - before.root;
        let decay = 0.5f64.powf(1.0 / self.halflife.max(1e-6));
        for (i, row) in clip.iter_mut().take(m).enumerate() {
            let k = (i + 1) as f64;
            // Distance travelled by a velocity decaying by `decay` per frame, over k frames.
            let travelled = decay * (1.0 - decay.powf(k)) / (1.0 - decay);
            let w = smoothstep(k / self.frames as f64);
            let new = decode_motion_frame(row);
            let rotations: Vec<Quat> = last
                .rotations
                .iter()
                .zip(&spin)
                .zip(&new.rotations)
                .map(|((q, s), target)| {
                    let ext = Quat::from_rotation_vector(*s * travelled) * *q;
                    ext.slerp(*target, w)
                })
                .collect();
            let root = (last.root + root_velocity * travelled).lerp(new.root, w);
            let mut out = vec![0.0; MOTION_DIM];
            encode_motion_frame(&rotations, root, new.contact, &mut out);
            *row = out;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::layout::{JOINTS, ROOT};
    use dyad_data::rotation::Vec3;

    fn row(x: f64, bend: f64) -> Vec<f32> {
        let mut rotations = vec![Quat::IDENTITY; JOINTS];
        rotations[9] = Quat::from_axis_angle(Vec3::X, bend);
        let mut r = vec![0.0; MOTION_DIM];
        encode_motion_frame(&rotations, Vec3::new(x, 0.9, 0.0), [0.0, 1.0], &mut r);
        r
    }

    #[test]
    fn the_seam_starts_from_the_extrapolated_pose_and_ends_on_the_new_clip() {
        // The previous clip moves +0.02 m/frame; the new clip jumps 0.5 m ahead.
        let (p0, p1) = (row(0.0, 0.0), row(0.02, 0.01));
        let mut clip: Vec<Vec<f32>> = (0..12).map(|i| row(0.5 + 0.02 * i as f64, 0.3)).collect();
        let original = clip.clone();
        let blend = DeadBlend::default();
        blend.apply([&p0, &p1], &mut clip);
        let x = |r: &[f32]| f64::from(r[ROOT.start]);
        // Frame 1 is close to the extrapolation (one step on), far from the jump.
        assert!((x(&clip[0]) - 0.02).abs() < 0.06, "{}", x(&clip[0]));
        // Frames from M on are the new clip's own.
        for i in 8..12 {
            assert_eq!(clip[i], original[i]);
        }
        assert!((x(&clip[7]) - x(&original[7])).abs() < 1e-5);
        // The root moves monotonically through the seam (no step back).
        for i in 1..12 {
            assert!(x(&clip[i]) >= x(&clip[i - 1]) - 1e-9, "frame {i}");
        }
        // Contacts are the new clip's.
        assert_eq!(decode_motion_frame(&clip[0]).contact, [0.0, 1.0]);
    }

    #[test]
    fn a_clip_shorter_than_the_blend_follows_the_same_schedule() {
        // The last window of a stream may play a single frame: it must start from the
        // extrapolation as a full clip's first frame does, not jump to the new clip.
        let (p0, p1) = (row(0.0, 0.0), row(0.02, 0.01));
        let full: Vec<Vec<f32>> = (0..12).map(|i| row(0.5 + 0.02 * i as f64, 0.3)).collect();
        let blend = DeadBlend::default();
        let mut whole = full.clone();
        blend.apply([&p0, &p1], &mut whole);
        for n in 1..4 {
            let mut short = full[..n].to_vec();
            blend.apply([&p0, &p1], &mut short);
            assert_eq!(short[..], whole[..n], "{n} frames");
        }
    }

    #[test]
    fn zero_frames_is_off() {
        let (p0, p1) = (row(0.0, 0.0), row(0.0, 0.0));
        let mut clip = vec![row(1.0, 0.5)];
        let before = clip.clone();
        DeadBlend {
            frames: 0,
            halflife: 3.0,
        }
        .apply([&p0, &p1], &mut clip);
        assert_eq!(clip, before);
    }
}
