//! The runtime's promises on random tiny models (fast; one CPU thread so that Flex sums in a
//! fixed order): streaming equals offline bit for bit, masking the partner removes every
//! reaction to it, the partner's audio changes a person's motion, a person's window never sees
//! the partner's output of the same window, a given partner is followed, and with the speech
//! null tokens (of a standardised model) no audio reaches the motion at all.

mod common;

use common::{frames, made_up_stats, one_thread, tiny_runtime, tiny_runtime_with, voice};
use dyad_data::audio::tokens::TokenSource;
use dyad_data::layout::{JOINTS, MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use dyad_model::MotionDenoiserConfig;
use dyad_runtime::{GenerationOptions, Start, TrajectorySource, generate, rows::Placement};
use rand::{RngExt, SeedableRng};

#[test]
fn streaming_in_random_chunks_equals_offline_bit_for_bit() {
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(3.0, 16_000, 180.0, 0.0),
        voice(2.5, 44_100, 230.0, 1.5),
    );
    let options = GenerationOptions {
        seed: 7,
        ..GenerationOptions::default()
    };
    let offline = frames(&runtime, &a, &b, &options);
    assert_eq!(
        offline[0].len(),
        91,
        "the longer voice sets the length (3 s: frames 0..=90)"
    );
    assert_eq!(offline[1].len(), 91);

    let streamed = one_thread(|| {
        let tokens = [TokenSource::None, TokenSource::None];
        let mut stream = runtime.stream(&options, [16_000, 44_100], tokens).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut out: [Vec<Vec<f32>>; 2] = [Vec::new(), Vec::new()];
        let mut pos = [0usize, 0usize];
        let voices = [&a, &b];
        while pos[0] < a.pcm.samples.len() || pos[1] < b.pcm.samples.len() {
            let mut who = rng.random_range(0..2);
            if pos[who] == voices[who].pcm.samples.len() {
                who = 1 - who;
            }
            let n = rng.random_range(1..4000);
            let s = &voices[who].pcm.samples;
            let end = (pos[who] + n).min(s.len());
            stream.push(who, &s[pos[who]..end]).unwrap();
            pos[who] = end;
            if pos[who] == s.len() {
                stream.finish(who).unwrap();
            }
            let played = stream.pull().unwrap();
            for i in 0..2 {
                out[i].extend(played[i].iter().cloned());
            }
        }
        for i in 0..2 {
            stream.finish(i).unwrap();
        }
        let played = stream.pull().unwrap();
        for i in 0..2 {
            out[i].extend(played[i].iter().cloned());
        }
        out
    });
    assert_eq!(streamed[0].len(), offline[0].len());
    assert!(
        streamed == offline,
        "streamed frames differ from offline ones"
    );
}

#[test]
fn the_partner_mask_removes_every_reaction_and_the_partners_audio_matters() {
    let runtime = tiny_runtime();
    let a = voice(2.0, 16_000, 180.0, 0.0);
    let (b1, b2) = (
        voice(2.0, 16_000, 230.0, 1.0),
        voice(2.0, 16_000, 150.0, 2.5),
    );
    let base = GenerationOptions {
        seed: 1,
        ..GenerationOptions::default()
    };
    let with_b1 = frames(&runtime, &a, &b1, &base);
    let with_b2 = frames(&runtime, &a, &b2, &base);
    assert_ne!(with_b1[0], with_b2[0], "A reacts to B's audio");

    // A's partner masked, trajectories fixed (the trajectory model reads both voices), no
    // guidance and the pair constraints off (personal space and the leash move both persons'
    // positions, outside the models: dyad_runtime::pair): B's audio cannot reach A.
    let masked = GenerationOptions {
        partner_masked: [true, false],
        trajectory: TrajectorySource::Target {
            target: [None, None],
            speed: 1.0,
        },
        min_distance: 0.0,
        leash: 0.0,
        ..base.clone()
    };
    let m1 = frames(&runtime, &a, &b1, &masked);
    let m2 = frames(&runtime, &a, &b2, &masked);
    assert_eq!(
        m1[0], m2[0],
        "with the partner masked A does not change at all"
    );
    assert_ne!(m1[1], m2[1], "B still follows its own audio");
}

#[test]
fn a_persons_window_never_sees_the_partners_output_of_that_window() {
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(1.0, 16_000, 180.0, 0.0),
        voice(1.0, 16_000, 230.0, 1.0),
    );
    let fixed = TrajectorySource::Target {
        target: [None, None],
        speed: 1.0,
    };
    // The pair constraints off: they move both persons' positions outside the models
    // (dyad_runtime::pair), and this is about what the models see.
    let options = GenerationOptions {
        seed: 5,
        trajectory: fixed.clone(),
        min_distance: 0.0,
        leash: 0.0,
        ..GenerationOptions::default()
    };
    let free = frames(&runtime, &a, &b, &options);
    // B replaced by something else entirely from frame 1 on (a given motion); B's start frame
    // (frame 0) is the same T-pose. A's first window only sees B's start, so it is unchanged.
    let rig = Skeleton::mixamo();
    let [_, start_b] = Placement::facing_pair(1.5);
    let mut other = vec![dyad_runtime::rows::rest_row(&rig, start_b); 30];
    for (k, row) in other.iter_mut().enumerate().skip(1) {
        row[dyad_data::layout::ROOT.start + 2] += 0.05 * k as f32;
    }
    let given = GenerationOptions {
        given: [None, Some(other.clone())],
        ..options.clone()
    };
    let with_given = frames(&runtime, &a, &b, &given);
    assert_eq!(
        free[0][..15],
        with_given[0][..15],
        "window 0 of A is unchanged"
    );
    assert_ne!(
        free[0][15..30],
        with_given[0][15..30],
        "window 1 of A reacts to B's moves"
    );
    // The given person plays its own frames.
    assert_eq!(
        with_given[1][3],
        dyad_runtime::rows::canonical_row(&other[3])
    );
}

#[test]
fn outputs_are_finite_and_shaped_for_every_trajectory_source() {
    let runtime = tiny_runtime();
    let (a, b) = (
        voice(1.2, 16_000, 180.0, 0.0),
        voice(1.2, 16_000, 230.0, 1.0),
    );
    let file =
        dyad_runtime::trajectory::parse_trajectory("0,a,-0.75,0,90\n2,a,0,1,0\n0,b,0.75,0,-90\n")
            .unwrap();
    for source in [
        TrajectorySource::Model {
            activity: Some(5.0),
            target: [Some((0.0, 1.0)), None],
        },
        TrajectorySource::File(file),
        TrajectorySource::Target {
            target: [Some((0.0, 1.0)), Some((2.0, 0.0))],
            speed: 1.0,
        },
        TrajectorySource::Given([vec![[0.0; TRAJ_DIM]; 5], vec![[0.0; TRAJ_DIM]; 50]]),
    ] {
        let options = GenerationOptions {
            trajectory: source,
            start: Start::Rest(Placement::facing_pair(2.0)),
            alpha: 1.0,
            blend_frames: 0,
            ..GenerationOptions::default()
        };
        let out = frames(&runtime, &a, &b, &options);
        for person in &out {
            assert_eq!(person.len(), 37, "1.2 s: frames 0..=36");
            assert!(
                person
                    .iter()
                    .all(|r| r.len() == MOTION_DIM && r.iter().all(|v| v.is_finite()))
            );
        }
    }
    assert_eq!(JOINTS * 6 + 5, MOTION_DIM);
    assert_eq!(SPEECH_DIM, 29);
}

#[test]
fn bad_options_are_refused_with_a_clear_line() {
    let runtime = tiny_runtime();
    let bad = GenerationOptions {
        play: 46,
        ..GenerationOptions::default()
    };
    let err = runtime.generator(&bad).err().unwrap().to_string();
    assert!(err.contains("play = 46") && err.contains("1..=45"), "{err}");
    let bad = GenerationOptions {
        alpha: 1.5,
        ..GenerationOptions::default()
    };
    assert!(
        runtime
            .generator(&bad)
            .err()
            .unwrap()
            .to_string()
            .contains("alpha = 1.5")
    );
    // The tiny model has no own-speech null token: no audio-off prediction to guide from.
    let bad = GenerationOptions {
        speech_gamma: Some(2.0),
        ..GenerationOptions::default()
    };
    let err = runtime.generator(&bad).err().unwrap().to_string();
    assert!(
        err.contains("speech guidance 2") && err.contains("null token"),
        "{err}"
    );
    let bad = GenerationOptions {
        speech_gamma: Some(-1.0),
        ..GenerationOptions::default()
    };
    let err = runtime.generator(&bad).err().unwrap().to_string();
    assert!(err.contains("speech gamma = -1"), "{err}");
    let both = GenerationOptions {
        given: [
            Some(vec![vec![0.0; MOTION_DIM]]),
            Some(vec![vec![0.0; MOTION_DIM]]),
        ],
        ..GenerationOptions::default()
    };
    assert!(
        runtime
            .generator(&both)
            .err()
            .unwrap()
            .to_string()
            .contains("both persons are given")
    );
}

#[test]
fn with_the_speech_null_tokens_the_motion_does_not_depend_on_the_audio_at_all() {
    let runtime = tiny_runtime_with(MotionDenoiserConfig {
        standardise: Some(made_up_stats()),
        speech_null: true,
        ..Default::default()
    });
    let (a1, b1) = (
        voice(2.0, 16_000, 180.0, 0.0),
        voice(2.0, 16_000, 230.0, 1.0),
    );
    let (a2, b2) = (
        voice(2.0, 16_000, 120.0, 2.0),
        voice(2.0, 44_100, 300.0, 0.5),
    );
    // Trajectories fixed: the trajectory model hears the voices and has no speech null token.
    let heard = GenerationOptions {
        seed: 3,
        trajectory: TrajectorySource::Target {
            target: [None, None],
            speed: 1.0,
        },
        ..GenerationOptions::default()
    };
    let with_1 = frames(&runtime, &a1, &b1, &heard);
    let with_2 = frames(&runtime, &a1, &b2, &heard);
    assert_ne!(with_1[0], with_2[0], "heard, B's voice changes A");
    let muted = GenerationOptions {
        speech_masked: [true, true],
        ..heard.clone()
    };
    let m1 = frames(&runtime, &a1, &b1, &muted);
    let m2 = frames(&runtime, &a2, &b2, &muted);
    assert_eq!(
        m1, m2,
        "with both speech groups null, two different pairs of voices give identical frames"
    );
    assert!(m1.iter().flatten().flatten().all(|v| v.is_finite()));
    assert_ne!(m1[0], with_1[0], "the null tokens are not the heard voices");
}

#[test]
fn a_speech_mask_on_a_model_without_its_null_token_is_one_clear_error() {
    let runtime = tiny_runtime();
    let options = GenerationOptions {
        speech_masked: [true, false],
        ..GenerationOptions::default()
    };
    let a = voice(1.0, 16_000, 180.0, 0.0);
    let err = match generate(&runtime, [&a, &a], &options, &mut |_, _| {}) {
        Ok(_) => panic!("a speech mask without a null token was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("no null token for its own speech"), "{err}");
}
