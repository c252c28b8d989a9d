//! Euler angles in any of the six Tait-Bryan orders, with BVH semantics.
//!
//! An order names the axes in the sequence they appear in a BVH `CHANNELS` line:
//! `Zrotation Xrotation Yrotation` is [`EulerOrder::ZXY`] and means `R = Rz(a) * Rx(b) * Ry(c)`
//! (intrinsic rotations, the first listed applied outermost). BEAT/ZEGGS use ZYX, Mixamo XYZ.

use super::{Mat3, Quat};
use std::fmt;
use std::str::FromStr;

/// The six Tait-Bryan orders. The axes are read left to right; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(
    feature = "clap",
    derive(clap::ValueEnum),
    value(rename_all = "verbatim")
)]
pub enum EulerOrder {
    XYZ,
    XZY,
    YXZ,
    YZX,
    ZXY,
    ZYX,
}

impl EulerOrder {
    pub const ALL: [EulerOrder; 6] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
    ];

    /// Axis indices (0 = X, 1 = Y, 2 = Z) in order.
    pub fn axes(self) -> [usize; 3] {
        match self {
            EulerOrder::XYZ => [0, 1, 2],
            EulerOrder::XZY => [0, 2, 1],
            EulerOrder::YXZ => [1, 0, 2],
            EulerOrder::YZX => [1, 2, 0],
            EulerOrder::ZXY => [2, 0, 1],
            EulerOrder::ZYX => [2, 1, 0],
        }
    }

    /// The order with these axes, if they are a permutation of X, Y, Z.
    pub fn from_axes(axes: [usize; 3]) -> Option<EulerOrder> {
        EulerOrder::ALL.into_iter().find(|o| o.axes() == axes)
    }

    /// +1 for the cyclic orders (XYZ, YZX, ZXY), -1 for the others.
    fn parity(self) -> f64 {
        match self {
            EulerOrder::XYZ | EulerOrder::YZX | EulerOrder::ZXY => 1.0,
            _ => -1.0,
        }
    }
}

impl fmt::Display for EulerOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = ['X', 'Y', 'Z'];
        let [a, b, c] = self.axes();
        write!(f, "{}{}{}", names[a], names[b], names[c])
    }
}

impl FromStr for EulerOrder {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EulerOrder::ALL
            .into_iter()
            .find(|o| o.to_string().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!("unknown Euler order `{s}` (expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX)")
            })
    }
}

/// Three angles in radians, in the sequence of `order`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler {
    pub order: EulerOrder,
    pub angles: [f64; 3],
}

impl Euler {
    pub fn new(order: EulerOrder, angles: [f64; 3]) -> Self {
        Self { order, angles }
    }

    /// From angles in degrees (as stored in BVH files).
    pub fn from_degrees(order: EulerOrder, deg: [f64; 3]) -> Self {
        Self::new(order, deg.map(f64::to_radians))
    }

    pub fn to_degrees(&self) -> [f64; 3] {
        self.angles.map(f64::to_degrees)
    }

    pub fn to_mat3(&self) -> Mat3 {
        let [i, j, k] = self.order.axes();
        let [a, b, c] = self.angles;
        Mat3::from_axis_index(i, a) * Mat3::from_axis_index(j, b) * Mat3::from_axis_index(k, c)
    }

    pub fn to_quat(&self) -> Quat {
        let [i, j, k] = self.order.axes();
        let [a, b, c] = self.angles;
        let axis = |n: usize| {
            super::Vec3::new(
                (n == 0) as u8 as f64,
                (n == 1) as u8 as f64,
                (n == 2) as u8 as f64,
            )
        };
        Quat::from_axis_angle(axis(i), a)
            * Quat::from_axis_angle(axis(j), b)
            * Quat::from_axis_angle(axis(k), c)
    }

    /// Decomposes a rotation matrix into angles of `order`, the middle angle in
    /// `[-pi/2, pi/2]`. At gimbal lock (middle angle +-90 degrees) the last angle is set to 0.
    ///
    /// For `R = Ri(a) Rj(b) Rk(c)` with parity `p` (+1 cyclic): `R[i][k] = p sin b`,
    /// `tan a = -p R[j][k] / R[k][k]`, `tan c = -p R[i][j] / R[i][i]`.
    pub fn from_mat3(m: &Mat3, order: EulerOrder) -> Euler {
        let [i, j, k] = order.axes();
        let p = order.parity();
        let r = &m.m;
        let sb = (p * r[i][k]).clamp(-1.0, 1.0);
        let b = sb.asin();
        if sb.abs() < 1.0 - 1e-10 {
            let a = (-p * r[j][k]).atan2(r[k][k]);
            let c = (-p * r[i][j]).atan2(r[i][i]);
            Euler::new(order, [a, b, c])
        } else {
            // c = 0: R = Ri(a) Rj(b), whose (k, j) entry is p sin a and (j, j) entry cos a.
            let a = (p * r[k][j]).atan2(r[j][j]);
            Euler::new(order, [a, b, 0.0])
        }
    }

    pub fn from_quat(q: Quat, order: EulerOrder) -> Euler {
        Euler::from_mat3(&q.to_mat3(), order)
    }
}
