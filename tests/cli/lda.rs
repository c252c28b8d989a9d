//! The LDA baselines end to end (SPEC 7): `dyad train` trains the sequence-level configs
//! (`experiments/baselines/lda_{single,dual}_tiny.toml`) a few steps on the small synthetic
//! set (a shared fixture); `dyad eval --task two-person` dispatches on the architecture in the
//! checkpoint and writes, for every test clip, both persons over the whole clip's length in
//! the `dyad metrics` layout, which `dyad metrics` scores to the same numbers; the interaction
//! task is refused; LDA-single's person A does not change when B's audio changes, LDA-dual's
//! does.

use std::path::Path;

use dyad_model::MotionArchitecture;
use dyad_model::stored::CheckpointChoice;
use dyad_runtime::{Placement, Runtime, Voice, generate_sequence};

use crate::common::fixtures::{sets, small_set, train_args};
use crate::common::{dyad, ok, wavs};

/// Trains `experiments/baselines/<config>.toml` for 6 steps on `cache` into `run`.
fn train(config: &str, cache: &Path, run: &Path) {
    // LDA-single reads both sources of its config, LDA-dual only the pairs.
    let sources = if config.starts_with("lda_single") {
        2
    } else {
        1
    };
    let config = format!("experiments/baselines/{config}.toml");
    ok(dyad()
        .args(train_args(&config, sources, cache, run))
        .args(sets(&[
            "train.max_steps=6",
            "train.warmup_steps=1",
            "train.validate_every=6",
            "train.checkpoint_every=6",
        ]))
        .output()
        .unwrap());
}

/// The frame count a BVH file declares.
fn bvh_frames(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix("Frames:"))
        .unwrap_or_else(|| panic!("{}: no Frames line", path.display()))
        .trim()
        .parse()
        .unwrap()
}

/// Largest absolute difference between two motions' rows.
fn max_difference(x: &[Vec<f32>], y: &[Vec<f32>]) -> f32 {
    assert_eq!(x.len(), y.len());
    x.iter()
        .flatten()
        .zip(y.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max)
}

/// Person A's frames generated from `voices` with seed 3 (both persons over the whole clip).
fn person_a(runtime: &Runtime, voices: [&Voice; 2]) -> Vec<Vec<f32>> {
    let start = Placement::facing_pair(1.5);
    let g = generate_sequence(runtime, voices, start, 3, &mut |_, _| {}).unwrap();
    assert_eq!(g.frames[0].len(), g.frames[1].len());
    g.frames[0].clone()
}

#[test]
fn lda_baselines_train_evaluate_over_whole_clips_and_hear_what_they_should() {
    let dir = tempfile::tempdir().unwrap();
    let set = small_set();
    let (data, cache) = (&set.data, &set.cache);
    let voices = wavs(data);
    assert!(voices.len() >= 2, "{voices:?}");
    let a = Voice::read(&voices[0]).unwrap();
    let b = Voice::read(&voices[1]).unwrap();
    // B's voice played backwards: the same length, other speech.
    let mut reversed = b.clone();
    reversed.pcm.samples.reverse();

    for (config, architecture) in [
        ("lda_single_tiny", MotionArchitecture::SequenceSingle),
        ("lda_dual_tiny", MotionArchitecture::SequenceDual),
    ] {
        let run = dir.path().join(config);
        train(config, cache, &run);
        let out = dir.path().join(format!("eval-{config}"));
        let err = ok(dyad()
            .args(["eval", "--model"])
            .arg(&run)
            .arg("--data")
            .arg(cache)
            .args(["--replications", "1", "--task", "two-person", "-o"])
            .arg(&out)
            .output()
            .unwrap());
        let results: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap())
                .unwrap_or_else(|e| panic!("{config}: {e}\n{err}"));
        assert!(results.to_string().contains("fpd"), "{results}");
        let mut clips = 0;
        for e in std::fs::read_dir(out.join("reference")).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(clip) = name.strip_suffix(".a.bvh") else {
                continue;
            };
            let want = bvh_frames(&e.path());
            for person in ["a", "b"] {
                let generated = out.join("seed-0").join(format!("{clip}.{person}.bvh"));
                // The whole clip: as the auto-regressive runtime, one frame per speech row of
                // the audio, which for a clip of a whole number of frames is one row more
                // (rows are centred at 0 s and at the end).
                let frames = bvh_frames(&generated);
                assert!(
                    frames == want || frames == want + 1,
                    "{config}: {clip}.{person} has {frames} frames, the clip {want}"
                );
                assert!(
                    out.join("seed-0")
                        .join(format!("{clip}.{person}.wav"))
                        .is_file()
                );
            }
            clips += 1;
        }
        assert!(clips > 0, "{config}: no test clip was evaluated");

        // `dyad metrics` on the written files gives seed 0's numbers.
        let m = out.join("m0.json");
        ok(dyad()
            .arg("metrics")
            .arg("--reference")
            .arg(out.join("reference"))
            .arg("--generated")
            .arg(out.join("seed-0"))
            .arg("-o")
            .arg(&m)
            .output()
            .unwrap());
        let scored: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&m).unwrap()).unwrap();
        let scores = &scored["scores"]["metrics"];
        for (key, summary) in results["metrics"].as_object().unwrap() {
            if key == "inf_time" {
                continue;
            }
            let eval = summary["values"][0].as_f64().unwrap();
            let metrics = scores[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{key}: {scores}"));
            assert!(
                (eval - metrics).abs() <= 1e-9 * eval.abs().max(1.0),
                "{config} {key}: eval {eval} vs metrics {metrics}"
            );
        }

        // The interaction task needs the partner's motion as an input: refused in one line.
        let refused = dyad()
            .args(["eval", "--model"])
            .arg(&run)
            .arg("--data")
            .arg(cache)
            .args(["--replications", "1", "--task", "interaction", "-o"])
            .arg(dir.path().join("refused"))
            .output()
            .unwrap();
        assert!(!refused.status.success());
        let message = String::from_utf8_lossy(&refused.stderr);
        assert!(message.contains("sequence-level baseline"), "{message}");

        let runtime = Runtime::open(&run, CheckpointChoice::Latest).unwrap();
        let motion = runtime.models.motion.as_ref().unwrap();
        assert_eq!(motion.config.architecture, architecture);
        let base = person_a(&runtime, [&a, &b]);
        let difference = max_difference(&base, &person_a(&runtime, [&a, &reversed]));
        match architecture {
            MotionArchitecture::SequenceSingle => assert!(
                difference < 1e-5,
                "LDA-single's A must not hear B: {difference}"
            ),
            _ => assert!(
                difference > 1e-3,
                "LDA-dual's A must depend on B's speech: {difference}"
            ),
        }
        // Both hear their own speech: A's voice reversed changes A.
        let mut a_reversed = a.clone();
        a_reversed.pcm.samples.reverse();
        let own = max_difference(&base, &person_a(&runtime, [&a_reversed, &b]));
        assert!(own > 1e-3, "{config}: A must hear its own speech: {own}");
        // The auto-regressive runtime refuses a sequence model clearly.
        let refused = runtime
            .generator(&dyad_runtime::GenerationOptions::default())
            .err()
            .expect("a sequence model has no window generator")
            .to_string();
        assert!(refused.contains("sequence-level baseline"), "{refused}");
    }
}
