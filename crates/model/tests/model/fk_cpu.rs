//! The tensor FK layer equals the CPU FK of dyad-data within 1e-5 on random rotations of the
//! 65-joint Mixamo rig, through the motion feature layout (6D encode/decode, root).

use burn::tensor::{Device, Tensor, TensorData};
use dyad_data::fk::{forward_kinematics, forward_kinematics_rest};
use dyad_data::layout::{MOTION_DIM, encode_motion_frame};
use dyad_data::rotation::{Quat, Vec3};
use dyad_data::skeleton::Skeleton;
use dyad_model::ForwardKinematics;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::values;

/// Uniformly distributed rotations (Shoemake 1992, "Uniform random rotations").
fn random_quats(rng: &mut ChaCha8Rng, n: usize) -> Vec<Quat> {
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

#[test]
fn tensor_fk_equals_cpu_fk_on_random_rotations() {
    let device = Device::flex();
    let rig = Skeleton::mixamo();
    let fk = ForwardKinematics::from_skeleton(&rig).unwrap();
    let (batch, frames) = (2, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut rows = vec![0.0f32; batch * frames * MOTION_DIM];
    let mut expected = Vec::new();
    for row in rows.chunks_mut(MOTION_DIM) {
        let local = random_quats(&mut rng, rig.len());
        let root = Vec3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(0.5..1.2),
            rng.random_range(-2.0..2.0),
        );
        encode_motion_frame(&local, root, [1.0, 0.0], row);
        // The CPU reference sees the rotations the features can hold (f32 6D), decoded in f64.
        let pose = forward_kinematics(&rig, &local, root);
        expected.extend(pose.positions.iter().flat_map(|p| [p.x, p.y, p.z]));
    }
    let motion =
        Tensor::<3>::from_data(TensorData::new(rows, [batch, frames, MOTION_DIM]), &device);
    let positions = fk.forward(motion).unwrap();
    assert_eq!(positions.dims(), [batch, frames, rig.len(), 3]);
    let got = values(positions);
    let worst = got
        .iter()
        .zip(&expected)
        .map(|(g, e)| (*g as f64 - e).abs())
        .fold(0.0, f64::max);
    println!("max |tensor FK - CPU FK| = {worst:e} m");
    assert!(
        worst < 1e-5,
        "tensor FK differs from the CPU FK by {worst} m"
    );
}

#[test]
fn tensor_fk_of_the_rest_pose_is_the_rest_pose() {
    let device = Device::flex();
    let rig = Skeleton::mixamo();
    let fk = ForwardKinematics::from_skeleton(&rig).unwrap();
    let rest = forward_kinematics_rest(&rig);
    let mut row = vec![0.0f32; MOTION_DIM];
    encode_motion_frame(
        &vec![Quat::IDENTITY; rig.len()],
        rig.offset(0),
        [0.0, 0.0],
        &mut row,
    );
    let motion = Tensor::<3>::from_data(TensorData::new(row, [1, 1, MOTION_DIM]), &device);
    let got = values(fk.forward(motion).unwrap());
    for (j, p) in rest.positions.iter().enumerate() {
        for (k, want) in [p.x, p.y, p.z].into_iter().enumerate() {
            assert!(
                (got[3 * j + k] as f64 - want).abs() < 1e-6,
                "joint {}",
                rig.name(j)
            );
        }
    }
}
