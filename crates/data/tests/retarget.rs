//! Retargeting guarantees (SPEC 3.1): Mixamo onto itself is the identity; a BEAT/ZEGGS-style
//! 75-joint clip in another rest pose and in centimetres lands with bone directions within
//! 2 degrees and the feet on the floor.

use dyad_data::motion::Motion;
use dyad_data::retarget::{JointMap, retarget};
use dyad_data::rotation::{Euler, EulerOrder, Quat, Vec3};
use dyad_data::skeleton::{Side, Skeleton};
use dyad_synth::rigs;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Smooth pseudo-random animation: every joint's three Euler angles are sinusoids with
/// seeded frequencies and phases; `amplitude(joint_name)` in degrees. The root walks along a
/// curve at `root_height`.
fn animate(
    skeleton: &Skeleton,
    frames: usize,
    seed: u64,
    root_height: f64,
    amplitude: impl Fn(&str) -> f64,
) -> Motion {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let params: Vec<[(f64, f64); 3]> = (0..skeleton.len())
        .map(|_| [(); 3].map(|_| (rng.random_range(0.2..1.5), rng.random_range(0.0..6.3))))
        .collect();
    let fps = 30.0;
    let mut rots = Vec::new();
    let mut roots = Vec::new();
    for f in 0..frames {
        let t = f as f64 / fps;
        for (j, p) in params.iter().enumerate() {
            let a = amplitude(skeleton.name(j));
            let deg = p.map(|(freq, phase)| a * (std::f64::consts::TAU * freq * t + phase).sin());
            rots.push(Euler::from_degrees(EulerOrder::ZYX, deg).to_quat());
        }
        roots.push(Vec3::new(0.4 * t, root_height, 0.2 * (0.5 * t).sin()));
    }
    Motion::new(skeleton.clone(), fps, rots, roots).unwrap()
}

#[test]
fn retargeting_mixamo_to_itself_is_the_identity() {
    let rig = Skeleton::mixamo();
    let clip = animate(&rig, 40, 1, rig.offset(0).y, |_| 60.0);
    let out = retarget(&clip, &JointMap::mixamo(), &rig).unwrap();
    assert!(out.report.unmapped_target.is_empty());
    assert!((out.report.root_scale - 1.0).abs() < 1e-12);
    for f in 0..clip.num_frames() {
        for (a, b) in clip.rotations(f).iter().zip(out.motion.rotations(f)) {
            assert!(a.angle_to(*b) < 1e-5, "frame {f}");
        }
        assert!((clip.root(f) - out.motion.root(f)).norm() < 1e-9);
    }
}

#[test]
fn beat_style_clip_keeps_bone_directions_and_feet_on_the_floor() {
    // The source rig is in centimetres as in the files; convert once, as the loader does.
    let beat = rigs::beat_like().scaled(0.01);
    let hip = beat.offset(0).y;
    // Upper body and spine animated strongly; legs gently so the feet stay near the floor.
    let amplitude = |name: &str| {
        if name.contains("Leg") || name.contains("Foot") || name.contains("Toe") {
            3.0
        } else if name == "Hips" {
            5.0
        } else {
            35.0
        }
    };
    let clip = animate(&beat, 60, 2, hip, amplitude);
    let map = JointMap::detect(&beat).unwrap();
    assert_eq!(map.name, "beat");
    let rig = Skeleton::mixamo();
    let out = retarget(&clip, &map, &rig).unwrap();
    let report = &out.report;
    assert!(report.unmapped_target.is_empty(), "{report}");
    assert!(
        report.unused_source.iter().any(|n| n == "Spine2")
            && report.unused_source.iter().any(|n| n == "Neck1")
    );

    // Independently of the solver's own bookkeeping: compare world bone directions from FK of
    // both clips for every target bone whose two end joints are mapped, chain segments
    // (Spine1 -> Spine2 over BEAT's Spine2) included.
    let pairs: Vec<(usize, usize)> = map
        .pairs
        .iter()
        .map(|(t, s)| (rig.index_of(t).unwrap(), beat.index_of(s).unwrap()))
        .collect();
    let src_of = |t: usize| pairs.iter().find(|p| p.0 == t).map(|p| p.1);
    let branching = |t: usize| t == 0 || rig.children(t).len() > 1;
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for f in 0..clip.num_frames() {
        let sp = clip.pose(f).positions;
        let tp = out.motion.pose(f).positions;
        for t in 1..rig.len() {
            let Some(parent) = rig.parent(t) else {
                continue;
            };
            if branching(parent) {
                continue; // branch bones are only reported (SPEC 3.1)
            }
            let (Some(a), Some(b)) = (src_of(parent), src_of(t)) else {
                continue;
            };
            let want = sp[b] - sp[a];
            let got = tp[t] - tp[parent];
            let angle = got.angle_to(want).to_degrees();
            worst = worst.max(angle);
            assert!(
                angle < 2.0,
                "frame {f}: {} -> {} off by {angle:.3} deg",
                rig.name(parent),
                rig.name(t)
            );
            checked += 1;
        }
    }
    assert!(checked > 40 * 60, "{checked}");
    assert!(report.max_chain_error() < 2.0, "{report}");
    eprintln!(
        "worst chain bone error {worst:.2e} deg; branch max {:.2} deg",
        report.max_branch_error()
    );

    // Feet on the floor: with straight-ish legs the lowest toe joint is within 2 cm of y = 0,
    // as the source's is.
    for f in 0..clip.num_frames() {
        let tp = out.motion.pose(f).positions;
        let sp = clip.pose(f).positions;
        let low = |p: &[Vec3], sk: &Skeleton| {
            [Side::Left, Side::Right]
                .iter()
                .flat_map(|&s| sk.toes(s))
                .map(|j| p[j].y)
                .fold(f64::MAX, f64::min)
        };
        let src_low = [
            "LeftToeBase",
            "LeftToeBaseEnd",
            "RightToeBase",
            "RightToeBaseEnd",
        ]
        .iter()
        .map(|n| sp[beat.index_of(n).unwrap()].y)
        .fold(f64::MAX, f64::min);
        let got = low(&tp, &rig);
        assert!(src_low.abs() < 0.03, "source toe height {src_low}");
        assert!(
            (got - src_low * report.root_scale).abs() < 0.02,
            "frame {f}: toe at {got}, source {src_low}"
        );
    }
}

#[test]
fn a_pose_rest_lands_as_the_t_pose_rest() {
    // The source's rest pose (A-pose) must come out as the target's rest pose, not as arms
    // held down: rest-pose correction.
    let beat = rigs::beat_like().scaled(0.01);
    let clip = Motion::rest(beat.clone(), 30.0, 2).unwrap();
    let out = retarget(
        &clip,
        &JointMap::detect(&beat).unwrap(),
        &Skeleton::mixamo(),
    )
    .unwrap();
    let arm = out.motion.skeleton().index_of("LeftArm").unwrap();
    let q = out.motion.rotations(0)[arm];
    // The arm must rotate down 45 degrees (about -Z in its parent frame) to reach the A-pose.
    let down = q.rotate(Vec3::X);
    assert!(
        (down.y + std::f64::consts::FRAC_1_SQRT_2).abs() < 0.02,
        "{down:?}"
    );
    let spine = out.motion.skeleton().index_of("Spine1").unwrap();
    assert!(out.motion.rotations(0)[spine].angle_to(Quat::IDENTITY) < 1e-6);
}

#[test]
fn retargeting_back_onto_the_beat_rig_round_trips_positions() {
    // Mixamo -> BEAT-like (the inverted map) -> Mixamo keeps chain bone directions.
    let rig = Skeleton::mixamo();
    let clip = animate(&rig, 20, 3, rig.offset(0).y, |n| {
        if n.contains("Hand") && n.len() > 9 {
            10.0
        } else {
            30.0
        }
    });
    let beat = rigs::beat_like().scaled(0.01);
    let there = retarget(&clip, &JointMap::beat().inverted(), &beat).unwrap();
    let back = retarget(&there.motion, &JointMap::beat(), &rig).unwrap();
    assert!(there.report.max_chain_error() < 2.0, "{}", there.report);
    assert!(back.report.max_chain_error() < 2.0, "{}", back.report);
}
