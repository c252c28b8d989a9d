//! `dyad eval` end to end on the small synthetic set and its 20-step tiny model (shared
//! fixtures): the results file holds
//! R seeds with mean and CI, the GT row and Inf.Time; a second run generates nothing, a run
//! after deleting one clip's result regenerates only that clip; `dyad metrics` on the written
//! files reproduces seed 0's numbers; `--alpha`, the pair constraints (`--min-distance 0
//! --leash 0`), `--gamma`, the seam (`--seam`, `--blend`) and `--floor-guard` each generate
//! again and are recorded; the interaction task
//! scores both directions; `--probes` adds the counterfactual probes.

use std::path::Path;

use crate::common::fixtures::tiny_model;
use crate::common::{dyad, json, ok};

fn eval(run: &Path, cache: &Path, out: &Path, extra: &[&str]) -> String {
    ok(dyad()
        .args(["eval", "--model"])
        .arg(run)
        .arg("--data")
        .arg(cache)
        .args(extra)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap())
}

/// A results file without its timing (Inf.Time changes from run to run).
fn strip_time(mut v: serde_json::Value) -> serde_json::Value {
    v["metrics"].as_object_mut().unwrap().remove("inf_time");
    v.as_object_mut().unwrap().remove("inference_time");
    v
}

#[test]
fn eval_writes_results_resumes_and_metrics_reproduces_it() {
    let dir = tempfile::tempdir().unwrap();
    let model = tiny_model();
    let (cache, run) = (&model.cache, &model.run);
    let out = dir.path().join("eval");
    let log = eval(run, cache, &out, &["-R", "2"]);
    assert!(log.contains("2 generated, 0 done earlier"), "{log}");

    let r = json(&out.join("results.json"));
    assert_eq!(r["format"], "dyad-eval-results");
    assert_eq!(r["task"], "two_person");
    assert_eq!(r["system"], "run");
    assert_eq!(r["seeds"], serde_json::json!([0, 1]));
    for key in [
        "fpd",
        "ba",
        "div",
        "dyn",
        "foot_slid",
        "fdd",
        "interaction_div",
    ] {
        let m = &r["metrics"][key];
        if key == "foot_slid" && m.is_null() {
            // A tiny model's feet may never touch the floor: then the metric is skipped, with
            // the reason, never reported as a perfect 0.
            let why = r["skipped"][key].as_str().unwrap_or_else(|| panic!("{r}"));
            assert!(why.contains("in contact"), "{why}");
            continue;
        }
        let values = m["values"]
            .as_array()
            .unwrap_or_else(|| panic!("{key}: {r}"));
        assert_eq!(values.len(), 2, "{key}");
        let mean = (values[0].as_f64().unwrap() + values[1].as_f64().unwrap()) / 2.0;
        assert!((m["mean"].as_f64().unwrap() - mean).abs() < 1e-9, "{key}");
        assert!(m["ci95"].as_f64().unwrap() >= 0.0, "{key}");
    }
    // The GT row: the reference scored against itself, so its Frechet distances are 0 (up to
    // the rounding of the covariance square root).
    let gt = &r["ground_truth"]["metrics"];
    assert!(gt["fpd"]["mean"].as_f64().unwrap().abs() < 1e-2, "{gt}");
    assert!(gt["fdd"]["mean"].as_f64().unwrap().abs() < 1e-2, "{gt}");
    // Generated motion is not the ground truth.
    assert!(r["metrics"]["fpd"]["mean"].as_f64().unwrap() > 1e-3);
    assert!(r["inference_time"]["ms_per_100_frames"].as_f64().unwrap() > 0.0);
    let clips = r["clips"].as_array().unwrap();
    assert_eq!(clips.len(), 2, "one test conversation x 2 seeds: {r}");
    let name = clips[0]["name"].as_str().unwrap().to_string();

    // Resumable: nothing is generated again, the files stay as they were.
    let bvh = out.join("seed-1").join(format!("{name}.a.bvh"));
    let before = std::fs::read(&bvh).unwrap();
    let log = eval(run, cache, &out, &["-R", "2"]);
    assert!(log.contains("0 generated, 2 done earlier"), "{log}");
    assert_eq!(std::fs::read(&bvh).unwrap(), before);
    // The same results (the timing up to JSON float rounding of the per-clip records).
    assert_eq!(
        strip_time(json(&out.join("results.json"))),
        strip_time(r.clone())
    );
    // A clip without its result file is generated again, and only that one.
    std::fs::remove_file(out.join("seed-1").join(format!("{name}.result.json"))).unwrap();
    let log = eval(run, cache, &out, &["-R", "2"]);
    assert!(log.contains("1 generated, 1 done earlier"), "{log}");
    // Generation is deterministic per seed: the same numbers (all but the timing).
    let without_time = |v: &serde_json::Value| {
        let mut m = v["metrics"].as_object().unwrap().clone();
        m.remove("inf_time");
        m
    };
    assert_eq!(
        without_time(&json(&out.join("results.json"))),
        without_time(&r)
    );

    // A viewer page per pair of seed 0 (generated beside the ground truth).
    let pages = std::fs::read_dir(out.join("seed-0"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".view.html")
        })
        .count();
    assert!(pages >= 1, "dyad eval writes seed-0/<clip>.view.html");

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
    let scores = &json(&m)["scores"]["metrics"];
    for (key, summary) in r["metrics"].as_object().unwrap() {
        if key == "inf_time" {
            continue;
        }
        let ours = summary["values"][0].as_f64().unwrap();
        let theirs = scores[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key}: {scores}"));
        assert!(
            (ours - theirs).abs() <= 1e-9 * ours.abs().max(1.0),
            "{key}: eval {ours} vs metrics {theirs}"
        );
    }

    // `--alpha 1` (Table 5's "w/o blending"): clips made with the default alpha are not reused,
    // and the motion differs.
    let seed0 = out.join("seed-0").join(format!("{name}.a.bvh"));
    let before = std::fs::read(&seed0).unwrap();
    let log = eval(run, cache, &out, &["-R", "1", "--alpha", "1"]);
    assert!(log.contains("1 generated, 0 done earlier"), "{log}");
    assert_ne!(
        std::fs::read(&seed0).unwrap(),
        before,
        "alpha reaches the generator"
    );
    let log = eval(run, cache, &out, &["-R", "1", "--alpha", "1"]);
    assert!(log.contains("0 generated, 1 done earlier"), "{log}");

    // The pair constraints off (the paper's runtime) and another guidance gamma: each is a
    // different generation, recorded in the unit's result file.
    let unit = out.join("seed-0").join(format!("{name}.result.json"));
    assert_eq!(json(&unit)["min_distance"], 0.6);
    let paper = [
        "-R",
        "1",
        "--alpha",
        "1",
        "--min-distance",
        "0",
        "--leash",
        "0",
    ];
    let log = eval(run, cache, &out, &paper);
    assert!(log.contains("1 generated, 0 done earlier"), "{log}");
    let r = json(&unit);
    assert_eq!(
        (r["min_distance"].as_f64(), r["leash"].as_f64()),
        (Some(0.0), Some(0.0))
    );
    let log = eval(run, cache, &out, &paper);
    assert!(log.contains("0 generated, 1 done earlier"), "{log}");
    let guided = [&paper[..], &["--gamma", "2"]].concat();
    let log = eval(run, cache, &out, &guided);
    assert!(log.contains("1 generated, 0 done earlier"), "{log}");
    assert_eq!(json(&unit)["gamma"], 2.0);
    // The seam: the offset seam over the played chunk (dyad's default, recorded) against
    // dead blending (the paper's) and no blend.
    assert_eq!(
        (
            json(&unit)["blend_frames"].as_u64(),
            json(&unit)["seam_mode"].as_str()
        ),
        (Some(15), Some("offset"))
    );
    let offset = std::fs::read(&seed0).unwrap();
    for seam in [&["--seam", "dead"][..], &["--blend", "0"][..]] {
        let log = eval(run, cache, &out, &[&guided[..], seam].concat());
        assert!(
            log.contains("1 generated, 0 done earlier"),
            "{seam:?}: {log}"
        );
        assert_ne!(
            std::fs::read(&seed0).unwrap(),
            offset,
            "{seam:?} reaches the runtime"
        );
    }
    assert_eq!(json(&unit)["blend_frames"], 0);
    let log = eval(
        run,
        cache,
        &out,
        &[&guided[..], &["--seam", "dead"]].concat(),
    );
    assert!(log.contains("1 generated, 0 done earlier"), "{log}");
    // Each seam has its own default length: the offset seam the played chunk, dead
    // blending the paper's 8 frames.
    assert_eq!(
        (
            json(&unit)["seam_mode"].as_str(),
            json(&unit)["blend_frames"].as_u64()
        ),
        (Some("dead"), Some(8))
    );
    // The floor guard is on by default and recorded; off is another generation.
    assert_eq!(json(&unit)["floor_guard"], true);
    let unguarded = [&guided[..], &["--seam", "dead", "--floor-guard", "false"]].concat();
    let log = eval(run, cache, &out, &unguarded);
    assert!(log.contains("1 generated, 0 done earlier"), "{log}");
    assert_eq!(json(&unit)["floor_guard"], false);

    // Interaction: both directions of each clip, the partner given.
    let inter = dir.path().join("interaction");
    eval(
        run,
        cache,
        &inter,
        &["-R", "1", "--task", "interaction", "--no-audio"],
    );
    let r = json(&inter.join("results.json"));
    assert_eq!(r["task"], "interaction");
    let names: Vec<&str> = r["clips"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, [format!("{name}-gen-a"), format!("{name}-gen-b")]);
    assert!(r["metrics"]["fdd"]["mean"].as_f64().unwrap().is_finite());
    // The given partner is the ground truth, frame for frame.
    let given = std::fs::read_to_string(inter.join(format!("seed-0/{name}-gen-a.b.bvh"))).unwrap();
    let gt = std::fs::read_to_string(inter.join(format!("reference/{name}-gen-a.b.bvh"))).unwrap();
    let frame = |s: &str, f: usize| -> Vec<f64> {
        let body = s.split("Frame Time:").nth(1).unwrap();
        let line = body.lines().nth(1 + f).unwrap();
        line.split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    for f in [0, 40, 200] {
        let (a, b) = (frame(&given, f), frame(&gt, f));
        assert_eq!(a.len(), b.len());
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-2,
            "frame {f}: the given partner differs by {worst}"
        );
    }

    // Single (Table 2): the BEAT-layout clips, the speaker alone in the single-person layout,
    // and `dyad metrics` on it reproduces the numbers.
    let single = dir.path().join("single");
    let out = dyad()
        .args(["eval", "--model"])
        .arg(run)
        .arg("--data")
        .arg(cache)
        .args([
            "-R",
            "1",
            "--task",
            "single",
            "--split",
            "train",
            "--no-view",
            "-o",
        ])
        .arg(&single)
        .output()
        .unwrap();
    ok(out.clone());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("| Foot.Slid. ↓ |\n"),
        "Table 2's columns: {table}"
    );
    let r = json(&single.join("results.json"));
    assert_eq!(r["task"], "single");
    let clips = r["clips"].as_array().unwrap();
    assert!(!clips.is_empty());
    for c in clips {
        let name = c["name"].as_str().unwrap();
        assert_eq!(c["persons"], 1, "{c}");
        for f in [format!("{name}.bvh"), format!("{name}.wav")] {
            assert!(single.join("seed-0").join(&f).is_file(), "{f}");
            assert!(single.join("reference").join(&f).is_file(), "{f}");
        }
        assert!(!single.join("seed-0").join(format!("{name}.a.bvh")).exists());
    }
    let m = single.join("m.json");
    ok(dyad()
        .arg("metrics")
        .arg("--reference")
        .arg(single.join("reference"))
        .arg("--generated")
        .arg(single.join("seed-0"))
        .arg("-o")
        .arg(&m)
        .output()
        .unwrap());
    let scores = &json(&m)["scores"]["metrics"];
    for key in ["fpd", "ba", "foot_slid"] {
        if key == "foot_slid" && r["metrics"][key].is_null() {
            assert!(scores[key].is_null(), "skipped by eval, so by metrics too");
            continue;
        }
        let (ours, theirs) = (
            r["metrics"][key]["values"][0].as_f64().unwrap(),
            scores[key].as_f64().unwrap(),
        );
        assert!((ours - theirs).abs() <= 1e-9 * ours.abs().max(1.0), "{key}");
    }
    assert!(r["metrics"].get("fdd").is_none(), "no pairs, no FDD: {r}");

    // --no-audio outside the interaction task is one clear error.
    let out = dyad()
        .args(["eval", "--no-audio", "--model"])
        .arg(run)
        .arg("--data")
        .arg(cache)
        .arg("-o")
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--task interaction"));

    // --probes: the counterfactual probes land in results.json and on the console; one test
    // conversation gives two units (A and B generated), donors from the train split.
    let probed = dir.path().join("probes");
    let out = dyad()
        .args(["eval", "-R", "1", "--no-view", "--probes", "--model"])
        .arg(run)
        .arg("--data")
        .arg(cache)
        .arg("-o")
        .arg(&probed)
        .output()
        .unwrap();
    ok(out.clone());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("audio sensitivity"), "{stdout}");
    assert!(stdout.contains("Motion-quality battery"), "{stdout}");
    let r = json(&probed.join("results.json"));
    let p = &r["probes"];
    assert_eq!(p["units"].as_array().unwrap().len(), 2, "{p}");
    assert_eq!(p["donor_split"], "train");
    assert!(p["ground_truth_difference"].as_f64().unwrap() > 0.0, "{p}");
    for key in ["audio_sensitivity", "partner_sensitivity", "seed_spread"] {
        assert!(p[key].as_f64().unwrap() >= 0.0, "{key}: {p}");
    }
    // A different seed changes a diffusion model's motion.
    assert!(p["seed_spread"].as_f64().unwrap() > 0.0, "{p}");
    // BA's chance level, the battery and its ratios to the ground truth are in the file.
    for key in ["ba_gain", "jerk_p50", "hand_speed_p95", "facing", "drift"] {
        assert!(r["metrics"][key]["mean"].is_number(), "{key}: {r}");
    }
    assert!(
        r["ratios"]["jerk_p50"]["mean"].as_f64().unwrap() > 0.0,
        "{r}"
    );
    // The probes belong to the two-person task.
    let out = dyad()
        .args(["eval", "--probes", "--task", "interaction", "--model"])
        .arg(run)
        .arg("--data")
        .arg(cache)
        .arg("-o")
        .arg(dir.path().join("y"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--task two-person"));
}
