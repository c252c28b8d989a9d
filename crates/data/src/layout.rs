//! The per-frame feature layouts shared by datasets, model and runtime — defined here once.
//!
//! **Motion** (SPEC 2), `D = 65 * 6 + 3 + 2 = 395` per person and frame:
//! `[rot6d of the 65 local joint rotations (390) | root x, y, z (3) | contact left, right (2)]`.
//! Joint `j`'s 6D occupies columns `6j..6j+6` in skeleton order; 6D is the first two rows of
//! the rotation matrix ([`Rot6d`]). Root x/z are relative to the window's normalisation origin,
//! y is the absolute height above the floor. Contacts are 0/1 labels from ground truth.
//! (The paper's printout shows 396 inputs, CAMDM's `(J+1)*6`; 395 follows its formula.)
//!
//! **Trajectory** (SPEC 2), 8 per person and frame: `[x, z | rot6d of the facing yaw (6)]`.
//!
//! **Speech** (SPEC 4.1), 29 per person and frame: `[mel (27) | rhythm (1) | token (1)]`.
//! The token column holds the semantic token *index* as an exact small integer in `f32`
//! (`-1` when a clip has no token source); the model looks it up in a learned table rather
//! than treating it as a magnitude.

use crate::rotation::{Quat, Rot6d, Vec3};
use std::ops::Range;

/// Joints of the motion rig.
pub const JOINTS: usize = 65;
/// Columns of the 6D joint rotations.
pub const ROT6D: Range<usize> = 0..JOINTS * 6;
/// Columns of the root translation x, y, z.
pub const ROOT: Range<usize> = JOINTS * 6..JOINTS * 6 + 3;
/// Columns of the left and right foot contact labels.
pub const CONTACT: Range<usize> = JOINTS * 6 + 3..JOINTS * 6 + 5;
/// Motion feature width.
pub const MOTION_DIM: usize = JOINTS * 6 + 5;

/// Trajectory feature width: planar position (2) and facing 6D (6).
pub const TRAJ_DIM: usize = 8;
/// Columns of the planar root position x, z in a trajectory row.
pub const TRAJ_POS: Range<usize> = 0..2;
/// Columns of the facing direction's 6D in a trajectory row.
pub const TRAJ_FACING: Range<usize> = 2..8;

/// Speech feature width.
pub const SPEECH_DIM: usize = 29;
/// Mel band columns of a speech row.
pub const MEL: Range<usize> = 0..27;
/// The rhythm column of a speech row.
pub const RHYTHM: usize = 27;
/// The semantic token column of a speech row.
pub const TOKEN: usize = 28;

/// One frame of motion in feature form.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFrame {
    pub rotations: Vec<Quat>,
    pub root: Vec3,
    pub contact: [f32; 2],
}

/// Writes one frame's features into `out` (`MOTION_DIM` values).
///
/// # Panics
/// If `rotations` does not hold [`JOINTS`] entries or `out` is not `MOTION_DIM` long.
pub fn encode_motion_frame(rotations: &[Quat], root: Vec3, contact: [f32; 2], out: &mut [f32]) {
    assert_eq!(rotations.len(), JOINTS, "one rotation per rig joint");
    assert_eq!(out.len(), MOTION_DIM, "a motion row is MOTION_DIM wide");
    for (j, q) in rotations.iter().enumerate() {
        let r6 = Rot6d::from_quat(*q);
        for (o, v) in out[6 * j..6 * j + 6].iter_mut().zip(r6.0) {
            *o = v as f32;
        }
    }
    for (o, v) in out[ROOT].iter_mut().zip(root.to_array()) {
        *o = v as f32;
    }
    out[CONTACT].copy_from_slice(&contact);
}

/// Reads one frame back from features (6D decoded by Gram-Schmidt).
pub fn decode_motion_frame(row: &[f32]) -> MotionFrame {
    assert_eq!(row.len(), MOTION_DIM, "a motion row is MOTION_DIM wide");
    let rotations = (0..JOINTS)
        .map(|j| {
            let c = &row[6 * j..6 * j + 6];
            Rot6d([c[0], c[1], c[2], c[3], c[4], c[5]].map(f64::from)).to_quat()
        })
        .collect();
    let r = &row[ROOT];
    MotionFrame {
        rotations,
        root: Vec3::new(r[0].into(), r[1].into(), r[2].into()),
        contact: [row[CONTACT.start], row[CONTACT.start + 1]],
    }
}

// The widths follow the spec and the blocks tile each row: checked when the crate compiles.
const _: () = {
    assert!(MOTION_DIM == 395);
    assert!(CONTACT.end == MOTION_DIM);
    assert!(TRAJ_FACING.end == TRAJ_DIM);
    assert!(TOKEN + 1 == SPEECH_DIM);
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::testing::random_quats;

    #[test]
    fn encode_decode_round_trip() {
        let rots = random_quats(21, JOINTS);
        let mut row = vec![0.0; MOTION_DIM];
        encode_motion_frame(&rots, Vec3::new(0.5, 0.9, -1.5), [1.0, 0.0], &mut row);
        // Joint 3's 6D sits at columns 18..24 and is its matrix's first two rows.
        let m = rots[3].to_mat3();
        assert!(
            (row[18] as f64 - m.m[0][0]).abs() < 1e-6 && (row[23] as f64 - m.m[1][2]).abs() < 1e-6
        );
        let back = decode_motion_frame(&row);
        for (a, b) in rots.iter().zip(&back.rotations) {
            assert!(a.angle_to(*b) < 1e-5);
        }
        assert!((back.root - Vec3::new(0.5, 0.9, -1.5)).norm() < 1e-6);
        assert_eq!(back.contact, [1.0, 0.0]);
    }
}
