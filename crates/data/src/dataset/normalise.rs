//! Alternant root normalisation and yaw augmentation (paper sec. 3.2, SPEC 3.3).
//!
//! Per window, the primary person's root x/z at the last past frame is moved to the origin
//! and the same offset is applied to the other person, so their relative placement survives;
//! then both persons are turned by the same yaw about the origin (the paper's runtime
//! augmentation of facing directions). [`Normalisation::apply`] and
//! [`Normalisation::invert`] are exact inverses on motion and trajectory rows, and both are
//! rigid motions of the floor plane, so distances between the persons are unchanged.
//! Mirroring (swap left and right) is [`mirror_motion_row`] / [`mirror_trajectory_row`].

use crate::layout::{CONTACT, MOTION_DIM, ROOT, TRAJ_DIM};
use crate::rotation::{Quat, Rot6d, Vec3};

/// How the normalisation origin is chosen per window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalisationMode {
    /// The primary is drawn at random from the pair (the paper's alternant normalisation).
    Alternant,
    /// The primary is always the generated person (the "w/o alternant" ablation).
    #[serde(rename = "self")]
    SelfPrimary,
    /// No translation (world coordinates).
    None,
}

/// A translation to the origin followed by a yaw about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalisation {
    pub origin_x: f64,
    pub origin_z: f64,
    pub yaw: f64,
}

fn rotate_xz(x: f64, z: f64, yaw: f64) -> (f64, f64) {
    // Ry(yaw) applied to (x, 0, z).
    let (s, c) = yaw.sin_cos();
    (c * x + s * z, -s * x + c * z)
}

impl Normalisation {
    pub const IDENTITY: Normalisation = Normalisation {
        origin_x: 0.0,
        origin_z: 0.0,
        yaw: 0.0,
    };

    fn map_xz(&self, x: f64, z: f64, forward: bool) -> (f64, f64) {
        if forward {
            rotate_xz(x - self.origin_x, z - self.origin_z, self.yaw)
        } else {
            let (x, z) = rotate_xz(x, z, -self.yaw);
            (x + self.origin_x, z + self.origin_z)
        }
    }

    fn turn_root(&self, row: &mut [f32], forward: bool) {
        let yaw = if forward { self.yaw } else { -self.yaw };
        let q = Rot6d(std::array::from_fn(|i| f64::from(row[i]))).to_quat();
        let turned = Rot6d::from_quat(Quat::from_axis_angle(Vec3::Y, yaw) * q).0;
        for (o, v) in row[0..6].iter_mut().zip(turned) {
            *o = v as f32;
        }
    }

    fn motion(&self, row: &mut [f32], forward: bool) {
        debug_assert_eq!(row.len(), MOTION_DIM);
        let (x, z) = self.map_xz(
            f64::from(row[ROOT.start]),
            f64::from(row[ROOT.start + 2]),
            forward,
        );
        row[ROOT.start] = x as f32;
        row[ROOT.start + 2] = z as f32;
        if self.yaw != 0.0 {
            self.turn_root(row, forward);
        }
    }

    fn trajectory(&self, row: &mut [f32], forward: bool) {
        debug_assert_eq!(row.len(), TRAJ_DIM);
        let (x, z) = self.map_xz(f64::from(row[0]), f64::from(row[1]), forward);
        row[0] = x as f32;
        row[1] = z as f32;
        if self.yaw != 0.0 {
            let yaw = super::trajectory::row_yaw(row) + if forward { self.yaw } else { -self.yaw };
            row.copy_from_slice(&super::trajectory::trajectory_row(x, z, yaw));
        }
    }

    /// Normalises motion rows (`frames * MOTION_DIM`) in place.
    pub fn apply_motion(&self, rows: &mut [f32]) {
        rows.chunks_exact_mut(MOTION_DIM)
            .for_each(|r| self.motion(r, true));
    }

    /// Undoes [`Normalisation::apply_motion`].
    pub fn invert_motion(&self, rows: &mut [f32]) {
        rows.chunks_exact_mut(MOTION_DIM)
            .for_each(|r| self.motion(r, false));
    }

    /// Normalises trajectory rows (`frames * TRAJ_DIM`) in place.
    pub fn apply_trajectory(&self, rows: &mut [f32]) {
        rows.chunks_exact_mut(TRAJ_DIM)
            .for_each(|r| self.trajectory(r, true));
    }

    /// Undoes [`Normalisation::apply_trajectory`].
    pub fn invert_trajectory(&self, rows: &mut [f32]) {
        rows.chunks_exact_mut(TRAJ_DIM)
            .for_each(|r| self.trajectory(r, false));
    }
}

/// Mirrors rotation `q` through the body's sagittal plane (x -> -x): `(w, x, -y, -z)`.
fn mirror_quat(q: Quat) -> Quat {
    Quat::new(q.w, q.x, -q.y, -q.z)
}

/// Mirrors one motion row: left and right joints swap (`mirror_map` from
/// [`crate::skeleton::Skeleton::mirror_map`]), rotations reflect, root x flips, contacts swap.
pub fn mirror_motion_row(row: &[f32], mirror_map: &[usize]) -> Vec<f32> {
    let mut out = row.to_vec();
    for (j, &m) in mirror_map.iter().enumerate() {
        let src = &row[6 * m..6 * m + 6];
        let q = Rot6d(std::array::from_fn(|i| f64::from(src[i]))).to_quat();
        for (o, v) in out[6 * j..6 * j + 6]
            .iter_mut()
            .zip(Rot6d::from_quat(mirror_quat(q)).0)
        {
            *o = v as f32;
        }
    }
    out[ROOT.start] = -row[ROOT.start];
    out[CONTACT.start] = row[CONTACT.start + 1];
    out[CONTACT.start + 1] = row[CONTACT.start];
    out
}

/// Mirrors one trajectory row: x flips, the yaw changes sign.
pub fn mirror_trajectory_row(row: &[f32]) -> [f32; TRAJ_DIM] {
    let yaw = super::trajectory::row_yaw(row);
    super::trajectory::trajectory_row(-f64::from(row[0]), f64::from(row[1]), -yaw)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::forward_kinematics;
    use crate::layout::{decode_motion_frame, encode_motion_frame};
    use crate::rotation::testing::random_quats;
    use crate::skeleton::Skeleton;

    fn row(seed: u64, root: Vec3) -> Vec<f32> {
        let mut r = vec![0.0; MOTION_DIM];
        encode_motion_frame(&random_quats(seed, 65), root, [1.0, 0.0], &mut r);
        r
    }

    #[test]
    fn denormalise_of_normalise_is_identity_and_keeps_distances() {
        let (mut a, mut b) = (
            row(1, Vec3::new(3.0, 0.9, -2.0)),
            row(2, Vec3::new(4.5, 1.0, 0.5)),
        );
        let (a0, b0) = (a.clone(), b.clone());
        let dist = |a: &[f32], b: &[f32]| {
            ((a[ROOT.start] - b[ROOT.start]).hypot(a[ROOT.start + 2] - b[ROOT.start + 2])) as f64
        };
        let n = Normalisation {
            origin_x: 3.0,
            origin_z: -2.0,
            yaw: 0.8,
        };
        n.apply_motion(&mut a);
        n.apply_motion(&mut b);
        assert!(
            a[ROOT.start].abs() < 1e-6 && a[ROOT.start + 2].abs() < 1e-6,
            "primary at the origin"
        );
        assert!((dist(&a, &b) - dist(&a0, &b0)).abs() < 1e-5);
        assert_eq!(a[ROOT.start + 1], a0[ROOT.start + 1], "height untouched");
        n.invert_motion(&mut a);
        n.invert_motion(&mut b);
        for (x, y) in a.iter().zip(&a0).chain(b.iter().zip(&b0)) {
            assert!((x - y).abs() < 1e-5);
        }
    }

    #[test]
    fn yaw_turns_the_whole_body_about_the_origin() {
        let rig = Skeleton::mixamo();
        let mut r = row(3, Vec3::new(1.0, 1.0, 0.0));
        let before = decode_motion_frame(&r);
        let p0 = forward_kinematics(&rig, &before.rotations, before.root).positions;
        let n = Normalisation {
            origin_x: 0.0,
            origin_z: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        n.apply_motion(&mut r);
        let after = decode_motion_frame(&r);
        let p1 = forward_kinematics(&rig, &after.rotations, after.root).positions;
        let q = Quat::from_axis_angle(Vec3::Y, std::f64::consts::FRAC_PI_2);
        for (a, b) in p0.iter().zip(&p1) {
            assert!((q.rotate(*a) - *b).norm() < 1e-5);
        }
    }

    #[test]
    fn trajectory_rows_normalise_and_invert() {
        let mut t = super::super::trajectory::trajectory_row(2.0, 1.0, 0.3).to_vec();
        let t0 = t.clone();
        let n = Normalisation {
            origin_x: 2.0,
            origin_z: 1.0,
            yaw: -1.1,
        };
        n.apply_trajectory(&mut t);
        assert!(t[0].abs() < 1e-6 && t[1].abs() < 1e-6);
        assert!((super::super::trajectory::row_yaw(&t) - (0.3 - 1.1)).abs() < 1e-5);
        n.invert_trajectory(&mut t);
        for (x, y) in t.iter().zip(&t0) {
            assert!((x - y).abs() < 1e-5);
        }
    }

    #[test]
    fn mirroring_reflects_the_pose_and_is_an_involution() {
        let rig = Skeleton::mixamo();
        let map = rig.mirror_map();
        let r = row(4, Vec3::new(0.3, 1.0, 0.2));
        let m = mirror_motion_row(&r, &map);
        let (a, b) = (decode_motion_frame(&r), decode_motion_frame(&m));
        let pa = forward_kinematics(&rig, &a.rotations, a.root).positions;
        let pb = forward_kinematics(&rig, &b.rotations, b.root).positions;
        for j in 0..rig.len() {
            let want = Vec3::new(-pa[map[j]].x, pa[map[j]].y, pa[map[j]].z);
            assert!((pb[j] - want).norm() < 2e-3, "{}", rig.name(j));
        }
        assert_eq!(b.contact, [0.0, 1.0]);
        let back = mirror_motion_row(&m, &map);
        for (x, y) in back.iter().zip(&r) {
            assert!((x - y).abs() < 1e-5);
        }
    }
}
