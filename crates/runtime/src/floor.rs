//! The floor guard (dyad's addition, not in the paper; issue 24): a played chunk whose toes go
//! below the floor is lifted, the whole body with its root, until its lowest toe is on the
//! floor (y = 0). The lift is one height per chunk (the deepest toe's depth over the chunk's
//! frames, 0 when every toe is on or above the floor), reached from the previous chunk's
//! lift along a smoothstep over the chunk, so the lift itself adds no per-frame jitter (a
//! per-frame lift would copy the toes' frame-to-frame error into the root: median jerk +12 %
//! to +40 % on two benchmark models). A chunk's first frames may stay below the floor by the
//! change of the lift from the chunk before. Only the root's height moves, never its floor
//! position, a rotation or a contact label; a step or a jump is never pulled down.
//!
//! Why: the motion model's rotations carry small errors that put the feet a centimetre or so
//! into the floor on whole clips (the band-limited benchmark models: median support toe
//! -1.2 cm, 69 % of frames with a toe below -1 cm; `docs/runtime.md`, "The floor guard").
//! The toes are the joints that define contact (SPEC 2, [`Skeleton::toes`]), the same the
//! quality battery's feet figures read.

use dyad_data::fk::forward_kinematics;
use dyad_data::layout::{ROOT, decode_motion_frame};
use dyad_data::skeleton::{Side, Skeleton};

/// One person's floor guard: the lift of the chunk played last.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FloorGuard {
    lift: Option<f64>,
}

impl FloorGuard {
    /// Lifts `clip` (one person's played chunk, world-space motion rows) as the module docs
    /// say. Returns the chunk's lift in metres.
    pub fn apply(&mut self, skeleton: &Skeleton, clip: &mut [Vec<f32>]) -> f64 {
        if clip.is_empty() {
            return self.lift.unwrap_or(0.0);
        }
        let toes = toe_joints(skeleton);
        let depth = clip
            .iter()
            .map(|row| -lowest_of(skeleton, &toes, row))
            .fold(0.0, f64::max);
        // The first chunk starts at its own lift: there is nothing before it to ramp from.
        let from = self.lift.unwrap_or(depth);
        let n = clip.len() as f64;
        for (i, row) in clip.iter_mut().enumerate() {
            let x = (i + 1) as f64 / n;
            let lift = from + (depth - from) * x * x * (3.0 - 2.0 * x);
            row[ROOT.start + 1] += lift as f32;
        }
        self.lift = Some(depth);
        depth
    }
}

/// Both persons' guards on a window's rows: each generated person's first `frames` rows (the
/// chunk to be played) lifted by its guard.
pub fn lift_chunks(
    guards: &mut [FloorGuard; 2],
    skeleton: &Skeleton,
    rows: &mut [Vec<Vec<f32>>; 2],
    generated: [bool; 2],
    frames: usize,
) {
    for ((clip, guard), _) in rows
        .iter_mut()
        .zip(guards)
        .zip(generated)
        .filter(|(_, g)| *g)
    {
        let n = frames.min(clip.len());
        guard.apply(skeleton, &mut clip[..n]);
    }
}

/// The height of the lowest toe joint of a world-space motion row (`f64::INFINITY` for a rig
/// without toes).
pub fn lowest_toe(skeleton: &Skeleton, row: &[f32]) -> f64 {
    lowest_of(skeleton, &toe_joints(skeleton), row)
}

/// Both sides' toe joints ([`Skeleton::toes`]).
fn toe_joints(skeleton: &Skeleton) -> Vec<usize> {
    [Side::Left, Side::Right]
        .into_iter()
        .flat_map(|s| skeleton.toes(s))
        .collect()
}

/// The height of the lowest of `toes` in a world-space motion row.
fn lowest_of(skeleton: &Skeleton, toes: &[usize], row: &[f32]) -> f64 {
    let frame = decode_motion_frame(row);
    let pose = forward_kinematics(skeleton, &frame.rotations, frame.root);
    toes.iter()
        .map(|&j| pose.positions[j].y)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::layout::{JOINTS, MOTION_DIM, encode_motion_frame};
    use dyad_data::rotation::{Quat, Vec3};

    /// The T-pose with its root at height `y`, the left knee turned by `knee` radians about
    /// x.
    fn row(skeleton: &Skeleton, y: f64, knee: f64) -> Vec<f32> {
        let mut rotations = vec![Quat::IDENTITY; JOINTS];
        let leg = skeleton.index_of("LeftLeg").expect("Mixamo rig");
        rotations[leg] = Quat::from_axis_angle(Vec3::X, knee);
        let mut r = vec![0.0; MOTION_DIM];
        encode_motion_frame(&rotations, Vec3::new(0.3, y, -0.2), [1.0, 0.0], &mut r);
        r
    }

    #[test]
    fn a_sunken_chunk_is_lifted_onto_the_floor_and_the_lift_changes_smoothly() {
        let rig = Skeleton::mixamo();
        let rest = rig.offset(0).y;
        // Root height y puts the lowest toe at y - rest + floor.
        let floor = lowest_toe(&rig, &row(&rig, rest, 0.0));
        let on_floor = rest - floor;
        let mut guard = FloorGuard::default();
        // Chunk 1: 1.5 cm into the floor on every frame, 2.5 cm on one (a knee bent down
        // would lift one foot, so the depth is the root's here): lifted by 2.5 cm throughout.
        let mut chunk: Vec<_> = (0..15).map(|_| row(&rig, on_floor - 0.015, 0.0)).collect();
        chunk[6] = row(&rig, on_floor - 0.025, 0.0);
        let before = chunk.clone();
        let lift = guard.apply(&rig, &mut chunk);
        assert!((lift - 0.025).abs() < 1e-6, "{lift}");
        for (r, b) in chunk.iter().zip(&before) {
            let up = f64::from(r[ROOT.start + 1] - b[ROOT.start + 1]);
            assert!((up - 0.025).abs() < 1e-6, "{up}");
            assert!(lowest_toe(&rig, r) >= -1e-6);
            // Only the root height moved.
            for (c, (x, y)) in r.iter().zip(b).enumerate() {
                if c != ROOT.start + 1 {
                    assert_eq!(x, y, "column {c}");
                }
            }
        }
        // Chunk 2 stands on the floor: the lift falls from 2.5 cm to 0 along a
        // smoothstep (monotone, the last frame unlifted), never by more than a third of it
        // per frame.
        let mut chunk: Vec<_> = (0..15).map(|_| row(&rig, on_floor + 1e-4, 0.0)).collect();
        let before = chunk.clone();
        assert_eq!(guard.apply(&rig, &mut chunk), 0.0);
        let ups: Vec<f64> = chunk
            .iter()
            .zip(&before)
            .map(|(r, b)| f64::from(r[ROOT.start + 1] - b[ROOT.start + 1]))
            .collect();
        assert!(ups.windows(2).all(|w| w[1] <= w[0] + 1e-9), "{ups:?}");
        assert!(ups[14].abs() < 1e-7 && ups[0] > 0.02, "{ups:?}");
        assert!(ups.windows(2).all(|w| w[0] - w[1] < 0.025 / 3.0), "{ups:?}");
        // Chunk 3: a jump, 10 cm above the floor with one knee turned: passes unchanged.
        let mut jump: Vec<_> = (0..15).map(|_| row(&rig, on_floor + 0.1, -0.6)).collect();
        let before = jump.clone();
        assert_eq!(guard.apply(&rig, &mut jump), 0.0);
        assert_eq!(jump, before);
    }
}
