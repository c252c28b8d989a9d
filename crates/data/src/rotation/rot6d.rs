//! The 6D rotation representation of Zhou et al. 2019 ("On the Continuity of Rotation
//! Representations in Neural Networks"), in dyad's convention (SPEC 2): **the first two rows**
//! of the rotation matrix, decoded by Gram-Schmidt.

use super::{Mat3, Quat, Vec3};

/// `[R00, R01, R02, R10, R11, R12]`: the first two rows of a rotation matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rot6d(pub [f64; 6]);

impl Rot6d {
    pub const IDENTITY: Rot6d = Rot6d([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);

    pub fn from_mat3(m: &Mat3) -> Self {
        let [a, b, _] = m.m;
        Rot6d([a[0], a[1], a[2], b[0], b[1], b[2]])
    }

    pub fn from_quat(q: Quat) -> Self {
        Self::from_mat3(&q.to_mat3())
    }

    /// Gram-Schmidt decode: `r0 = a / |a|`, `r1 = normalize(b - (r0 . b) r0)`,
    /// `r2 = r0 x r1`; the matrix has rows `r0, r1, r2`. Degenerate input (zero or parallel
    /// rows, non-finite values) decodes to the identity rather than to NaN.
    pub fn to_mat3(&self) -> Mat3 {
        let a = Vec3::new(self.0[0], self.0[1], self.0[2]);
        let b = Vec3::new(self.0[3], self.0[4], self.0[5]);
        let Some(r0) = a.try_normalize() else {
            return Mat3::IDENTITY;
        };
        let Some(r1) = (b - r0 * r0.dot(b)).try_normalize() else {
            return Mat3::IDENTITY;
        };
        let r2 = r0.cross(r1);
        Mat3::from_rows([r0.to_array(), r1.to_array(), r2.to_array()])
    }

    pub fn to_quat(&self) -> Quat {
        Quat::from_mat3(&self.to_mat3())
    }
}
