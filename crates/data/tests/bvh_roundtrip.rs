//! read -> write -> read keeps everything up to print precision (6 decimals), on the sample,
//! on the Mixamo reference file and on random skeletons; writing twice gives identical text.

mod common;

use dyad_data::bvh::{self, Bvh, BvhJoint, Channel};
use proptest::prelude::*;

/// Half a unit in the 6th decimal, plus slack for the binary representation of large values.
const PRINT_PRECISION: f64 = 5e-7 + 1e-12;

fn assert_same_up_to_print_precision(a: &Bvh, b: &Bvh) {
    assert_eq!(a.joints.len(), b.joints.len());
    for (x, y) in a.joints.iter().zip(&b.joints) {
        assert_eq!(
            (&x.name, x.parent, &x.channels),
            (&y.name, y.parent, &y.channels)
        );
        assert_eq!(x.end_site.is_some(), y.end_site.is_some(), "{}", x.name);
        let pairs = x
            .offset
            .iter()
            .zip(&y.offset)
            .chain(x.end_site.iter().flatten().zip(y.end_site.iter().flatten()));
        for (u, v) in pairs {
            assert!(
                (u - v).abs() <= PRINT_PRECISION * u.abs().max(1.0),
                "{}: {u} vs {v}",
                x.name
            );
        }
    }
    assert_eq!((a.num_frames, a.frame_time), (b.num_frames, b.frame_time));
    assert_eq!(a.motion.len(), b.motion.len());
    for (k, (u, v)) in a.motion.iter().zip(&b.motion).enumerate() {
        assert!(
            (u - v).abs() <= PRINT_PRECISION * u.abs().max(1.0),
            "value {k}: {u} vs {v}"
        );
    }
}

/// Reads `path`, writes it to a temp dir, reads it back, and checks both directions.
fn file_round_trip(original: &Bvh) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("again.bvh");
    bvh::write(&out, original).unwrap();
    let again = bvh::read(&out).unwrap();
    assert_same_up_to_print_precision(original, &again);
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        bvh::to_string(&again),
        text,
        "writing what was read back changes the text"
    );
}

#[test]
fn sample_round_trips_through_a_file() {
    let b = bvh::parse(common::SAMPLE).unwrap();
    file_round_trip(&b);
}

#[test]
fn mixamo_reference_reads_and_round_trips() {
    let Some(path) = common::mixamo_reference() else {
        return;
    };
    let b = bvh::read(&path).unwrap();
    assert_eq!(b.joints.len(), 67);
    assert!(b.joints.iter().all(|j| j.name.starts_with("mixamorig:")));
    assert_eq!(b.joints[0].name, "mixamorig:Hips");
    assert_eq!(b.joints[0].channels.len(), 6);
    assert!(b.joints[1..].iter().all(|j| j.channels.len() == 3));
    assert_eq!(b.num_channels(), 6 + 66 * 3);
    assert_eq!(b.num_frames, 1);
    assert!((b.fps() - 60.0).abs() < 1e-3, "fps {}", b.fps());
    for name in [
        "mixamorig:LeftHand",
        "mixamorig:RightToe_End",
        "mixamorig:HeadTop_End",
    ] {
        assert!(b.joint_index(name).is_some(), "{name}");
    }
    b.validate().unwrap();
    file_round_trip(&b);
}

/// Random skeletons in depth-first order with random channel subsets and orders.
fn arb_bvh() -> impl Strategy<Value = Bvh> {
    let joint = (
        any::<prop::sample::Index>(),
        prop::sample::subsequence(Channel::ALL.to_vec(), 0..=6).prop_shuffle(),
        prop::array::uniform3(-200.0f64..200.0),
        prop::option::of(prop::array::uniform3(-50.0f64..50.0)),
        any::<bool>(),
    );
    (
        prop::collection::vec(joint, 1..10),
        0usize..5,
        1e-3f64..1.0,
        any::<u64>(),
    )
        .prop_map(|(specs, num_frames, frame_time, seed)| {
            let mut joints: Vec<BvhJoint> = Vec::new();
            let mut chain: Vec<usize> = Vec::new(); // root..previous joint
            for (i, (pick, channels, offset, end_site, prefixed)) in specs.into_iter().enumerate() {
                let parent = if i == 0 {
                    None
                } else {
                    let keep = pick.index(chain.len()) + 1;
                    chain.truncate(keep);
                    chain.last().copied()
                };
                chain.push(i);
                let name = if prefixed {
                    format!("mixamorig:J{i}")
                } else {
                    format!("J{i}")
                };
                joints.push(BvhJoint {
                    name,
                    parent,
                    offset,
                    channels,
                    end_site,
                });
            }
            let width: usize = joints.iter().map(|j| j.channels.len()).sum();
            // A cheap deterministic value stream: magnitudes up to 1e3, some tiny, some exact.
            let mut state = seed | 1;
            let motion = (0..num_frames * width)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    let unit = (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                    match state % 4 {
                        0 => unit * 1e3,
                        1 => unit * 1e-4,
                        2 => (unit * 180.0).round(),
                        _ => unit * 360.0,
                    }
                })
                .collect();
            Bvh {
                joints,
                frame_time,
                num_frames,
                motion,
            }
        })
}

proptest! {
    #[test]
    fn random_skeletons_round_trip(b in arb_bvh()) {
        b.validate().unwrap();
        let text = bvh::to_string(&b);
        let again = bvh::parse(&text).unwrap();
        assert_same_up_to_print_precision(&b, &again);
        prop_assert_eq!(bvh::to_string(&again), text);
    }
}
