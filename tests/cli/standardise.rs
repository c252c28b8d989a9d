//! Feature standardisation and the own-speech null token end to end (issue 12): a tiny model
//! trained with `model.standardise = true` and speech masking generates finite motion through
//! `dyad generate`, its statistics are those of the cache and survive `dyad export`, `dyad
//! eval --task interaction --no-audio` says it uses the null tokens; a cache without
//! statistics is refused only when the option is on, with one clear line, and so is a resume
//! whose statistics changed. Both run on the small synthetic set (a shared fixture; the test
//! that removes the statistics from a cache header does so on a copy).

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::fixtures::{copy_dir, sets, small_set, tiny_args};
use crate::common::{dyad, failed, json, ok};

/// `dyad train --config experiments/tiny.toml` on `cache` for 12 steps with `extra` overrides.
fn train(cache: &Path, run: &Path, extra: &[&str]) -> Output {
    dyad()
        .args(tiny_args(cache, run))
        .args(sets(&[
            "train.max_steps=12",
            "train.warmup_steps=2",
            "train.validate_every=12",
            "train.checkpoint_every=6",
        ]))
        .args(sets(extra))
        .output()
        .unwrap()
}

#[test]
fn a_standardised_model_with_speech_null_tokens_generates_exports_and_mutes() {
    let dir = tempfile::tempdir().unwrap();
    let set = small_set();
    let (data, cache) = (&set.data, &set.cache);
    let run = dir.path().join("run");
    ok(train(
        cache,
        &run,
        &[
            "model.standardise=true",
            "train.speech_mask_probability=0.3",
        ],
    ));

    // The checkpoint carries the cache's statistics and the null token.
    let stats = json(&cache.join("cache.json"))["stats"].clone();
    assert!(stats["frames"].as_u64().unwrap() > 0);
    let manifest = json(&run.join("best/inference.json"));
    assert_eq!(manifest["motion"]["standardise"], stats);
    assert_eq!(manifest["motion"]["speech_null"], true);

    // dyad generate: finite motion (the runtime refuses non-finite output; the BVH says so too).
    let mut voices: Vec<PathBuf> = std::fs::read_dir(data.join("interact/wav"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("_s001.wav"))
        .collect();
    voices.sort();
    let (a, b) = (&voices[0], &voices[1]);
    let generated = dir.path().join("gen");
    ok(dyad()
        .args(["generate", "--model"])
        .arg(&run)
        .arg("--a")
        .arg(a)
        .arg("--b")
        .arg(b)
        .args(["--no-preview", "--no-view", "-o"])
        .arg(&generated)
        .output()
        .unwrap());
    let bvh = std::fs::read_to_string(generated.join("clip.a.bvh")).unwrap();
    let motion = bvh.split("MOTION").nth(1).expect("a MOTION section");
    let values: Vec<f64> = motion
        .lines()
        .skip(3)
        .flat_map(|l| l.split_whitespace().map(|v| v.parse::<f64>().unwrap()))
        .collect();
    assert!(values.len() > 1000 && values.iter().all(|v| v.is_finite()));
    // The root height is de-standardised: around the synthetic body's ~0.9 m (the BVH is in
    // cm), not the standardised value around 0 (the root's y position is the second channel
    // of a frame; the last frame is generated, the first is the start pose).
    let last: Vec<f64> = motion
        .lines()
        .rfind(|l| !l.trim().is_empty())
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(last[1] > 40.0, "root height {} (cm expected)", last[1]);

    // dyad export keeps the statistics.
    let bundle = dir.path().join("bundle");
    ok(dyad()
        .args(["export", "--model"])
        .arg(&run)
        .arg("-o")
        .arg(&bundle)
        .output()
        .unwrap());
    assert_eq!(
        json(&bundle.join("bundle.json"))["motion"]["standardise"],
        stats
    );

    // eval --no-audio switches the audio off with the null tokens.
    let err = ok(dyad()
        .args(["eval", "--model"])
        .arg(&bundle)
        .arg("--data")
        .arg(cache)
        .args([
            "-R",
            "1",
            "--task",
            "interaction",
            "--no-audio",
            "--no-view",
        ])
        .arg("-o")
        .arg(dir.path().join("eval"))
        .output()
        .unwrap());
    assert!(err.contains("replaced by the model's null tokens"), "{err}");

    // Resuming with the option off is an architecture mismatch, named in one line.
    let err = failed(
        dyad()
            .args(["train", "--resume", "-o"])
            .arg(&run)
            .args([
                "--set",
                "model.standardise=false",
                "--set",
                "train.max_steps=18",
            ])
            .output()
            .unwrap(),
    );
    assert!(
        err.contains("feature statistics differ: checkpoint standardised"),
        "{err}"
    );
}

#[test]
fn a_cache_without_statistics_is_refused_only_when_standardising() {
    let dir = tempfile::tempdir().unwrap();
    // A copy of the small set's cache: this test changes its header.
    let cache = dir.path().join("cache");
    copy_dir(&small_set().cache, &cache);
    // A cache of a dyad before the statistics: the same header without `stats`.
    let header_path = cache.join("cache.json");
    let mut header = json(&header_path);
    header.as_object_mut().unwrap().remove("stats");
    std::fs::write(&header_path, serde_json::to_vec_pretty(&header).unwrap()).unwrap();

    let err = failed(train(
        &cache,
        &dir.path().join("a"),
        &["model.standardise=true"],
    ));
    let line = err
        .lines()
        .find(|l| l.contains("no feature statistics"))
        .unwrap_or_else(|| panic!("{err}"));
    assert!(line.contains("re-run `dyad prepare`"), "{line}");
    assert!(!dir.path().join("a/best").exists(), "nothing trained");

    // Raw training still works on it; and its --no-audio falls back to silence, saying so.
    let raw = dir.path().join("raw");
    ok(train(&cache, &raw, &[]));
    assert_eq!(
        json(&raw.join("best/inference.json"))["motion"]["speech_null"],
        false
    );
    let err = ok(dyad()
        .args(["eval", "--model"])
        .arg(&raw)
        .arg("--data")
        .arg(&cache)
        .args([
            "-R",
            "1",
            "--task",
            "interaction",
            "--no-audio",
            "--no-view",
        ])
        .arg("-o")
        .arg(dir.path().join("eval"))
        .output()
        .unwrap());
    assert!(err.contains("replaced by silence"), "{err}");

    // `dyad prepare` again adds the statistics (the old cache is not up to date).
    let out = ok(dyad()
        .args(["prepare", "synth"])
        .arg(&small_set().data)
        .arg("-o")
        .arg(&cache)
        .output()
        .unwrap());
    assert!(!out.contains("up to date"), "{out}");
    assert!(json(&header_path)["stats"]["frames"].as_u64().unwrap() > 0);
}
