//! Every metric on hand-computed cases (SPEC 7): static poses, known speeds, beats placed on
//! and off the onsets, identical sets.

use dyad_data::fk::forward_kinematics_rest;
use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;
use dyad_eval::metrics::beat_align::{
    BeatAlignConfig, BeatAverage, audio_beats, beat_align, kinematic_beats,
};
use dyad_eval::metrics::diversity::{DiversityConfig, diversity};
use dyad_eval::metrics::dynamics::dynamics;
use dyad_eval::metrics::foot_sliding::{FOOT_JOINTS, foot_sliding};
use dyad_eval::metrics::interaction::{fdd, interaction_diversity};
use dyad_eval::metrics::pose::fpd;
use dyad_eval::{JointPositions, PersonSample};

const FPS: f64 = 30.0;

fn rest() -> (Skeleton, Vec<Vec3>) {
    let rig = Skeleton::mixamo();
    let p = forward_kinematics_rest(&rig).positions;
    (rig, p)
}

/// `frames` frames of the rest pose moved by `offset(f)`.
fn moved(frames: usize, offset: impl Fn(usize) -> Vec3) -> JointPositions {
    let (rig, rest) = rest();
    let rows: Vec<Vec<Vec3>> = (0..frames)
        .map(|f| rest.iter().map(|p| *p + offset(f)).collect())
        .collect();
    JointPositions::from_frames(rig.len(), FPS, &rows)
}

/// A pose that sways its arms with a per-frame pattern (so sets have a non-trivial spread).
fn swaying(frames: usize, phase: f64) -> JointPositions {
    let (rig, rest) = rest();
    let hands = rig.hands();
    let rows: Vec<Vec<Vec3>> = (0..frames)
        .map(|f| {
            let t = f as f64 / FPS;
            rest.iter()
                .enumerate()
                .map(|(j, p)| {
                    let amp = if hands.contains(&j) { 0.2 } else { 0.02 };
                    *p + Vec3::new(
                        amp * (2.1 * t + phase + j as f64).sin(),
                        amp * (1.3 * t + 0.5 * j as f64).cos(),
                        0.0,
                    )
                })
                .collect()
        })
        .collect();
    JointPositions::from_frames(rig.len(), FPS, &rows)
}

#[test]
fn a_static_pose_has_no_foot_sliding_and_no_dynamics() {
    let (rig, _) = rest();
    // Feet on the floor: put the lowest foot joint at y = 0.
    let rest_pos = rest().1;
    let lowest = FOOT_JOINTS
        .iter()
        .map(|n| rest_pos[rig.index_of(n).unwrap()].y)
        .fold(f64::INFINITY, f64::min);
    let still = moved(90, |_| Vec3::new(0.4, -lowest, -1.0));
    assert_eq!(foot_sliding(&rig, &[&still]).unwrap(), 0.0);
    assert_eq!(dynamics(&rig, &[&still]).unwrap(), 0.0);
}

#[test]
fn feet_that_never_touch_the_floor_leave_foot_sliding_unmeasured_not_zero() {
    let (rig, _) = rest();
    // The rest pose lifted 1 m: no foot joint is below 3 cm in any frame.
    let floating = moved(30, |_| Vec3::new(0.0, 1.0, 0.0));
    let err = foot_sliding(&rig, &[&floating]).unwrap_err().to_string();
    assert!(
        err.starts_with("Foot.Slid: needs at least 1 foot-joint frames in contact"),
        "{err}"
    );
}

#[test]
fn a_known_sliding_speed_is_measured_and_lifted_feet_are_ignored() {
    let (rig, rest) = rest();
    let feet: Vec<usize> = FOOT_JOINTS
        .iter()
        .map(|n| rig.index_of(n).unwrap())
        .collect();
    // Frames 0..=20: every foot joint on the floor (y = 0.01), sliding 0.012 m/frame along
    // x and z (0.012 * sqrt(2) in the plane). Frames 21..40: feet lifted to 0.2 m and moving
    // 0.5 m/frame, which must not count.
    let slide = 0.012;
    let rows: Vec<Vec<Vec3>> = (0..40)
        .map(|f| {
            let mut p = rest.clone();
            for &j in &feet {
                p[j] = if f <= 20 {
                    Vec3::new(slide * f as f64, 0.01, slide * f as f64)
                } else {
                    Vec3::new(0.5 * f as f64, 0.2, 0.0)
                };
            }
            p
        })
        .collect();
    let clip = JointPositions::from_frames(rig.len(), FPS, &rows);
    let got = foot_sliding(&rig, &[&clip]).unwrap();
    let want = slide * 2f64.sqrt();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
}

#[test]
fn dynamics_is_path_length_per_10_seconds() {
    let (rig, _) = rest();
    // 0.8 m/s along a diagonal: 8 m per 10 s; vertical bobbing does not count.
    let v = 0.8 / FPS / 2f64.sqrt();
    let walk = moved(91, |f| {
        Vec3::new(v * f as f64, 0.05 * (f as f64).sin(), v * f as f64)
    });
    let got = dynamics(&rig, &[&walk]).unwrap();
    assert!((got - 8.0).abs() < 1e-9, "{got}");
    // The mean over persons: one still, one walking.
    let still = moved(91, |_| Vec3::ZERO);
    let got = dynamics(&rig, &[&walk, &still]).unwrap();
    assert!((got - 4.0).abs() < 1e-9, "{got}");
}

/// A person whose whole body oscillates along x with period 60 frames: every joint's speed
/// is `|sin(2 pi f / 60)|`-shaped with strict minima exactly at frames 30, 60, 90, ...
fn oscillating(frames: usize) -> JointPositions {
    moved(frames, |f| {
        Vec3::new(
            0.1 * (2.0 * std::f64::consts::PI * f as f64 / 60.0).cos(),
            0.0,
            0.0,
        )
    })
}

#[test]
fn speed_minima_on_the_onsets_give_ba_one_and_a_0_3_s_offset_gives_exp_minus_half() {
    let (rig, _) = rest();
    let clip = oscillating(301);
    let on: Vec<usize> = (1..10).map(|k| 30 * k).collect(); // 30 .. 270
    let person = PersonSample {
        positions: clip.clone(),
        audio_beats: on.clone(),
        voice: vec![],
    };
    let cfg = BeatAlignConfig::default();
    let ba = beat_align(&rig, &[&person], &cfg).unwrap();
    assert!((ba - 1.0).abs() < 1e-12, "{ba}");

    // Onsets 9 frames = 0.3 s after each minimum (21 frames before the next one).
    let off = PersonSample {
        positions: clip,
        audio_beats: on.iter().map(|f| f + 9).collect(),
        voice: vec![],
    };
    let ba = beat_align(&rig, &[&off], &cfg).unwrap();
    assert!((ba - (-0.5f64).exp()).abs() < 1e-12, "{ba}");
    // Both persons together: the mean.
    let ba = beat_align(&rig, &[&person, &off], &cfg).unwrap();
    assert!((ba - (1.0 + (-0.5f64).exp()) / 2.0).abs() < 1e-12, "{ba}");
}

#[test]
fn the_aist_variant_averages_over_kinematic_beats() {
    let (rig, _) = rest();
    // Kinematic beats at 30..270 (9 of them); audio beats only at 30 and 60: beats 30 and 60
    // score 1, beat 90 is 1 s from 60 (exp(-1/(2*0.09))), the rest are further.
    let person = PersonSample {
        positions: oscillating(301),
        audio_beats: vec![30, 60],
        voice: vec![],
    };
    let cfg = BeatAlignConfig {
        average: BeatAverage::KinematicBeats,
        ..BeatAlignConfig::default()
    };
    let want: f64 = (1..10)
        .map(|k| {
            let d = ((30 * k) as f64 - 60.0).max(0.0) / FPS;
            (-d * d / (2.0 * 0.09)).exp()
        })
        .sum::<f64>()
        / 9.0;
    let got = beat_align(&rig, &[&person], &cfg).unwrap();
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
}

#[test]
fn a_static_pose_has_no_kinematic_beats_and_no_beat_alignment() {
    let (rig, _) = rest();
    let still = PersonSample {
        positions: moved(120, |_| Vec3::ZERO),
        audio_beats: vec![30, 60, 90],
        voice: vec![],
    };
    assert_eq!(
        beat_align(&rig, &[&still], &BeatAlignConfig::default()).unwrap(),
        0.0
    );
    // No audio beats at all: no value, and the error says why.
    let silent = PersonSample {
        audio_beats: vec![],
        ..still
    };
    let err = beat_align(&rig, &[&silent], &BeatAlignConfig::default()).unwrap_err();
    assert!(err.to_string().contains("audio beats"), "{err}");
}

#[test]
fn clicks_become_audio_beats_on_their_frames() {
    // A click every 0.5 s in silence at 16 kHz. librosa's onset_detect at its default hop
    // (512 samples, 32 ms) with its default wait of 0 hops marks each click on one or two
    // consecutive hops, 0 to 2 motion frames after the click (the envelope peaks one or two
    // hops after the energy rises); both land within 2 frames of it.
    let sr = 16_000u32;
    let mut samples = vec![0.0f32; sr as usize * 4];
    let clicks: Vec<usize> = (1..8).map(|k| k * 15).collect(); // frames 15, 30, .. 105
    for &f in &clicks {
        let start = f * sr as usize / 30;
        for (i, s) in samples[start..start + 160].iter_mut().enumerate() {
            *s = 0.8 * (i as f32 * 0.9).sin();
        }
    }
    let beats = audio_beats(&samples, sr, 30, 120).unwrap();
    for &c in &clicks {
        let near = beats.iter().filter(|&&b| (c..=c + 2).contains(&b)).count();
        assert!((1..=2).contains(&near), "click at {c}: {beats:?}");
    }
    for &b in &beats {
        assert!(
            clicks.iter().any(|&c| (c..=c + 2).contains(&b)),
            "{b}: {beats:?}"
        );
    }
    assert!(
        beats.windows(2).all(|w| w[0] < w[1]),
        "ascending, no duplicates"
    );
    // Frames past the motion are dropped: only the clicks at 15, 30 and 45 remain.
    let first = audio_beats(&samples, sr, 30, 50).unwrap();
    assert_eq!(
        first,
        beats
            .iter()
            .copied()
            .filter(|&b| b < 50)
            .collect::<Vec<_>>()
    );
    assert!(first.iter().all(|&b| b <= 47) && first.len() >= 3);
}

#[test]
fn kinematic_beats_of_the_oscillation_are_its_speed_minima() {
    let clip = oscillating(121);
    let (rig, _) = rest();
    let head = rig.index_of("Head").unwrap();
    let speed = dyad_eval::metrics::beat_align::joint_speed(&clip, head);
    assert_eq!(kinematic_beats(&speed, 7), vec![30, 60, 90]);
}

#[test]
fn fpd_is_zero_for_identical_sets_and_ignores_where_the_root_is() {
    let (rig, _) = rest();
    let a = swaying(90, 0.0);
    let b = swaying(90, 1.0);
    let fd = fpd(&rig, &[&a, &b], &[&a, &b]).unwrap();
    assert!(fd.abs() < 1e-9, "{fd}");
    // The same poses 3 m away: root-relative features are unchanged.
    let shift = |c: &JointPositions| {
        let rows: Vec<Vec<Vec3>> = (0..c.frames())
            .map(|f| {
                c.frame(f)
                    .iter()
                    .map(|p| *p + Vec3::new(3.0, 0.0, -2.0))
                    .collect()
            })
            .collect();
        JointPositions::from_frames(c.joints(), FPS, &rows)
    };
    let fd = fpd(&rig, &[&shift(&a), &shift(&b)], &[&a, &b]).unwrap();
    assert!(fd.abs() < 1e-9, "{fd}");
    // A different motion is further away.
    let still = moved(90, |_| Vec3::ZERO);
    let wiggle = moved(90, |f| Vec3::new(0.0, 0.0, 0.01 * (f % 2) as f64));
    assert!(fpd(&rig, &[&still, &wiggle], &[&a, &b]).unwrap() > 1e-3);
}

#[test]
fn fdd_is_zero_for_identical_pairs_and_grows_with_the_distance_between_persons() {
    let (rig, _) = rest();
    let a = swaying(90, 0.0);
    let near = moved(90, |f| Vec3::new(1.0 + 0.01 * (f as f64).sin(), 0.0, 1.0));
    let far = moved(90, |f| Vec3::new(4.0 + 0.01 * (f as f64).sin(), 0.0, 1.0));
    // Standardised features have unit variance per dimension (a trace of ~100 per set), so
    // round-off of the 100-d eigendecompositions leaves ~1e-5.
    let fd = fdd(&rig, &[(&a, &near)], &[(&a, &near)]).unwrap();
    assert!(fd.abs() < 1e-4, "{fd}");
    let fd_far = fdd(&rig, &[(&a, &far)], &[(&a, &near)]).unwrap();
    assert!(fd_far > 100.0, "{fd_far}");
}

#[test]
fn diversity_of_identical_windows_is_zero_and_of_two_known_windows_their_l1() {
    let (rig, _) = rest();
    let still = moved(120, |_| Vec3::ZERO);
    let cfg = DiversityConfig::default();
    assert_eq!(diversity(&rig, &[&still], &cfg).unwrap(), 0.0);
    // Two 60-frame clips that differ only in the left hand's root-relative x by 0.1 m in
    // every frame: L1 = 60 * 0.1 = 6.
    let rest_pos = rest().1;
    let hand = rig.index_of("LeftHand").unwrap();
    let rows: Vec<Vec<Vec3>> = (0..60)
        .map(|_| {
            let mut p = rest_pos.clone();
            p[hand].x += 0.1;
            p
        })
        .collect();
    let other = JointPositions::from_frames(rig.len(), FPS, &rows);
    let one = still.slice(0, 60);
    let d = diversity(&rig, &[&one, &other], &cfg).unwrap();
    assert!((d - 6.0).abs() < 1e-9, "{d}");
    // Interaction Div of identical pairs is 0, and positive once the partner moves.
    let pair = (&one, &other);
    assert_eq!(
        interaction_diversity(&rig, &[pair, pair], &cfg).unwrap(),
        0.0
    );
    let away = moved(60, |_| Vec3::new(2.0, 0.0, 0.0));
    assert!(interaction_diversity(&rig, &[pair, (&one, &away)], &cfg).unwrap() > 10.0);
}

#[test]
fn sampled_diversity_is_reproducible_and_seed_dependent() {
    let (rig, _) = rest();
    let clips: Vec<JointPositions> = (0..8).map(|k| swaying(120, k as f64)).collect();
    let refs: Vec<&JointPositions> = clips.iter().collect();
    let cfg = DiversityConfig {
        max_pairs: 20, // 16 windows -> 120 pairs: sampled
        ..DiversityConfig::default()
    };
    let a = diversity(&rig, &refs, &cfg).unwrap();
    assert_eq!(a, diversity(&rig, &refs, &cfg).unwrap());
    let b = diversity(
        &rig,
        &refs,
        &DiversityConfig {
            seed: 7,
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_ne!(a, b);
}
