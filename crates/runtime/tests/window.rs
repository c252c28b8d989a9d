//! One runtime window's promises on random tiny models (issue 23): a window turned about the
//! world origin turns its output with it (no world-fixed part, for any weights), the
//! self-predicted path of the trajectory blending is the previous window's unplayed frames,
//! the trajectory model reads where the conversation started, and the default activity is the
//! training data's median.

mod common;

use common::{frames, made_up_stats, one_thread, tiny_runtime, tiny_runtime_with, voice};
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::audio::streaming::StreamingExtractor;
use dyad_data::audio::tokens::TokenSource;
use dyad_data::dataset::trajectory::trajectory_row;
use dyad_data::layout::{ROOT, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use dyad_model::MotionDenoiserConfig;
use dyad_runtime::hfte::hfte;
use dyad_runtime::rows::{Placement, rest_row, root_path};
use dyad_runtime::{GenerationOptions, Runtime, Start, TrajectorySource, Voice, rotation_probe};

/// The first `frames` speech rows of a voice (16 kHz), flattened.
fn speech(voice: &Voice, frames: usize) -> Vec<f32> {
    let mut ex =
        StreamingExtractor::new(16_000, &FeatureConfig::default(), TokenSource::None).unwrap();
    ex.push(&voice.pcm.samples).unwrap();
    ex.finish();
    let rows: Vec<f32> = std::iter::from_fn(|| ex.pop())
        .flat_map(|r| r.speech_row())
        .collect();
    rows[..frames * SPEECH_DIM].to_vec()
}

/// Start frames of a person away from the origin: 12 frames stepping along its facing.
fn start_frames(rig: &Skeleton, at: Placement) -> Vec<Vec<f32>> {
    (0..12)
        .map(|k| {
            let step = 0.02 * k as f64;
            rest_row(
                rig,
                Placement {
                    x: at.x + step * at.yaw.sin(),
                    z: at.z + step * at.yaw.cos(),
                    ..at
                },
            )
        })
        .collect()
}

fn pair_start(rig: &Skeleton) -> [Vec<Vec<f32>>; 2] {
    [
        start_frames(
            rig,
            Placement {
                x: 0.4,
                z: 1.2,
                yaw: 0.5,
            },
        ),
        start_frames(
            rig,
            Placement {
                x: 1.9,
                z: 0.6,
                yaw: -2.1,
            },
        ),
    ]
}

#[test]
fn a_window_turned_about_the_origin_turns_its_output_with_it() {
    // The rotation probe (dyad_runtime::probe) on random weights: a random model's outputs are
    // full of biases that do not follow its inputs. Before issue 23 each window kept the
    // world's yaw, so they were world displacements of centimetres to metres per window, the
    // same in every window (the drift in tandem); turned to its person's facing, the window
    // has none, whatever the weights and the trajectory source.
    let runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let start = pair_start(&rig);
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    for trajectory in [
        TrajectorySource::Model {
            activity: Some(3.0),
            target: [None, Some((1.0, 2.0))],
        },
        TrajectorySource::Target {
            target: [Some((-1.0, 0.5)), None],
            speed: 1.0,
        },
    ] {
        let options = GenerationOptions {
            seed: 4,
            trajectory,
            ..GenerationOptions::default()
        };
        let probe = one_thread(|| {
            rotation_probe(&runtime, &options, &start, [&rows[0], &rows[1]], 12).unwrap()
        });
        for person in 0..2 {
            assert!(
                probe.world_fixed_length(person) < 1e-4,
                "person {person}: a world-fixed part of {:?} m per window",
                probe.world_fixed[person]
            );
            assert!(probe.residual[person] < 1e-4, "{probe:?}");
            assert!(probe.facing_world_fixed_length(person) < 1e-4, "{probe:?}");
        }
        // The window does move its persons (the turning part), so the probe measured motion.
        let g = probe.turning[0];
        assert!(g[0].hypot(g[1]) > 1e-3, "{probe:?}");
    }
}

#[test]
fn the_self_predicted_path_is_the_last_windows_unplayed_frames() {
    // alpha = 0: the control path is HFTE(p_self) alone. Window 1's p_self is the root path
    // of the 30 frames window 0 generated but did not play (continuing the played ones),
    // then HFTE for the last 15 (before issue 23: HFTE of the played past, the 30 frames
    // dropped). The pair constraints are off: with them on, frames where the (smoothed)
    // paths come within `min_distance` are pushed apart, and whether the tiny model's
    // persons come that close depends on the matmul's rounding (bf16x3 on AMX, f32 without).
    let runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let place = Placement::facing_pair(1.5);
    let (a, b) = (
        voice(3.0, 16_000, 180.0, 0.0),
        voice(3.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 60), speech(&b, 60)];
    let window = |k: usize, person: usize| &rows[person][k * 15 * SPEECH_DIM..][..45 * SPEECH_DIM];
    let options = GenerationOptions {
        alpha: 0.0,
        start: Start::Rest(place),
        seed: 2,
        min_distance: 0.0,
        leash: 0.0,
        ..GenerationOptions::default()
    };
    one_thread(|| {
        let mut generator = runtime.generator(&options).unwrap();
        let played = generator.step([window(0, 0), window(0, 1)], 15).unwrap();
        let unplayed = generator.unplayed().clone();
        assert_eq!(unplayed[0].len(), 30);
        generator.step([window(1, 0), window(1, 1)], 15).unwrap();
        let control = generator.control().unwrap();
        for person in 0..2 {
            // The history: the T-pose start repeated P = 10 times, then the played frames.
            let history: Vec<Vec<f32>> = std::iter::repeat_n(rest_row(&rig, place[person]), 10)
                .chain(played[person].iter().cloned())
                .chain(unplayed[person].iter().cloned())
                .collect();
            let path = root_path(&rig, &history);
            // 30 frames of the unplayed path, then HFTE from its last P = 10 points.
            let mut want = path[25..].to_vec();
            want.extend(hfte(&path[45..], 15));
            for (k, (got, want)) in control[person].iter().zip(&want).enumerate() {
                for c in 0..TRAJ_DIM {
                    assert!(
                        (got[c] - want[c]).abs() < 1e-5,
                        "person {person} frame {k} column {c}: {} vs {}",
                        got[c],
                        want[c]
                    );
                }
            }
            assert_eq!(control[person].len(), 45);
        }
    });
}

#[test]
fn with_the_path_seam_the_control_path_starts_where_the_own_path_continues() {
    // The path seam (issue 24, `dyad_runtime::path_seam::path_seam`): the trajectory model's
    // sample is moved to start at p_self's first row, so P_blend starts there for any alpha;
    // off (0), it starts alpha times the sample's error away. Window 1's p_self starts at the
    // root path of window 0's first unplayed frame. Pair constraints off (see above).
    let runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let place = Placement::facing_pair(1.5);
    let (a, b) = (
        voice(3.0, 16_000, 180.0, 0.0),
        voice(3.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 60), speech(&b, 60)];
    let window = |k: usize, person: usize| &rows[person][k * 15 * SPEECH_DIM..][..45 * SPEECH_DIM];
    let start_gap = |seam: usize| {
        let options = GenerationOptions {
            alpha: 0.5,
            start: Start::Rest(place),
            seed: 2,
            min_distance: 0.0,
            leash: 0.0,
            path_seam: seam,
            ..GenerationOptions::default()
        };
        one_thread(|| {
            let mut generator = runtime.generator(&options).unwrap();
            let played = generator.step([window(0, 0), window(0, 1)], 15).unwrap();
            let unplayed = generator.unplayed().clone();
            generator.step([window(1, 0), window(1, 1)], 15).unwrap();
            let control = generator.control().unwrap();
            (0..2)
                .map(|person| {
                    let history: Vec<Vec<f32>> =
                        std::iter::repeat_n(rest_row(&rig, place[person]), 10)
                            .chain(played[person].iter().cloned())
                            .chain(unplayed[person].iter().cloned())
                            .collect();
                    let own = root_path(&rig, &history)[25];
                    let first = control[person][0];
                    f64::from(first[0] - own[0]).hypot(f64::from(first[1] - own[1]))
                })
                .fold(0.0f64, f64::max)
        })
    };
    assert_eq!(GenerationOptions::default().path_seam, 45, "on by default");
    let (on, off) = (start_gap(45), start_gap(0));
    assert!(
        on < 1e-5,
        "with the seam the control path starts on the own path: {on}"
    );
    assert!(
        off > 1e-3,
        "without it, alpha x the sample's error away: {off}"
    );
}

#[test]
fn alpha_one_is_the_input_path_alone() {
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 60), speech(&b, 60)];
    let paths: [Vec<[f32; TRAJ_DIM]>; 2] = std::array::from_fn(|p| {
        (0..60)
            .map(|k| trajectory_row(0.01 * k as f64 - 0.75 + 1.5 * p as f64, 0.3, 1.0))
            .collect()
    });
    let options = GenerationOptions {
        alpha: 1.0,
        trajectory: TrajectorySource::Given(paths.clone()),
        ..GenerationOptions::default()
    };
    one_thread(|| {
        let mut generator = runtime.generator(&options).unwrap();
        for k in 0..2 {
            let w = |p: usize| &rows[p][k * 15 * SPEECH_DIM..][..45 * SPEECH_DIM];
            generator.step([w(0), w(1)], 15).unwrap();
            let control = generator.control().unwrap();
            for p in 0..2 {
                assert_eq!(control[p][..], paths[p][k * 15..k * 15 + 45], "window {k}");
            }
        }
    });
}

#[test]
fn the_trajectory_model_reads_where_the_conversation_started() {
    // Two starts that differ only in their first frame (30 frames, so the last P frames' paths
    // are the same: the causal smoothing reads 15 back): the anchor differs, and so does the
    // first window (before issue 23 nothing read the start).
    let runtime: Runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let place = Placement::facing_pair(1.5);
    let start = |first_x: f64| -> [Vec<Vec<f32>>; 2] {
        std::array::from_fn(|p| {
            let mut rows = vec![rest_row(&rig, place[p]); 30];
            rows[0][ROOT.start] = first_x as f32 + place[p].x as f32;
            rows
        })
    };
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    let run = |first_x: f64| {
        let options = GenerationOptions {
            start: Start::Frames(start(first_x)),
            blend_frames: 0,
            ..GenerationOptions::default()
        };
        one_thread(|| {
            let mut g = runtime.generator(&options).unwrap();
            let anchor = g.anchor()[0];
            (g.step([&rows[0], &rows[1]], 15).unwrap(), anchor)
        })
    };
    let ((near, anchor_near), (far, anchor_far)) = (run(0.0), run(2.0));
    assert!((anchor_far[0] - anchor_near[0] - 2.0).abs() < 1e-5);
    assert_ne!(near, far, "the anchor reaches the window");
}

#[test]
fn without_an_activity_level_the_trajectory_model_gets_the_training_median() {
    // The tiny model's manifest: mean 2.0, median 1.5 (before issue 23 the mean was used).
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(1.0, 16_000, 180.0, 0.0),
        voice(1.0, 16_000, 230.0, 1.5),
    );
    let with = |activity: Option<f32>| GenerationOptions {
        trajectory: TrajectorySource::Model {
            activity,
            target: [None, None],
        },
        ..GenerationOptions::default()
    };
    let default = frames(&runtime, &a, &b, &with(None));
    assert_eq!(default, frames(&runtime, &a, &b, &with(Some(1.5))));
    assert_ne!(default, frames(&runtime, &a, &b, &with(Some(2.0))));
}

#[test]
fn the_control_paths_keep_personal_space() {
    // Both stand 0.2 m apart: their control paths are pushed to the default 0.6 m, their
    // played roots to at least 0.33 m.
    let runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let place = Placement::facing_pair(0.2);
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    let options = GenerationOptions {
        start: Start::Frames(place.map(|p| vec![rest_row(&rig, p)])),
        trajectory: TrajectorySource::Target {
            target: [None, None],
            speed: 1.0,
        },
        ..GenerationOptions::default()
    };
    assert_eq!(options.min_distance, 0.6);
    one_thread(|| {
        let mut g = runtime.generator(&options).unwrap();
        let played = g.step([&rows[0], &rows[1]], 15).unwrap();
        for (ra, rb) in g.control().unwrap()[0].iter().zip(&g.control().unwrap()[1]) {
            let d = f64::from(ra[0] - rb[0]).hypot(f64::from(ra[1] - rb[1]));
            assert!(d >= 0.6 - 1e-5, "{d}");
        }
        // The played roots themselves: never closer than 0.55 of it (the last guard).
        for (ra, rb) in played[0].iter().zip(&played[1]) {
            let (a, b) = (
                (ra[ROOT.start], ra[ROOT.start + 2]),
                (rb[ROOT.start], rb[ROOT.start + 2]),
            );
            let d = f64::from(a.0 - b.0).hypot(f64::from(a.1 - b.1));
            assert!(d >= 0.33 - 1e-5, "{d}");
        }
    });
}

#[test]
fn a_pair_far_from_where_it_started_is_led_back() {
    // The start's first frame (the anchor) 3 m behind the last ones: outside the leash's
    // 2 m the trajectory model gets targets home and the window changes; with the leash off,
    // or a pair inside the circle, it does not.
    let runtime = tiny_runtime();
    let rig = Skeleton::mixamo();
    let place = Placement::facing_pair(1.5);
    let start = |back: f32| -> [Vec<Vec<f32>>; 2] {
        std::array::from_fn(|p| {
            let mut rows = vec![rest_row(&rig, place[p]); 30];
            rows[0][ROOT.start + 2] -= back;
            rows
        })
    };
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    let run = |back: f32, leash: f64| {
        let options = GenerationOptions {
            start: Start::Frames(start(back)),
            leash,
            ..GenerationOptions::default()
        };
        one_thread(|| {
            let mut g = runtime.generator(&options).unwrap();
            g.step([&rows[0], &rows[1]], 15).unwrap()
        })
    };
    assert_ne!(run(3.0, 2.0), run(3.0, 0.0), "3 m out: led back");
    assert_eq!(run(1.0, 2.0), run(1.0, 0.0), "1 m out: left alone");
}

#[test]
fn with_the_pair_constraints_off_alpha_one_plays_close_input_paths_as_given() {
    // Given paths 0.2 m apart (inside the default 0.6 m personal space): with alpha = 1 and
    // `min_distance = 0, leash = 0` (the paper's runtime) the control paths are the input
    // paths exactly; with the defaults they are pushed apart.
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    let paths: [Vec<[f32; TRAJ_DIM]>; 2] = std::array::from_fn(|p| {
        (0..45)
            .map(|k| trajectory_row(0.01 * k as f64 - 0.1 + 0.2 * p as f64, 0.3, 1.0))
            .collect()
    });
    let control = |min_distance: f64, leash: f64| {
        let options = GenerationOptions {
            alpha: 1.0,
            trajectory: TrajectorySource::Given(paths.clone()),
            min_distance,
            leash,
            ..GenerationOptions::default()
        };
        one_thread(|| {
            let mut generator = runtime.generator(&options).unwrap();
            generator.step([&rows[0], &rows[1]], 15).unwrap();
            generator.control().unwrap().clone()
        })
    };
    let off = control(0.0, 0.0);
    for p in 0..2 {
        assert_eq!(off[p][..], paths[p][..], "person {p}");
    }
    let on = control(0.6, 2.0);
    let gap = |c: &[Vec<[f32; TRAJ_DIM]>; 2]| {
        let (ra, rb) = (c[0][0], c[1][0]);
        f64::from(ra[0] - rb[0]).hypot(f64::from(ra[1] - rb[1]))
    };
    assert!((gap(&off) - 0.2).abs() < 1e-5, "{}", gap(&off));
    assert!(gap(&on) >= 0.6 - 1e-5, "{}", gap(&on));
}

#[test]
fn with_root_from_trajectory_the_generated_root_walks_the_control_path() {
    // A standardised model whose root x / z have their own scale (as with
    // `model.standardise_root`), so the path's values go through the model space's transform.
    let mut stats = made_up_stats();
    for c in [ROOT.start, ROOT.start + 2] {
        stats.motion_mean[c] = 0.3;
        stats.motion_std[c] = 2.5;
    }
    let (a, b) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.5),
    );
    let rows = [speech(&a, 45), speech(&b, 45)];
    // Each person walks a curve from its placement, 1.5 m apart.
    let paths: [Vec<[f32; TRAJ_DIM]>; 2] = std::array::from_fn(|p| {
        let sign = if p == 0 { -1.0 } else { 1.0 };
        (0..45)
            .map(|k| {
                let s = k as f64 / 30.0;
                trajectory_row(sign * (0.75 + 0.2 * s), 0.4 * s + 0.1 * s * s, 0.3 * s)
            })
            .collect()
    });
    let played = |on: bool| {
        let runtime = tiny_runtime_with(MotionDenoiserConfig {
            standardise: Some(stats.clone()),
            root_from_trajectory: on,
            ..Default::default()
        });
        let options = GenerationOptions {
            alpha: 1.0,
            trajectory: TrajectorySource::Given(paths.clone()),
            min_distance: 0.0,
            leash: 0.0,
            ..GenerationOptions::default()
        };
        one_thread(|| {
            let mut generator = runtime.generator(&options).unwrap();
            let played = generator.step([&rows[0], &rows[1]], 15).unwrap();
            let control = generator.control().unwrap().clone();
            (played, control)
        })
    };
    type Window = ([Vec<Vec<f32>>; 2], [Vec<[f32; TRAJ_DIM]>; 2]);
    let off_by = |(played, control): &Window| {
        let mut worst = 0.0f64;
        for p in 0..2 {
            assert_eq!(
                control[p][..],
                paths[p][..],
                "alpha 1, no constraints: the given path"
            );
            for (row, path) in played[p].iter().zip(&control[p]) {
                let dx = f64::from(row[ROOT.start] - path[0]);
                let dz = f64::from(row[ROOT.start + 2] - path[1]);
                worst = worst.max(dx.hypot(dz));
            }
            assert_eq!(played[p].len(), 15);
        }
        worst
    };
    let on = off_by(&played(true));
    assert!(on < 1e-4, "root {on} m off the control path");
    // Without it the random model's root goes where its weights put it.
    let off = off_by(&played(false));
    assert!(
        off > 1e-2,
        "root {off} m off the control path without the option"
    );
}

#[test]
fn a_standardised_trajectory_model_samples_paths_in_the_window_frame_not_its_own_space() {
    // Issue 24 (`trajectory.standardise`): the trajectory model's diffusion runs on
    // standardised paths, so the step must map its sample back. Statistics that put A's x
    // at 50 m with a 1 cm std make the difference plain: a de-standardised sample is within
    // centimetres of 50 m, one left in the model's space is near 0.
    use burn::tensor::Device;
    use dyad_model::{DiffusionConfig, PathStats, TrajectoryModelConfig, TransformerConfig};
    use dyad_runtime::step::{TrajectoryStep, TrajectoryStepInput};
    use rand::SeedableRng;
    let device = Device::flex();
    let (mut mean, mut std) = (vec![0.0f32; 2 * TRAJ_DIM], vec![1.0f32; 2 * TRAJ_DIM]);
    (mean[0], std[0]) = (50.0, 0.01);
    let config = TrajectoryModelConfig {
        transformer: TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        token_vocab: 16,
        standardise: Some(PathStats {
            rows: 1,
            path_mean: mean,
            path_std: std,
            speech_mean: vec![0.0; SPEECH_DIM],
            speech_std: vec![1.0; SPEECH_DIM],
        }),
        ..Default::default()
    };
    let (p, f) = (config.past_frames, config.future_frames);
    let step = TrajectoryStep {
        model: config.init(&device).unwrap(),
        diffusion: DiffusionConfig::default().init().unwrap(),
        device,
    };
    let still = vec![trajectory_row(0.0, 0.0, 0.0); p];
    let partner = vec![trajectory_row(1.0, 0.0, 0.0); p];
    let words = speech(&voice(3.0, 16_000, 200.0, 0.0), f);
    let input = TrajectoryStepInput {
        past: [&still, &partner],
        speech: [&words, &words],
        activity: 1.0,
        anchor: [still[0], partner[0]],
        target: [None, None],
        origin: 0,
    };
    let [a, _] = step
        .run(&input, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3))
        .unwrap();
    assert_eq!(a.len(), f);
    for row in &a {
        assert!(
            (row[0] - 50.0).abs() < 0.5,
            "A's x {} (50 m expected)",
            row[0]
        );
    }
}
