//! Unit quaternions, `w, x, y, z` (SPEC 2: wxyz), and axis-angle.

use super::{Mat3, Vec3};
use std::ops::Mul;

/// A rotation quaternion `w + xi + yj + zk`. Composition follows matrices:
/// `(a * b).rotate(v) == a.rotate(b.rotate(v))`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Quat {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A rotation as a unit axis and an angle in radians (right-handed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisAngle {
    pub axis: Vec3,
    pub angle: f64,
}

impl Default for Quat {
    fn default() -> Self {
        Quat::IDENTITY
    }
}

impl Quat {
    pub const IDENTITY: Quat = Quat {
        w: 1.0,
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };

    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Self {
        Self { w, x, y, z }
    }

    pub fn to_array(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    pub fn from_array(a: [f64; 4]) -> Self {
        Self::new(a[0], a[1], a[2], a[3])
    }

    fn vector(self) -> Vec3 {
        Vec3::new(self.x, self.y, self.z)
    }

    pub fn dot(self, o: Quat) -> f64 {
        self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z
    }

    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }

    /// This quaternion scaled to unit length; a zero or non-finite one becomes the identity.
    pub fn normalize(self) -> Quat {
        let n = self.norm();
        if n > 1e-12 && n.is_finite() {
            Quat::new(self.w / n, self.x / n, self.y / n, self.z / n)
        } else {
            Quat::IDENTITY
        }
    }

    /// The inverse of a unit quaternion.
    pub fn conjugate(self) -> Quat {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    /// The same rotation with `w >= 0` (q and -q are the same rotation).
    pub fn canonical(self) -> Quat {
        if self.w < 0.0 {
            Quat::new(-self.w, -self.x, -self.y, -self.z)
        } else {
            self
        }
    }

    pub fn is_finite(self) -> bool {
        self.w.is_finite() && self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }

    /// Rotates `v` (assumes a unit quaternion).
    pub fn rotate(self, v: Vec3) -> Vec3 {
        // v' = v + 2 u x (u x v + w v), u the vector part.
        let u = self.vector();
        let t = u.cross(v) * 2.0;
        v + t * self.w + u.cross(t)
    }

    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Quat {
        let Some(a) = axis.try_normalize() else {
            return Quat::IDENTITY;
        };
        let (s, c) = (angle * 0.5).sin_cos();
        Quat::new(c, a.x * s, a.y * s, a.z * s)
    }

    /// Rotation vector (axis times angle in radians), e.g. SMPL-style axis-angle.
    pub fn from_rotation_vector(v: Vec3) -> Quat {
        let angle = v.norm();
        if angle < 1e-12 {
            Quat::IDENTITY
        } else {
            Quat::from_axis_angle(v / angle, angle)
        }
    }

    /// Axis and angle in `[0, pi]`; the identity gives axis +X and angle 0.
    pub fn to_axis_angle(self) -> AxisAngle {
        let q = self.normalize().canonical();
        let s = q.vector().norm();
        let angle = 2.0 * s.atan2(q.w);
        match q.vector().try_normalize() {
            Some(axis) if s > 1e-12 => AxisAngle { axis, angle },
            _ => AxisAngle {
                axis: Vec3::X,
                angle: 0.0,
            },
        }
    }

    pub fn to_rotation_vector(self) -> Vec3 {
        let aa = self.to_axis_angle();
        aa.axis * aa.angle
    }

    /// The rotation angle between two rotations, radians in `[0, pi]`.
    pub fn angle_to(self, o: Quat) -> f64 {
        // 2 atan2(|v|, |w|) of the relative rotation: accurate near 0, unlike acos.
        let r = self.normalize().conjugate() * o.normalize();
        2.0 * r.vector().norm().atan2(r.w.abs())
    }

    /// The smallest rotation taking direction `from` onto direction `to`. Opposite
    /// directions turn by pi about some axis orthogonal to `from`; zero vectors give the
    /// identity.
    pub fn from_rotation_arc(from: Vec3, to: Vec3) -> Quat {
        let (Some(a), Some(b)) = (from.try_normalize(), to.try_normalize()) else {
            return Quat::IDENTITY;
        };
        let d = a.dot(b);
        if d < -1.0 + 1e-12 {
            return Quat::from_axis_angle(a.any_orthogonal(), std::f64::consts::PI);
        }
        let c = a.cross(b);
        Quat::new(1.0 + d, c.x, c.y, c.z).normalize()
    }

    pub fn to_mat3(self) -> Mat3 {
        let Quat { w, x, y, z } = self.normalize();
        Mat3::from_rows([
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ])
    }

    /// From a rotation matrix (Shepperd's method: pick the largest diagonal term for
    /// stability). The result is canonical (`w >= 0`).
    pub fn from_mat3(r: &Mat3) -> Quat {
        let m = &r.m;
        let trace = m[0][0] + m[1][1] + m[2][2];
        let q = if trace > 0.0 {
            let s = (trace + 1.0).sqrt() * 2.0;
            Quat::new(
                0.25 * s,
                (m[2][1] - m[1][2]) / s,
                (m[0][2] - m[2][0]) / s,
                (m[1][0] - m[0][1]) / s,
            )
        } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
            let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
            Quat::new(
                (m[2][1] - m[1][2]) / s,
                0.25 * s,
                (m[0][1] + m[1][0]) / s,
                (m[0][2] + m[2][0]) / s,
            )
        } else if m[1][1] > m[2][2] {
            let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
            Quat::new(
                (m[0][2] - m[2][0]) / s,
                (m[0][1] + m[1][0]) / s,
                0.25 * s,
                (m[1][2] + m[2][1]) / s,
            )
        } else {
            let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
            Quat::new(
                (m[1][0] - m[0][1]) / s,
                (m[0][2] + m[2][0]) / s,
                (m[1][2] + m[2][1]) / s,
                0.25 * s,
            )
        };
        q.normalize().canonical()
    }

    /// Spherical linear interpolation along the shorter arc; `t = 0` gives `self`,
    /// `t = 1` gives `o` (up to sign).
    pub fn slerp(self, o: Quat, t: f64) -> Quat {
        let a = self.normalize();
        let mut b = o.normalize();
        let mut d = a.dot(b);
        if d < 0.0 {
            b = Quat::new(-b.w, -b.x, -b.y, -b.z);
            d = -d;
        }
        if d > 1.0 - 1e-9 {
            // Nearly equal: normalised lerp is exact to rounding here.
            return Quat::new(
                a.w + (b.w - a.w) * t,
                a.x + (b.x - a.x) * t,
                a.y + (b.y - a.y) * t,
                a.z + (b.z - a.z) * t,
            )
            .normalize();
        }
        let theta = d.acos();
        let s = theta.sin();
        let wa = ((1.0 - t) * theta).sin() / s;
        let wb = (t * theta).sin() / s;
        Quat::new(
            a.w * wa + b.w * wb,
            a.x * wa + b.x * wb,
            a.y * wa + b.y * wb,
            a.z * wa + b.z * wb,
        )
    }
}

impl Mul for Quat {
    type Output = Quat;
    /// Hamilton product: `self` applied after `o`.
    fn mul(self, o: Quat) -> Quat {
        Quat::new(
            self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        )
    }
}

impl Mul<Vec3> for Quat {
    type Output = Vec3;
    fn mul(self, v: Vec3) -> Vec3 {
        self.rotate(v)
    }
}
