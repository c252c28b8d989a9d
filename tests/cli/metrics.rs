//! `dyad metrics` end to end on files in its layout, built from `dyad synth` output: a
//! two-person clip and a BEAT-rig single-person clip (120 fps, retargeted and resampled on the
//! way in) are scored; an unreadable BVH and an unpaired WAV are listed and do not stop the
//! run; a directory where nothing can be read fails with a clear line.

use std::path::{Path, PathBuf};

use crate::common::{dyad_output, fixtures, repo};

/// A small synthetic set: 2 conversations of 16 s and one 4 s BEAT clip.
fn synth(dir: &Path) {
    fixtures::synth(
        dir,
        &[
            "--pairs",
            "2",
            "--seconds",
            "16",
            "--beat-clips",
            "1",
            "--beat-seconds",
            "4",
        ],
    );
}

fn find(dir: &Path, ends: &str) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with(ends))
        .unwrap_or_else(|| panic!("no file ending in {ends} in {}", dir.display()))
}

/// Copies conversation `scenario` (persons in file-name order as A, B) into `dst` as
/// `<name>.{a,b}.{bvh,wav}`.
fn copy_pair(src: &Path, scenario: &str, dst: &Path, name: &str) {
    let bvhs = src.join("interact/bvhs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&bvhs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(&format!("_{scenario}.bvh")))
        .collect();
    files.sort();
    assert_eq!(files.len(), 2, "two persons of {scenario}");
    for (tag, bvh) in ["a", "b"].iter().zip(&files) {
        let stem = bvh.file_stem().unwrap().to_str().unwrap();
        let wav = src.join("interact/wav").join(format!("{stem}.wav"));
        std::fs::copy(bvh, dst.join(format!("{name}.{tag}.bvh"))).unwrap();
        std::fs::copy(wav, dst.join(format!("{name}.{tag}.wav"))).unwrap();
    }
}

fn copy_single(src: &Path, dst: &Path, name: &str) {
    let speaker = src.join("beat/1");
    std::fs::copy(find(&speaker, ".bvh"), dst.join(format!("{name}.bvh"))).unwrap();
    std::fs::copy(find(&speaker, ".wav"), dst.join(format!("{name}.wav"))).unwrap();
}

#[test]
fn scores_what_it_can_and_lists_the_unreadable_bvh_and_the_unpaired_wav() {
    let tmp = tempfile::tempdir().unwrap();
    let (src, reference, generated) = (
        tmp.path().join("synth"),
        tmp.path().join("reference"),
        tmp.path().join("generated"),
    );
    synth(&src);
    for d in [&reference, &generated] {
        std::fs::create_dir_all(d).unwrap();
    }
    copy_pair(&src, "s001", &reference, "talk1");
    copy_pair(&src, "s002", &reference, "talk2");
    copy_single(&src, &reference, "solo");
    // Generated: the other conversation under talk1's name (so FPD/FDD are not 0), a
    // broken talk2, the single clip, and a WAV with no BVH.
    copy_pair(&src, "s002", &generated, "talk1");
    copy_pair(&src, "s001", &generated, "talk2");
    std::fs::write(
        generated.join("talk2.b.bvh"),
        "HIERARCHY\nROOT Hips\n{ garbage",
    )
    .unwrap();
    copy_single(&src, &generated, "solo");
    std::fs::copy(reference.join("talk1.a.wav"), generated.join("stray.wav")).unwrap();

    let json = tmp.path().join("scores.json");
    let out = dyad_output(&[
        "metrics",
        "--reference",
        reference.to_str().unwrap(),
        "--generated",
        generated.to_str().unwrap(),
        "-o",
        json.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("scored 2 generated clip(s)"), "{stdout}");
    assert!(
        stdout.contains("talk2.b.bvh: cannot read the motion"),
        "{stdout}"
    );
    assert!(stdout.contains("stray.wav: no motion for it"), "{stdout}");
    assert!(stdout.contains("stray.bvh is missing"), "{stdout}");

    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let metrics = &v["scores"]["metrics"];
    for key in [
        "fpd",
        "ba",
        "div",
        "dyn",
        "foot_slid",
        "fdd",
        "interaction_div",
    ] {
        let x = metrics[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {metrics}"));
        assert!(x.is_finite() && x >= 0.0, "{key} = {x}");
    }
    // A different conversation is measurably far in pose and interaction; BA is a score.
    assert!(metrics["fpd"].as_f64().unwrap() > 1e-4, "{metrics}");
    assert!(metrics["fdd"].as_f64().unwrap() > 1e-2, "{metrics}");
    assert!(metrics["ba"].as_f64().unwrap() <= 1.0);
    let problems = v["generated_problems"].as_array().unwrap();
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert!(v["reference_problems"].as_array().unwrap().is_empty());
    assert_eq!(v["only_reference"], serde_json::json!(["talk2"]));
    // Per-clip values: the single clip against itself has FPD 0 (up to the rounding of the
    // covariance square root, about 1e-6 m^2 on the synthetic clip).
    let clips = v["scores"]["clips"].as_array().unwrap();
    let solo = clips.iter().find(|c| c["name"] == "solo").unwrap();
    assert!(
        solo["metrics"]["fpd"].as_f64().unwrap().abs() < 1e-5,
        "{solo}"
    );
    assert_eq!(
        solo["frames"], 120,
        "4 s at 120 fps become 120 frames at 30 fps"
    );
}

#[test]
fn fails_with_a_clear_line_when_nothing_can_be_scored() {
    let tmp = tempfile::tempdir().unwrap();
    let (reference, generated) = (tmp.path().join("r"), tmp.path().join("g"));
    std::fs::create_dir_all(&reference).unwrap();
    std::fs::create_dir_all(&generated).unwrap();
    std::fs::write(generated.join("x.bvh"), "not a bvh").unwrap();
    std::fs::write(generated.join("x.wav"), "not a wav").unwrap();
    let out = dyad_output(&[
        "metrics",
        "--reference",
        reference.to_str().unwrap(),
        "--generated",
        generated.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("nothing could be scored"), "{stderr}");
    assert!(stdout.contains("x.bvh: cannot read the motion"), "{stdout}");
    // A missing directory names the flag.
    let out = dyad_output(&[
        "metrics",
        "--reference",
        "/nonexistent/r",
        "--generated",
        "/tmp",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--reference /nonexistent/r"));
}

/// A results file with every Table 3 metric at `base` (+ a GT block when asked).
fn results_file(path: &Path, system: &str, base: f64, gt: bool) {
    use dyad_eval::Metric;
    use dyad_eval::results::{SystemResults, Task};
    use dyad_eval::score::Scores;
    use std::collections::BTreeMap;
    let scores = |v: f64| Scores {
        metrics: Metric::ALL
            .iter()
            .filter(|m| **m != Metric::InfTime)
            .map(|m| (*m, v))
            .collect::<BTreeMap<_, _>>(),
        skipped: BTreeMap::new(),
        clips: vec![],
        generated_clips: 1,
        reference_clips: 1,
    };
    let reps = [scores(base), scores(base + 0.1), scores(base + 0.2)];
    let r = SystemResults::from_replications(
        system,
        Task::TwoPerson,
        "test",
        &[0, 1, 2],
        &reps,
        gt.then(|| scores(0.5)).as_ref(),
        None,
    )
    .unwrap();
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    r.write(path).unwrap();
}

#[test]
fn table_renders_the_shipped_table_3_from_results_files() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let runs = root.join("runs/eval/two_person");
    results_file(&runs.join("lda/results.json"), "lda", 3.0, false);
    results_file(&runs.join("ours/results.json"), "ours", 1.0, true);
    let def = repo().join("experiments/tables/table3.toml");
    let out_dir = root.join("tables");
    let args = [
        "table",
        def.to_str().unwrap(),
        "--results-root",
        root.to_str().unwrap(),
        "-o",
        out_dir.to_str().unwrap(),
    ];
    // LDA-dual has no results yet: the error names the row and the file.
    let out = dyad_output(&args);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("row `LDA-dual`") && stderr.contains("lda_dual/results.json"),
        "{stderr}"
    );
    results_file(&runs.join("lda_dual/results.json"), "lda_dual", 2.0, false);
    let out = dyad_output(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("| Ours | **1.10 ± 0.25** |"), "{stdout}");
    assert!(stdout.contains("| GT | 0.50 ± 0.00 |"), "{stdout}");
    assert!(
        stdout.contains("Published numbers (quoted from It Takes Two"),
        "{stdout}"
    );
    for ext in ["md", "csv", "tex", "paper.csv"] {
        assert!(
            out_dir.join(format!("table3.{ext}")).is_file(),
            "table3.{ext}"
        );
    }
}
