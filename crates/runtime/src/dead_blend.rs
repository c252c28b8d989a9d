//! Dead blending at clip seams (SPEC 6; Holden, "Dead Blending", 2023; supplementary "Motion
//! Clip Transition").
//!
//! When a new window's frames start, the previous clip's last played pose is *extrapolated*
//! with its last velocity (per joint: angular velocity of the local rotation; the root:
//! linear velocity), the velocity decaying exponentially with a half-life, and the new clip is
//! cross-faded in from that extrapolation over `M` frames with a smoothstep weight. Frame `i`
//! (1-based) of the new clip becomes `slerp(extrapolated(i), new(i), smoothstep(i / M))`, so
//! frame `M` is the new clip's own. Contacts are the new clip's.
//!
//! [`SeamMode::Offset`] (dyad's addition, not in the paper; issue 24) keeps the new clip's
//! own motion through the seam instead of cross-fading it from a decaying extrapolation,
//! which damps whatever the new clip does over the `M` frames (gestures included): it adds
//! to the new clip the offset that puts its first frame on the one-step extrapolation and
//! its first velocity on the last played velocity, decaying to nothing over `M` frames on a
//! cubic Hermite curve (offset and its slope both 0 at frame `M`). Frame `i` (0-based) of
//! the new clip becomes `exp(dr h00(i / M) + dw M h10(i / M)) * new(i)` per joint (rotation
//! vectors, world-left offsets) and `new(i) + dp h00 + dv M h10` for the root, with
//! `h00(s) = 2s^3 - 3s^2 + 1` and `h10(s) = s^3 - 2s^2 + s`; `dr`/`dp` the position
//! mismatch at the seam and `dw`/`dv` the velocity mismatch (0 when the clip has one frame).

use dyad_data::layout::MotionFrame;
use dyad_data::layout::{MOTION_DIM, decode_motion_frame, encode_motion_frame};
use dyad_data::rotation::{Quat, Vec3};

/// How a window's clip is joined to the frames played before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SeamMode {
    /// Dead blending (the paper's runtime): cross-fade from a decaying extrapolation.
    #[default]
    Dead,
    /// The new clip plus a decaying offset that makes the seam continuous in position and
    /// velocity (dyad's addition; module docs).
    Offset,
}

impl SeamMode {
    /// The blend length M a seam of this kind gets unless told otherwise: the paper's 8
    /// frames for dead blending (SPEC 6); the whole played chunk (15 frames) for the offset
    /// seam, which keeps the new clip's motion and so can fade its offset out slowly
    /// (benchmark model, 2 seeds: median jerk 9.7 / 10.8 at 8 frames, 2.5 / 3.2 at 15, hand
    /// speed up; docs/runtime.md).
    pub fn default_frames(self) -> usize {
        match self {
            SeamMode::Dead => 8,
            SeamMode::Offset => 15,
        }
    }
}

/// Dead-blending settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadBlend {
    /// Cross-fade length M in frames (0 = off: clips are concatenated as they are).
    pub frames: usize,
    /// Half-life of the extrapolated velocity, in frames ([`SeamMode::Dead`] only).
    pub halflife: f64,
    /// Dead blending or the offset seam.
    pub mode: SeamMode,
}

impl Default for DeadBlend {
    fn default() -> Self {
        Self {
            frames: 8,
            halflife: 3.0,
            mode: SeamMode::Dead,
        }
    }
}

/// The cubic Hermite bases h00 and h10 at `s` in [0, 1].
fn hermite(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s)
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
        let spin = spins(&last.rotations, &before.rotations);
        let root_velocity = last.root - before.root;
        if self.mode == SeamMode::Offset {
            self.offset(&last, &spin, root_velocity, clip);
            return;
        }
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

    /// [`SeamMode::Offset`]: the new clip plus the decaying offset (module docs).
    fn offset(
        &self,
        last: &MotionFrame,
        spin: &[Vec3],
        root_velocity: Vec3,
        clip: &mut [Vec<f32>],
    ) {
        let m = self.frames as f64;
        let first = decode_motion_frame(&clip[0]);
        // The new clip's own first velocity; none with a single frame.
        let (own_spin, own_velocity) = match clip.get(1) {
            Some(next) => {
                let next = decode_motion_frame(next);
                (
                    spins(&next.rotations, &first.rotations),
                    next.root - first.root,
                )
            }
            None => (spin.to_vec(), root_velocity),
        };
        let dr: Vec<Vec3> = last
            .rotations
            .iter()
            .zip(spin)
            .zip(&first.rotations)
            .map(|((q, s), new)| {
                let target = Quat::from_rotation_vector(*s) * *q;
                (target * new.conjugate()).canonical().to_rotation_vector()
            })
            .collect();
        let dw: Vec<Vec3> = spin.iter().zip(&own_spin).map(|(a, b)| *a - *b).collect();
        let dp = last.root + root_velocity - first.root;
        let dv = root_velocity - own_velocity;
        for (i, row) in clip.iter_mut().take(self.frames).enumerate() {
            let (h00, h10) = hermite(i as f64 / m);
            let new = decode_motion_frame(row);
            let rotations: Vec<Quat> = new
                .rotations
                .iter()
                .zip(dr.iter().zip(&dw))
                .map(|(q, (r, w))| Quat::from_rotation_vector(*r * h00 + *w * (m * h10)) * *q)
                .collect();
            let root = new.root + dp * h00 + dv * (m * h10);
            let mut out = vec![0.0; MOTION_DIM];
            encode_motion_frame(&rotations, root, new.contact, &mut out);
            *row = out;
        }
    }
}

/// Per joint: the rotation vector of `to * from^-1` (one frame's angular velocity).
fn spins(to: &[Quat], from: &[Quat]) -> Vec<Vec3> {
    to.iter()
        .zip(from)
        .map(|(q1, q0)| (*q1 * q0.conjugate()).canonical().to_rotation_vector())
        .collect()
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
        for mode in [SeamMode::Dead, SeamMode::Offset] {
            DeadBlend {
                frames: 0,
                mode,
                ..DeadBlend::default()
            }
            .apply([&p0, &p1], &mut clip);
            assert_eq!(clip, before, "{mode:?}");
        }
    }

    fn offset_blend() -> DeadBlend {
        DeadBlend {
            mode: SeamMode::Offset,
            ..DeadBlend::default()
        }
    }

    /// Joint 9's bend angle of a row.
    fn bend(r: &[f32]) -> f64 {
        decode_motion_frame(r).rotations[9].to_rotation_vector().x
    }

    #[test]
    fn the_offset_seam_leaves_a_clip_that_continues_the_played_motion_as_it_is() {
        // Played: root +0.02 m/frame, bend +0.01 rad/frame; the new clip continues both
        // exactly and then gestures (the bend swings). Dead blending damps the swing over the
        // blend; the offset seam keeps the clip (to rounding).
        let (p0, p1) = (row(0.0, 0.0), row(0.02, 0.01));
        // The swing starts after the clip's first step, so that step is the played one.
        let swing = |i: usize| {
            let g = if i == 0 {
                0.0
            } else {
                (0.3 * (i - 1) as f64).sin().powi(2)
            };
            0.02 + 0.01 * i as f64 + 0.2 * g
        };
        let clip: Vec<Vec<f32>> = (0..12)
            .map(|i| row(0.04 + 0.02 * i as f64, swing(i)))
            .collect();
        let mut offset = clip.clone();
        offset_blend().apply([&p0, &p1], &mut offset);
        for (i, (a, b)) in offset.iter().zip(&clip).enumerate() {
            let x = f64::from(a[ROOT.start] - b[ROOT.start]);
            assert!(x.abs() < 1e-4, "frame {i}: root moved {x}");
            assert!(
                (bend(a) - bend(b)).abs() < 2e-3,
                "frame {i}: {} {}",
                bend(a),
                bend(b)
            );
        }
        let mut dead = clip.clone();
        DeadBlend::default().apply([&p0, &p1], &mut dead);
        let swing_of = |c: &[Vec<f32>]| bend(&c[3]) - bend(&c[0]);
        assert!(
            swing_of(&dead) < 0.8 * swing_of(&clip),
            "dead blending damps the swing"
        );
    }

    #[test]
    fn the_offset_seam_is_continuous_in_position_and_velocity_and_ends_on_the_new_clip() {
        // Played: +0.02 m/frame; the new clip jumps 0.5 m ahead and moves at 0.05 m/frame.
        let (p0, p1) = (row(0.0, 0.0), row(0.02, 0.01));
        let mut clip: Vec<Vec<f32>> = (0..12).map(|i| row(0.5 + 0.05 * i as f64, 0.3)).collect();
        let original = clip.clone();
        offset_blend().apply([&p0, &p1], &mut clip);
        let x = |r: &[f32]| f64::from(r[ROOT.start]);
        // Frame 0 is the one-step extrapolation (0.04 m), exactly; the bend too (0.02 rad).
        assert!((x(&clip[0]) - 0.04).abs() < 1e-5, "{}", x(&clip[0]));
        assert!((bend(&clip[0]) - 0.02).abs() < 1e-4, "{}", bend(&clip[0]));
        // A clip that starts on the extrapolation but moves at 0.05 m/frame: its first step
        // keeps the played 0.02 to within the curve's discretisation (0.05 unblended).
        let mut faster: Vec<Vec<f32>> =
            (0..12).map(|i| row(0.04 + 0.05 * i as f64, 0.02)).collect();
        offset_blend().apply([&p0, &p1], &mut faster);
        let v = x(&faster[1]) - x(&faster[0]);
        assert!((v - 0.02).abs() < 0.01, "{v}");
        // Frames from M on are the new clip's own, and no step goes back.
        for i in 8..12 {
            assert_eq!(clip[i], original[i]);
        }
        for i in 1..12 {
            assert!(x(&clip[i]) >= x(&clip[i - 1]) - 1e-9, "frame {i}");
        }
        assert_eq!(decode_motion_frame(&clip[0]).contact, [0.0, 1.0]);
    }
}
