//! Motion I/O and joint-map detection on the BEAT-like reference rig of `dyad-synth` (a
//! skeleton that really differs from Mixamo: BEAT/ZEGGS names, cm, another rest pose). These
//! lived as unit tests of `dyad-data` until the rig moved into the synthetic-data crate; a
//! unit test cannot use a crate that depends on its own crate, an integration test can.

use dyad_data::motion::{Motion, guess_unit};
use dyad_data::retarget::JointMap;
use dyad_data::rotation::{EulerOrder, Quat, Vec3};
use dyad_synth::rigs;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniformly distributed random rotations (Shoemake's method), seeded; the same draws as
/// `dyad_data::rotation::testing::random_quats`.
fn random_quats(seed: u64, n: usize) -> Vec<Quat> {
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

#[test]
fn the_beat_like_rig_is_detected_as_beat() {
    let beat = rigs::beat_like();
    let map = JointMap::detect(&beat).unwrap();
    assert_eq!(map.name, "beat");
    assert_eq!(map.pairs.len(), 65);
}

#[test]
fn bvh_round_trip_keeps_the_motion_in_every_order() {
    let beat = rigs::beat_like().scaled(0.01);
    let n = beat.len();
    let rots = random_quats(31, 3 * n);
    let roots = vec![
        Vec3::new(0.1, 1.0, -0.2),
        Vec3::new(0.2, 1.1, -0.1),
        Vec3::new(0.3, 0.9, 0.0),
    ];
    let clip = Motion::new(beat, 120.0, rots, roots).unwrap();
    for order in EulerOrder::ALL {
        let bvh = clip.to_bvh(order, 100.0);
        let text = dyad_data::bvh::to_string(&bvh);
        let back = Motion::from_bvh(&dyad_data::bvh::parse(&text).unwrap(), 0.01).unwrap();
        assert_eq!(back.num_frames(), 3);
        assert!((back.fps() - 120.0).abs() < 1e-3);
        for f in 0..3 {
            for (a, b) in clip.rotations(f).iter().zip(back.rotations(f)) {
                assert!(a.angle_to(*b) < 1e-5, "{order}");
            }
            assert!((clip.root(f) - back.root(f)).norm() < 1e-6);
        }
    }
}

#[test]
fn units_are_guessed_from_the_rest_height() {
    let clip = Motion::rest(rigs::beat_like().scaled(0.01), 30.0, 1).unwrap();
    assert_eq!(
        guess_unit(&clip.to_bvh(EulerOrder::ZYX, 100.0))
            .unwrap()
            .unit,
        "cm"
    );
    assert_eq!(
        guess_unit(&clip.to_bvh(EulerOrder::ZYX, 1.0)).unwrap().unit,
        "m"
    );
    assert!(guess_unit(&clip.to_bvh(EulerOrder::ZYX, 1e4)).is_none());
}
