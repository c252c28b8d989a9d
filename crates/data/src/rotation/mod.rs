//! Rotation types and typed conversions between them (SPEC 2).
//!
//! - [`Quat`]: unit quaternion, `w, x, y, z`; the working type of motion data and FK.
//! - [`Mat3`]: row-major 3x3 matrix acting on column vectors.
//! - [`Rot6d`]: the first two rows of the matrix (the model's rotation features),
//!   decoded by Gram-Schmidt.
//! - [`Euler`] / [`EulerOrder`]: angles in any of the six orders with BVH semantics.
//! - [`AxisAngle`] and rotation vectors.
//!
//! Every conversion is a named function (`Quat::from_mat3`, `Rot6d::to_quat`, ...); there are
//! no implicit `From` impls between representations.

mod euler;
mod matrix;
mod quat;
mod rot6d;
mod vec3;

pub use euler::{Euler, EulerOrder};
pub use matrix::Mat3;
pub use quat::{AxisAngle, Quat};
pub use rot6d::Rot6d;
pub use vec3::Vec3;

#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Uniformly distributed random rotations (Shoemake's method), seeded.
    pub fn random_quats(seed: u64, n: usize) -> Vec<Quat> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
                let tau = std::f64::consts::TAU;
                let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                Quat::new(
                    a * (tau * u2).sin(),
                    a * (tau * u2).cos(),
                    b * (tau * u3).sin(),
                    b * (tau * u3).cos(),
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::testing::random_quats;
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn same_rotation(a: Quat, b: Quat) -> f64 {
        a.angle_to(b)
    }

    #[test]
    fn hand_computed_axis_rotations() {
        // Rz(90 deg) takes +X to +Y; Rx(90) takes +Y to +Z; Ry(90) takes +Z to +X.
        let cases = [
            (Vec3::Z, Vec3::X, Vec3::Y),
            (Vec3::X, Vec3::Y, Vec3::Z),
            (Vec3::Y, Vec3::Z, Vec3::X),
        ];
        for (axis, from, to) in cases {
            let q = Quat::from_axis_angle(axis, FRAC_PI_2);
            assert!((q.rotate(from) - to).norm() < 1e-12, "{axis:?}");
            assert!((q.to_mat3() * from - to).norm() < 1e-12, "{axis:?}");
        }
        let rz = Mat3::from_axis_index(2, FRAC_PI_2);
        assert!((rz * Vec3::X - Vec3::Y).norm() < 1e-12);
    }

    #[test]
    fn quat_matrix_round_trip_and_agreement() {
        for q in random_quats(1, 500) {
            let m = q.to_mat3();
            assert!((m.determinant() - 1.0).abs() < 1e-9);
            let back = Quat::from_mat3(&m);
            assert!(same_rotation(q, back) < 1e-6);
            let v = Vec3::new(0.3, -1.2, 2.0);
            assert!((q.rotate(v) - m * v).norm() < 1e-9);
        }
    }

    #[test]
    fn composition_matches_matrices() {
        let qs = random_quats(2, 200);
        for w in qs.windows(2) {
            let (a, b) = (w[0], w[1]);
            let lhs = (a * b).to_mat3();
            let rhs = a.to_mat3() * b.to_mat3();
            assert!(lhs.max_abs_diff(&rhs) < 1e-9);
        }
    }

    #[test]
    fn rot6d_round_trip_and_layout() {
        for q in random_quats(3, 500) {
            let m = q.to_mat3();
            let r6 = Rot6d::from_mat3(&m);
            // First two rows, in order.
            assert_eq!(r6.0[..3], m.m[0]);
            assert_eq!(r6.0[3..], m.m[1]);
            assert!(r6.to_mat3().max_abs_diff(&m) < 1e-6);
            assert!(same_rotation(r6.to_quat(), q) < 1e-6);
        }
    }

    #[test]
    fn rot6d_decode_orthonormalises_noisy_input() {
        let r6 = Rot6d([2.0, 0.0, 0.0, 0.5, 3.0, 0.0]);
        assert!(r6.to_mat3().max_abs_diff(&Mat3::IDENTITY) < 1e-12);
        let bad = Rot6d([f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(bad.to_mat3(), Mat3::IDENTITY);
        let parallel = Rot6d([1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert_eq!(parallel.to_mat3(), Mat3::IDENTITY);
    }

    #[test]
    fn euler_round_trips_in_all_orders() {
        for order in EulerOrder::ALL {
            for q in random_quats(4, 300) {
                let e = Euler::from_quat(q, order);
                assert!(same_rotation(e.to_quat(), q) < 1e-6, "{order}");
                assert!(e.to_mat3().max_abs_diff(&q.to_mat3()) < 1e-6, "{order}");
            }
        }
    }

    #[test]
    fn euler_matrix_matches_bvh_semantics() {
        // "Zrotation Xrotation Yrotation" = Rz(a) Rx(b) Ry(c).
        let e = Euler::from_degrees(EulerOrder::ZXY, [30.0, -20.0, 75.0]);
        let expected = Mat3::from_axis_index(2, 30f64.to_radians())
            * Mat3::from_axis_index(0, (-20f64).to_radians())
            * Mat3::from_axis_index(1, 75f64.to_radians());
        assert!(e.to_mat3().max_abs_diff(&expected) < 1e-12);
        assert!(e.to_quat().to_mat3().max_abs_diff(&expected) < 1e-12);
        let back = Euler::from_mat3(&expected, EulerOrder::ZXY).to_degrees();
        for (a, b) in back.iter().zip([30.0, -20.0, 75.0]) {
            assert!((a - b).abs() < 1e-9);
        }
    }

    #[test]
    fn euler_gimbal_lock_still_reproduces_the_rotation() {
        for order in EulerOrder::ALL {
            for middle in [FRAC_PI_2, -FRAC_PI_2] {
                let e = Euler::new(order, [0.4, middle, -0.7]);
                let back = Euler::from_mat3(&e.to_mat3(), order);
                assert!(
                    back.to_mat3().max_abs_diff(&e.to_mat3()) < 1e-6,
                    "{order} {middle}"
                );
            }
        }
    }

    #[test]
    fn euler_order_parses_and_prints() {
        for order in EulerOrder::ALL {
            assert_eq!(order.to_string().parse::<EulerOrder>().unwrap(), order);
        }
        assert!("XXY".parse::<EulerOrder>().is_err());
    }

    #[test]
    fn axis_angle_round_trip() {
        for q in random_quats(5, 300) {
            let aa = q.to_axis_angle();
            assert!((0.0..=PI + 1e-12).contains(&aa.angle));
            assert!(same_rotation(Quat::from_axis_angle(aa.axis, aa.angle), q) < 1e-6);
            assert!(same_rotation(Quat::from_rotation_vector(q.to_rotation_vector()), q) < 1e-6);
        }
        assert_eq!(Quat::IDENTITY.to_axis_angle().angle, 0.0);
    }

    #[test]
    fn slerp_endpoints_midpoint_and_short_arc() {
        let a = Quat::from_axis_angle(Vec3::Y, 0.2);
        let b = Quat::from_axis_angle(Vec3::Y, 1.4);
        assert!(same_rotation(a.slerp(b, 0.0), a) < 1e-9);
        assert!(same_rotation(a.slerp(b, 1.0), b) < 1e-9);
        assert!(same_rotation(a.slerp(b, 0.5), Quat::from_axis_angle(Vec3::Y, 0.8)) < 1e-9);
        // -b is the same rotation; slerp must still take the short way.
        let nb = Quat::new(-b.w, -b.x, -b.y, -b.z);
        assert!(same_rotation(a.slerp(nb, 0.25), Quat::from_axis_angle(Vec3::Y, 0.5)) < 1e-9);
        // Constant angular speed.
        for q in random_quats(6, 50).windows(2) {
            let (p, r) = (q[0], q[1]);
            let total = p.angle_to(r);
            let m = p.slerp(r, 0.3);
            assert!((p.angle_to(m) - 0.3 * total).abs() < 1e-6);
        }
    }

    #[test]
    fn rotation_arc_maps_directions() {
        let qs = random_quats(7, 100);
        for w in qs.windows(2) {
            let from = w[0].rotate(Vec3::X);
            let to = w[1].rotate(Vec3::Y);
            assert!((Quat::from_rotation_arc(from, to).rotate(from) - to).norm() < 1e-9);
        }
        let q = Quat::from_rotation_arc(Vec3::X, -Vec3::X);
        assert!((q.rotate(Vec3::X) + Vec3::X).norm() < 1e-9);
    }
}
