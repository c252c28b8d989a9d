use super::super::clip::{PersonTrack, Split};
use super::*;
use crate::layout::encode_motion_frame;
use crate::rotation::{Quat, Vec3};

/// A person walking along +X from `x0` at `speed` m/frame, facing +Z.
fn person(frames: usize, x0: f64, z: f64, speed: f64, tag: f32) -> PersonTrack {
    let mut motion = vec![0.0; frames * MOTION_DIM];
    let mut trajectory = Vec::new();
    for t in 0..frames {
        let x = x0 + speed * t as f64;
        encode_motion_frame(
            &vec![Quat::IDENTITY; 65],
            Vec3::new(x, 1.0, z),
            [1.0, 0.0],
            &mut motion[t * MOTION_DIM..(t + 1) * MOTION_DIM],
        );
        trajectory.extend(super::super::trajectory::trajectory_row(x, z, 0.0));
    }
    PersonTrack {
        motion,
        speech: vec![tag; frames * SPEECH_DIM],
        trajectory,
    }
}

fn clips() -> Arc<Vec<ClipData>> {
    Arc::new(vec![
        ClipData {
            name: "pair".into(),
            split: Split::Train,
            persons: vec![
                person(100, 0.0, 0.0, 0.01, 1.0),
                person(100, 3.0, 1.0, 0.0, 2.0),
            ],
        },
        ClipData {
            name: "solo".into(),
            split: Split::Train,
            persons: vec![person(60, 5.0, 5.0, 0.0, 3.0)],
        },
        ClipData {
            name: "short".into(),
            split: Split::Train,
            persons: vec![person(30, 0.0, 0.0, 0.0, 4.0)],
        },
    ])
}

#[test]
fn index_covers_every_full_window_with_the_stride() {
    let ds = WindowDataset::new(
        clips(),
        WindowConfig {
            stride: 10,
            ..Default::default()
        },
        0,
        7,
    );
    // 100 frames: starts 0..=45 step 10 -> 5; 60 frames: 0..=5 -> 1; 30 frames: none.
    assert_eq!(ds.len(), 6);
    assert!(ds.windows().iter().all(|w| w.clip < 2));
    assert!(ds.get(6).is_none());
}

#[test]
fn items_have_the_model_shapes_and_normalised_roots() {
    let cfg = WindowConfig {
        yaw_augmentation: true,
        ..Default::default()
    };
    let ds = WindowDataset::new(clips(), cfg, 3, 7);
    for i in 0..ds.len() {
        let it = ds.get(i).unwrap();
        assert_eq!(it.future.len(), 45 * MOTION_DIM);
        assert_eq!(it.past.len(), 10 * MOTION_DIM);
        assert_eq!(it.partner_past.len(), 10 * MOTION_DIM);
        assert_eq!(it.partner_future.len(), 45 * MOTION_DIM);
        assert_eq!(it.speech.len(), 45 * SPEECH_DIM);
        assert_eq!(it.partner_speech.len(), 45 * SPEECH_DIM);
        assert_eq!(it.trajectory.len(), 45 * TRAJ_DIM);
        assert_eq!(it.pair_trajectory_past.len(), 10 * 2 * TRAJ_DIM);
        assert_eq!(it.pair_trajectory_future.len(), 45 * 2 * TRAJ_DIM);
        assert_eq!(it.contacts.len(), 45 * 2);
        assert_eq!(it.source, 3);
        assert!((0.0..=10.0).contains(&it.activity));
        // One of the two persons' last past root is at the origin.
        let last = |rows: &[f32]| {
            (
                rows[9 * MOTION_DIM + ROOT.start],
                rows[9 * MOTION_DIM + ROOT.start + 2],
            )
        };
        let (a, b) = (last(&it.past), last(&it.partner_past));
        assert!(
            a.0.hypot(a.1) < 1e-5 || b.0.hypot(b.1) < 1e-5,
            "{a:?} {b:?}"
        );
        if it.has_partner {
            // The pair's distance is the clip's, whatever the normalisation and yaw.
            let d = (a.0 - b.0).hypot(a.1 - b.1);
            let clip = &ds.clips()[it.clip];
            let (pa, pb) = (
                clip.persons[0].motion_row(it.start + 9),
                clip.persons[1].motion_row(it.start + 9),
            );
            let want =
                (pa[ROOT.start] - pb[ROOT.start]).hypot(pa[ROOT.start + 2] - pb[ROOT.start + 2]);
            assert!((d - want).abs() < 1e-4);
        } else {
            assert_eq!(
                it.past, it.partner_past,
                "single-person clips use the speaker as partner"
            );
            assert_eq!(it.speech, it.partner_speech);
        }
    }
}

#[test]
fn items_are_deterministic_per_epoch_and_vary_across_epochs() {
    let ds = WindowDataset::new(clips(), WindowConfig::default(), 0, 7);
    let a = ds.get_in_epoch(1, 0).unwrap();
    assert_eq!(a, ds.get_in_epoch(1, 0).unwrap());
    let differs = (1..20).any(|e| ds.get_in_epoch(1, e).unwrap() != a);
    assert!(differs);
    let other_seed = WindowDataset::new(clips(), WindowConfig::default(), 0, 8);
    assert!(
        (0..5).any(|e| other_seed.get_in_epoch(1, e).unwrap() != ds.get_in_epoch(1, e).unwrap())
    );
}

#[test]
fn self_is_drawn_from_both_persons_and_the_primary_alternates() {
    let ds = WindowDataset::new(
        clips(),
        WindowConfig {
            yaw_augmentation: false,
            ..Default::default()
        },
        0,
        1,
    );
    let (mut selves, mut primaries_other) = (std::collections::HashSet::new(), 0);
    for e in 0..64 {
        let it = ds.get_in_epoch(0, e).unwrap();
        selves.insert(it.speech[0] as i32);
        let last = &it.past[9 * MOTION_DIM + ROOT.start..];
        if last[0].hypot(last[2]) > 1e-3 {
            primaries_other += 1;
        }
    }
    assert_eq!(selves.len(), 2);
    assert!((16..48).contains(&primaries_other), "{primaries_other}");
    let fixed = WindowDataset::new(
        clips(),
        WindowConfig {
            normalisation: NormalisationMode::SelfPrimary,
            ..Default::default()
        },
        0,
        1,
    );
    for e in 0..16 {
        let it = fixed.get_in_epoch(0, e).unwrap();
        let last = &it.past[9 * MOTION_DIM + ROOT.start..];
        assert!(last[0].hypot(last[2]) < 1e-5);
    }
}

#[test]
fn activity_follows_walking_speed() {
    let cfg = WindowConfig {
        yaw_augmentation: false,
        normalisation: NormalisationMode::SelfPrimary,
        ..Default::default()
    };
    let ds = WindowDataset::new(clips(), cfg, 0, 1);
    let it = ds.get(0).unwrap();
    // One person walks 0.3 m/s, the other stands: mean 0.15 m/s -> 1.0.
    assert!((it.activity - 1.0).abs() < 0.05, "{}", it.activity);
}

#[test]
fn mixing_follows_the_weights_and_tags_sources() {
    let a = WindowDataset::new(clips(), WindowConfig::default(), 0, 1);
    let b = WindowDataset::new(clips(), WindowConfig::default(), 1, 2);
    let mixed = MixedDataset::new(vec![(a, 0.3), (b, 0.7)], 2000, 5);
    let ones = (0..2000)
        .filter(|&i| mixed.get(i).unwrap().source == 1)
        .count();
    assert!((1250..1550).contains(&ones), "{ones}");
    assert!(mixed.get(2000).is_none());
}

#[test]
fn the_rest_start_replaces_both_pasts_by_the_t_pose_and_keeps_everything_else() {
    let plain = WindowConfig {
        yaw_augmentation: false,
        ..Default::default()
    };
    let rest = WindowConfig {
        rest_start_probability: 1.0,
        ..plain.clone()
    };
    let (a, b) = (
        WindowDataset::new(clips(), plain, 0, 7),
        WindowDataset::new(clips(), rest, 0, 7),
    );
    let root_height = crate::skeleton::Skeleton::mixamo().offset(0).y as f32;
    for i in 0..a.len() {
        let (x, y) = (a.get(i).unwrap(), b.get(i).unwrap());
        // The target, the speech and the future trajectories are the plain item's.
        assert_eq!(x.future, y.future);
        assert_eq!(x.partner_future, y.partner_future);
        assert_eq!(x.speech, y.speech);
        assert_eq!(x.pair_trajectory_future, y.pair_trajectory_future);
        assert_eq!(x.normalisation, y.normalisation);
        // L_smo still continues from the real last past row, not from the T-pose.
        assert_eq!(y.continues_from, x.past[9 * MOTION_DIM..]);
        assert_eq!(x.continues_from, x.past[9 * MOTION_DIM..]);
        for (real, start) in [(&x.past, &y.past), (&x.partner_past, &y.partner_past)] {
            let rows: Vec<&[f32]> = start.chunks_exact(MOTION_DIM).collect();
            assert!(rows.iter().all(|r| r == &rows[0]), "the start stands still");
            let last = &real[9 * MOTION_DIM..];
            assert_eq!(rows[0][ROOT.start], last[ROOT.start]);
            assert_eq!(rows[0][ROOT.start + 1], root_height);
            assert_eq!(rows[0][ROOT.start + 2], last[ROOT.start + 2]);
            assert_eq!(&rows[0][MOTION_DIM - 2..], &[1.0, 1.0]);
        }
        let path: Vec<&[f32]> = y.pair_trajectory_past.chunks_exact(2 * TRAJ_DIM).collect();
        assert!(
            path.iter().all(|r| r == &path[0]),
            "the start's path stands still"
        );
        assert_eq!(
            path[0],
            &x.pair_trajectory_past[9 * 2 * TRAJ_DIM..],
            "held where the real path ends"
        );
    }
}

/// `clips()` turned by `yaw` about (1, -2) and moved: the same conversations in another
/// world frame.
fn turned_clips(yaw: f64) -> Arc<Vec<ClipData>> {
    let turn = Normalisation {
        origin_x: 1.0,
        origin_z: -2.0,
        yaw,
    };
    let moved = Normalisation {
        origin_x: -4.0,
        origin_z: 0.5,
        yaw: 0.0,
    };
    Arc::new(
        clips()
            .iter()
            .map(|c| {
                let mut c = c.clone();
                for p in &mut c.persons {
                    turn.apply_motion(&mut p.motion);
                    moved.invert_motion(&mut p.motion);
                    turn.apply_trajectory(&mut p.trajectory);
                    moved.invert_trajectory(&mut p.trajectory);
                }
                c
            })
            .collect(),
    )
}

fn close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() < 1e-4, "{what}[{k}]: {x} vs {y}");
    }
}

#[test]
fn facing_forward_windows_do_not_depend_on_the_worlds_orientation() {
    // Issue 23: the runtime turns each window so that its person faces +Z; training windows
    // are cut the same way, so a conversation turned in the world gives the same items (with
    // the world's yaw kept, before issue 23, they differed by the turn).
    let cfg = WindowConfig::default();
    let (a, b) = (
        WindowDataset::new(clips(), cfg.clone(), 0, 7),
        WindowDataset::new(turned_clips(2.1), cfg, 0, 7),
    );
    for i in 0..a.len() {
        let (x, y) = (a.get(i).unwrap(), b.get(i).unwrap());
        close(&x.past, &y.past, "past");
        close(&x.future, &y.future, "future");
        close(&x.partner_past, &y.partner_past, "partner_past");
        close(&x.pair_trajectory_past, &y.pair_trajectory_past, "path");
        close(
            &x.pair_trajectory_future,
            &y.pair_trajectory_future,
            "future path",
        );
        close(&x.pair_anchor, &y.pair_anchor, "anchor");
        // The primary faces +Z where its past ends.
        let primary_past = if x.past[9 * MOTION_DIM + ROOT.start].abs() < 1e-5 {
            &x.pair_trajectory_past[9 * 2 * TRAJ_DIM..9 * 2 * TRAJ_DIM + TRAJ_DIM]
        } else {
            &x.pair_trajectory_past[9 * 2 * TRAJ_DIM + TRAJ_DIM..]
        };
        assert!(
            row_yaw(primary_past).abs() < 1e-5,
            "{}",
            row_yaw(primary_past)
        );
    }
}

#[test]
fn every_window_of_a_clip_carries_the_clips_activity_and_start() {
    // Person 0 walks 0.3 m/s for the first 40 frames of 100 and then stands; person 1 stands.
    // The clip's level is 10 * (0.3 * 39 / 99 / 2) / 1.5 = 0.394 whichever part of the clip a
    // window covers (before issue 23: each window's own future speed, 0 for the late windows).
    let mut walker = person(100, 0.0, 0.0, 0.01, 1.0);
    let stand = person(100, 3.0, 1.0, 0.0, 2.0);
    for t in 40..100 {
        let row = walker.motion_row(39).to_vec();
        walker.motion[t * MOTION_DIM..(t + 1) * MOTION_DIM].copy_from_slice(&row);
        let path = walker.trajectory_row(39).to_vec();
        walker.trajectory[t * TRAJ_DIM..(t + 1) * TRAJ_DIM].copy_from_slice(&path);
    }
    let clip = ClipData {
        name: "pair".into(),
        split: Split::Train,
        persons: vec![walker, stand],
    };
    let ds = WindowDataset::new(Arc::new(vec![clip]), WindowConfig::default(), 0, 3);
    let want = 10.0 * (0.3 * 39.0 / 99.0 / 2.0) / 1.5;
    assert!(
        (ds.clip_activity()[0] - want).abs() < 1e-4,
        "{:?}",
        ds.clip_activity()
    );
    for i in 0..ds.len() {
        let it = ds.get(i).unwrap();
        assert_eq!(it.activity, ds.clip_activity()[0], "window {i}");
        // The anchor is the clip's first frame of each person, in the window frame.
        let mut start = [
            ds.clips()[0].persons[0].trajectory_row(0).to_vec(),
            ds.clips()[0].persons[1].trajectory_row(0).to_vec(),
        ];
        let me = usize::from(it.speech[0] != 1.0);
        for row in &mut start {
            it.normalisation.apply_trajectory(row);
        }
        close(&it.pair_anchor[..TRAJ_DIM], &start[me], "own anchor");
        close(
            &it.pair_anchor[TRAJ_DIM..],
            &start[1 - me],
            "partner anchor",
        );
    }
}
