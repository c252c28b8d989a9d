//! Tables from small hand-made results files: bold best values (GT excluded), arrows, mean ±
//! CI, the GT row, the paper block kept apart, the three formats, and errors that name the row
//! and the path. Also checks that every shipped definition in `experiments/tables/` parses.

use std::collections::BTreeMap;
use std::path::Path;

use dyad_eval::Metric;
use dyad_eval::results::{GroundTruth, MetricSummary, SystemResults, Task};
use dyad_eval::score::{ClipScores, Scores};
use dyad_eval::table::{TableDef, TableError, load, render};

mod partial;

fn summary(mean: f64, ci95: f64) -> MetricSummary {
    MetricSummary {
        mean,
        ci95,
        values: vec![mean - ci95, mean + ci95],
    }
}

fn results(
    system: &str,
    fpd: f64,
    ba: f64,
    fdd: f64,
    gt: Option<(f64, f64, f64)>,
) -> SystemResults {
    let metrics = |fpd: f64, ba: f64, fdd: f64, ci: f64| {
        BTreeMap::from([
            (Metric::Fpd, summary(fpd, ci)),
            (Metric::Ba, summary(ba, ci / 100.0)),
            (Metric::Fdd, summary(fdd, ci)),
        ])
    };
    SystemResults {
        format: "dyad-eval-results".into(),
        version: 1,
        system: system.into(),
        task: Task::TwoPerson,
        split: "test".into(),
        seeds: vec![0, 1],
        metrics: metrics(fpd, ba, fdd, 1.5),
        clips: vec![],
        ground_truth: gt.map(|(f, b, d)| GroundTruth {
            metrics: metrics(f, b, d, 0.0),
            clips: vec![],
        }),
        inference_time: None,
        skipped: BTreeMap::new(),
        ratios: BTreeMap::new(),
        probes: None,
    }
}

const DEF: &str = r#"
title = "Two-person benchmark"
[[groups]]
label = "Motion Quality"
metrics = ["fpd", "ba"]
[[groups]]
label = "Interaction"
metrics = ["fdd", "interaction_div"]
[[rows]]
label = "LDA"
results = "lda/results.json"
[[rows]]
label = "Ours"
results = "ours/results.json"
[[rows]]
label = "GT"
results = "ours/results.json"
ground_truth = true
[paper]
source = "the paper, Table 3"
[[paper.rows]]
label = "Ours (paper)"
values = { fpd = 47.74, ba = 0.63, fdd = 117.88 }
"#;

fn write_results(root: &Path) {
    for (dir, r) in [
        ("lda", results("lda", 89.4, 0.70, 583.0, None)),
        // GT is better than everything; it must not take the bold.
        (
            "ours",
            results("ours", 47.7, 0.63, 117.9, Some((0.0, 0.9, 0.0))),
        ),
    ] {
        std::fs::create_dir_all(root.join(dir)).unwrap();
        r.write(&root.join(dir).join("results.json")).unwrap();
    }
}

#[test]
fn renders_bold_best_arrows_ci_gt_and_a_separate_paper_block() {
    let tmp = tempfile::tempdir().unwrap();
    write_results(tmp.path());
    let def = TableDef::parse(DEF, Path::new("t.toml")).unwrap();
    let table = load(def, tmp.path()).unwrap();
    let md = render::markdown(&table);
    // Header: arrows per direction.
    assert!(md.contains("| | FPD ↓ | BA ↑ | FDD ↓ | Div. ↑ |"), "{md}");
    // Lower FPD/FDD: Ours is best; higher BA: LDA; GT (better still) never bold.
    assert!(
        md.contains("| LDA | 89.40 ± 1.50 | **0.70 ± 0.01** | 583.00 ± 1.50 | – |"),
        "{md}"
    );
    assert!(
        md.contains("| Ours | **47.70 ± 1.50** | 0.63 ± 0.01 | **117.90 ± 1.50** | – |"),
        "{md}"
    );
    assert!(
        md.contains("| GT | 0.00 ± 0.00 | 0.90 ± 0.00 | 0.00 ± 0.00 | – |"),
        "{md}"
    );
    // The paper block comes after our rows, under its own heading.
    let block = md
        .find("Published numbers (quoted from the paper, Table 3")
        .expect(&md);
    assert!(md.find("| GT |").unwrap() < block);
    assert!(
        md[block..].contains("| Ours (paper) | 47.74 | 0.63 | 117.88 | – |"),
        "{md}"
    );
    assert!(!md[..block].contains("47.74"));

    let csv = render::csv(&table);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "row,ground_truth,seeds,fpd_mean,fpd_ci95,ba_mean,ba_ci95,fdd_mean,fdd_ci95,interaction_div_mean,interaction_div_ci95,results"
    );
    assert!(
        lines[1].starts_with("LDA,false,2,89.4,1.5,0.7,0.015,583,1.5,,,"),
        "{csv}"
    );
    assert!(lines[3].starts_with("GT,true,1,0,0,"), "{csv}");
    assert!(
        !csv.contains("47.74"),
        "the paper's numbers are not in our CSV"
    );
    let paper = render::paper_csv(&table).unwrap();
    assert_eq!(
        paper.lines().nth(1),
        Some("Ours (paper),47.74,0.63,117.88,")
    );

    let tex = render::latex(&table);
    assert!(
        tex.contains("\\multicolumn{2}{c|}{Motion Quality} & \\multicolumn{2}{c}{Interaction}"),
        "{tex}"
    );
    assert!(
        tex.contains("FPD$\\downarrow$ & BA$\\uparrow$ & FDD$\\downarrow$ & Div.$\\uparrow$ \\\\"),
        "{tex}"
    );
    assert!(tex.contains("Ours & \\textbf{47.70 $\\pm$ 1.50}"), "{tex}");
    assert!(
        tex.contains("Published numbers quoted from the paper, Table 3"),
        "{tex}"
    );

    let out = tmp.path().join("out");
    let files = render::write_all(&table, &out).unwrap();
    assert_eq!(files.len(), 4);
    for f in files {
        assert!(f.is_file(), "{}", f.display());
    }
}

#[test]
fn a_row_of_several_runs_shows_the_mean_and_ci_over_the_runs_means() {
    let tmp = tempfile::tempdir().unwrap();
    // Three training runs of one config; FPD means 10, 12, 17 (each over 2 generation seeds).
    for (k, fpd) in [10.0, 12.0, 17.0].into_iter().enumerate() {
        let dir = tmp.path().join(format!("full/seed-{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        results("full", fpd, 0.5, 100.0 + k as f64, Some((0.0, 0.9, 0.0)))
            .write(&dir.join("results.json"))
            .unwrap();
    }
    let def = r#"
title = "Pooled"
[[groups]]
metrics = ["fpd", "fdd"]
[[rows]]
label = "Full"
results = ["full/seed-0/results.json", "full/seed-1/results.json", "full/seed-2/results.json"]
[[rows]]
label = "GT"
results = ["full/seed-0/results.json", "full/seed-1/results.json"]
ground_truth = true
"#;
    let table = load(
        TableDef::parse(def, Path::new("t.toml")).unwrap(),
        tmp.path(),
    )
    .unwrap();
    let fpd = table.rows[0].cells[0].unwrap();
    // Mean 13, sample sd sqrt(13), t(0.975, 2) = 4.303 (the table in results.rs; scipy says
    // 4.30265): CI = 4.303 * sqrt(13) / sqrt(3).
    assert!((fpd.mean - 13.0).abs() < 1e-12, "{fpd:?}");
    assert!(
        (fpd.ci95 - 4.303 * 13f64.sqrt() / 3f64.sqrt()).abs() < 1e-9,
        "{fpd:?}"
    );
    assert_eq!((table.rows[0].seeds, table.rows[0].sources.len()), (6, 3));
    let gt = table.rows[1].cells[0].unwrap();
    assert_eq!((gt.mean, gt.ci95), (0.0, 0.0));
    let md = render::markdown(&table);
    assert!(md.contains("Full 3 runs x 2 seeds"), "{md}");
    assert!(md.contains("over the runs' means"), "{md}");
    let csv = render::csv(&table);
    assert!(csv.contains("full/seed-0/results.json;"), "{csv}");
    // An empty list is refused with the row named.
    let empty =
        "title = \"t\"\n[[groups]]\nmetrics = [\"fpd\"]\n[[rows]]\nlabel = \"X\"\nresults = []\n";
    let err = TableDef::parse(empty, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("row `X` names no results file"), "{err}");
}

#[test]
fn a_missing_results_file_names_the_row_and_the_path() {
    let tmp = tempfile::tempdir().unwrap();
    write_results(tmp.path());
    std::fs::remove_file(tmp.path().join("lda/results.json")).unwrap();
    let def = TableDef::parse(DEF, Path::new("t.toml")).unwrap();
    let err = load(def, tmp.path()).unwrap_err();
    assert!(matches!(err, TableError::MissingResults { .. }));
    let msg = err.to_string();
    assert!(msg.contains("row `LDA`"), "{msg}");
    assert!(
        msg.contains(&tmp.path().join("lda/results.json").display().to_string()),
        "{msg}"
    );
}

#[test]
fn a_gt_row_needs_a_ground_truth_block_and_bad_files_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_results(tmp.path());
    // Ours without its GT block.
    results("ours", 47.7, 0.63, 117.9, None)
        .write(&tmp.path().join("ours/results.json"))
        .unwrap();
    let def = TableDef::parse(DEF, Path::new("t.toml")).unwrap();
    let err = load(def.clone(), tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("row `GT`") && err.contains("no ground-truth block"),
        "{err}"
    );
    std::fs::write(tmp.path().join("lda/results.json"), "{ not json").unwrap();
    let err = load(def, tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains("row `LDA`") && err.contains("lda/results.json"),
        "{err}"
    );
}

#[test]
fn definitions_reject_unknown_keys_metrics_and_stray_paper_values() {
    let bad_key = DEF.replace("title =", "titel = \"x\"\ntitle =");
    let err = TableDef::parse(&bad_key, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("titel"), "{err}");
    let bad_metric = DEF.replace("\"fpd\", \"ba\"", "\"fpd\", \"fid\"");
    let err = TableDef::parse(&bad_metric, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("fid"), "{err}");
    let stray = DEF.replace("fdd = 117.88", "fdd = 117.88, dyn = 6.5");
    let err = TableDef::parse(&stray, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("dyn") && err.contains("not a column"), "{err}");
}

#[test]
fn every_shipped_table_definition_parses_with_the_papers_layout() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/tables");
    let read = |name: &str| TableDef::read(&dir.join(name)).unwrap();
    // Every definition in the folder parses (the synthetic-benchmark ones included), and the
    // synthetic Table 5 keeps the paper's rows in the paper's order.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            TableDef::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
    let s5 = read("synth_table5.toml");
    assert_eq!(
        s5.rows.iter().map(|r| r.label.as_str()).collect::<Vec<_>>(),
        [
            "w/o ref.Mot.",
            "w/o traj.",
            "w/o SCT",
            "w/o blending",
            "Full",
            "GT"
        ]
    );
    let labels = |d: &TableDef| d.rows.iter().map(|r| r.label.clone()).collect::<Vec<_>>();
    let t2 = read("table2.toml");
    assert_eq!(
        t2.columns(),
        [
            Metric::Fpd,
            Metric::Ba,
            Metric::BaGain,
            Metric::Div,
            Metric::FootSlid,
            Metric::InfTime
        ]
    );
    let t3 = read("table3.toml");
    assert_eq!(labels(&t3), ["LDA", "LDA-dual", "Ours", "GT"]);
    assert_eq!(
        t3.columns(),
        [
            Metric::Fpd,
            Metric::Ba,
            Metric::BaGain,
            Metric::Div,
            Metric::Dyn,
            Metric::FootSlid,
            Metric::Fdd,
            Metric::InteractionDiv
        ]
    );
    let t4 = read("table4.toml");
    assert_eq!(labels(&t4)[..2], ["Ours w/o audio", "Ours with audio"]);
    assert_eq!(
        t4.columns(),
        [
            Metric::Fpd,
            Metric::Div,
            Metric::FootSlid,
            Metric::Fdd,
            Metric::InteractionDiv
        ]
    );
    let t5 = read("table5.toml");
    assert_eq!(
        labels(&t5)[..5],
        [
            "w/o ref.Mot.",
            "w/o traj.",
            "w/o SCT",
            "w/o blending",
            "Full"
        ]
    );
    assert_eq!(
        t5.columns(),
        [
            Metric::Fpd,
            Metric::Ba,
            Metric::BaGain,
            Metric::Div,
            Metric::FootSlid,
            Metric::Fdd,
            Metric::InteractionDiv
        ]
    );
    assert!(read("table5_extra.toml").paper.is_none());
    // The battery's layout: values, then the headline figures as ratios to the ground truth.
    let q = read("quality.toml");
    let specs = q.column_specs();
    assert!(
        specs
            .iter()
            .any(|c| c.metric == Metric::JerkP50 && !c.ratio)
    );
    assert!(specs.iter().any(|c| c.metric == Metric::JerkP50 && c.ratio));
    assert_eq!(
        read("quality_quickstart.toml").column_specs(),
        specs,
        "one layout for the benchmark and the quickstart"
    );
    // The paper's Full row of Table 5 is its Ours row of Table 3.
    let full = &t5.paper.as_ref().unwrap().rows[4].values;
    let ours = &t3.paper.as_ref().unwrap().rows[4].values;
    assert_eq!(full[&Metric::Fpd], ours[&Metric::Fpd]);
    assert_eq!(full[&Metric::Fdd], ours[&Metric::Fdd]);
}

#[test]
fn results_aggregate_seeds_with_ci_and_round_trip() {
    let scores = |fpd: f64| Scores {
        metrics: BTreeMap::from([(Metric::Fpd, fpd)]),
        skipped: BTreeMap::new(),
        clips: vec![ClipScores {
            name: "c".into(),
            persons: 2,
            frames: 90,
            metrics: BTreeMap::from([(Metric::Fpd, fpd)]),
        }],
        generated_clips: 1,
        reference_clips: 1,
    };
    let reps = [scores(1.0), scores(2.0), scores(3.0)];
    let r = SystemResults::from_replications(
        "ours",
        Task::TwoPerson,
        "test",
        &[0, 1, 2],
        &reps,
        Some(&scores(0.0)),
        None,
    )
    .unwrap();
    let fpd = &r.metrics[&Metric::Fpd];
    assert_eq!(fpd.values, [1.0, 2.0, 3.0]);
    assert!((fpd.mean - 2.0).abs() < 1e-12);
    assert!((fpd.ci95 - 4.303 / 3f64.sqrt()).abs() < 1e-9);
    assert_eq!(r.clips.len(), 3);
    assert_eq!(r.clips[2].seed, 2);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("results.json");
    r.write(&path).unwrap();
    assert_eq!(SystemResults::read(&path).unwrap(), r);
    // One seed per replication.
    assert!(
        SystemResults::from_replications("x", Task::Single, "test", &[0], &reps, None, None)
            .is_err()
    );
    assert!(r.skipped.is_empty(), "nothing skipped: {:?}", r.skipped);
}

#[test]
fn results_name_what_a_seed_could_not_compute() {
    let scores = |slid: Option<f64>| {
        let mut s = Scores {
            metrics: BTreeMap::from([(Metric::Fpd, 1.0)]),
            skipped: BTreeMap::from([(Metric::InfTime, "timed by the generator".into())]),
            clips: vec![],
            generated_clips: 1,
            reference_clips: 1,
        };
        match slid {
            Some(v) => {
                s.metrics.insert(Metric::FootSlid, v);
            }
            None => {
                s.skipped.insert(Metric::FootSlid, "no contact".into());
            }
        }
        s
    };
    let some = [scores(Some(0.01)), scores(None)];
    let r =
        SystemResults::from_replications("x", Task::TwoPerson, "test", &[0, 1], &some, None, None)
            .unwrap();
    assert_eq!(r.metrics[&Metric::FootSlid].values, [0.01]);
    assert_eq!(
        r.skipped,
        BTreeMap::from([(Metric::FootSlid, "no contact (1 of 2 seeds)".to_string())]),
        "Inf.Time is timed, not skipped"
    );
    let all = [scores(None), scores(None)];
    let r =
        SystemResults::from_replications("x", Task::TwoPerson, "test", &[0, 1], &all, None, None)
            .unwrap();
    assert!(!r.metrics.contains_key(&Metric::FootSlid));
    assert_eq!(r.skipped[&Metric::FootSlid], "no contact");
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("results.json");
    r.write(&path).unwrap();
    assert_eq!(SystemResults::read(&path).unwrap(), r);
}

#[test]
fn battery_columns_bold_the_value_closest_to_the_ground_truth_and_ratio_groups_read_ratios() {
    // Two systems: jerk 400 (a jittering one) and 0.6; the ground truth's is 0.8. Their
    // ratios are in the files' `ratios` block.
    let tmp = tempfile::tempdir().unwrap();
    let file = |name: &str, jerk: f64, with_gt: bool| {
        let mut r = results(name, 1.0, 0.5, 1.0, with_gt.then_some((0.0, 0.5, 0.0)));
        r.version = 2;
        r.metrics.insert(Metric::JerkP50, summary(jerk, 1.0));
        r.ratios.insert(Metric::JerkP50, summary(jerk / 0.8, 0.1));
        if let Some(g) = r.ground_truth.as_mut() {
            g.metrics.insert(Metric::JerkP50, summary(0.8, 0.0));
        }
        let path = tmp.path().join(format!("{name}.json"));
        r.write(&path).unwrap();
        path
    };
    let (jitter, smooth) = (file("jitter", 400.0, true), file("smooth", 0.6, false));
    let def = format!(
        r#"
title = "Quality"
[[groups]]
label = "Jitter"
metrics = ["jerk_p50"]
[[groups]]
label = "Jitter / GT"
metrics = ["jerk_p50"]
ratio = true
[[rows]]
label = "Jitter"
results = "{}"
[[rows]]
label = "Smooth"
results = "{}"
[[rows]]
label = "GT"
results = "{}"
ground_truth = true
"#,
        jitter.display(),
        smooth.display(),
        jitter.display()
    );
    let table = load(
        TableDef::parse(&def, Path::new("q.toml")).unwrap(),
        tmp.path(),
    )
    .unwrap();
    let md = render::markdown(&table);
    // 0.6 is closer to 0.8 than 400 is: bold; its ratio 0.75 is closer to 1 than 500.
    assert!(
        md.contains("| Jitter | 400.0 ± 1.0 | 500.00 ± 0.10 |"),
        "{md}"
    );
    assert!(
        md.contains("| Smooth | **0.6 ± 1.0** | **0.75 ± 0.10** |"),
        "{md}"
    );
    assert!(md.contains("| GT | 0.8 ± 0.0 | 1.00 ± 0.00 |"), "{md}");
    assert!(md.contains("Jerk p50 / GT ≈"), "{md}");
    assert!(md.contains("≈ closest to the ground truth"), "{md}");
    let csv = render::csv(&table);
    assert!(csv.contains("jerk_p50_ratio_mean"), "{csv}");
    // The same metric twice as a value is an error; as value and ratio it is not.
    let twice = def.replace("ratio = true", "");
    let err = TableDef::parse(&twice, Path::new("q.toml")).unwrap_err();
    assert!(err.to_string().contains("appears twice"), "{err}");
}
