//! Hand-made results: one ordering that holds, one reversed, one undecided, and a battery
//! column the paper does not report.

use super::*;
use crate::metric::Metric;
use crate::table::{Cell, TableDef};
use std::path::Path;

const DEF: &str = r#"
title = "t"
reference = "Full"
[[groups]]
metrics = ["fpd", "ba", "fdd"]
[[groups]]
metrics = ["jerk_p50"]
ratio = true
[[rows]]
label = "w/o traj."
results = ["a0.json", "a1.json", "a2.json", "a3.json", "a4.json"]
[[rows]]
label = "Full"
results = ["f0.json", "f1.json", "f2.json", "f3.json", "f4.json"]
[[rows]]
label = "GT"
results = "f0.json"
ground_truth = true
[paper]
source = "p"
[[paper.rows]]
label = "w/o traj."
values = { fpd = 103.49, ba = 0.41, fdd = 181.95 }
[[paper.rows]]
label = "Full"
values = { fpd = 47.74, ba = 0.63, fdd = 117.88 }
"#;

fn row(label: &str, runs: Vec<Vec<Option<f64>>>, ground_truth: bool) -> Row {
    let cols = runs[0].len();
    Row {
        label: label.into(),
        ground_truth,
        cells: (0..cols)
            .map(|c| {
                Some(Cell {
                    mean: runs.iter().filter_map(|r| r[c]).sum::<f64>() / runs.len() as f64,
                    ci95: 0.0,
                })
            })
            .collect(),
        sources: (0..runs.len())
            .map(|i| format!("{label}-{i}.json").into())
            .collect(),
        missing: Vec::new(),
        seeds: 3 * runs.len(),
        runs,
        inference_time: None,
    }
}

/// Columns: fpd (lower), ba (higher), fdd (lower), jerk_p50 / GT (ratio, closest to 1).
fn table() -> Table {
    let def = TableDef::parse(DEF, Path::new("t.toml")).unwrap();
    let columns = def.column_specs();
    // Full: FPD about 1, BA 0.50, FDD 10, jerk ratio about 1.
    let full = [
        [1.0, 0.50, 10.0, 1.1],
        [1.1, 0.52, 12.0, 0.9],
        [0.9, 0.49, 9.0, 1.0],
        [1.0, 0.51, 11.0, 1.2],
        [1.05, 0.50, 10.0, 1.0],
    ];
    // The ablation: FPD about 1 higher in every seed (the paper's ordering holds); BA 0.1
    // higher in every seed (the paper has Full higher: reversed); FDD +-3 around Full's
    // (undecided); jerk ratio about 5 (Full better, a column the paper does not report).
    let ablation = [
        [2.0, 0.60, 13.0, 5.0],
        [2.2, 0.61, 9.0, 4.0],
        [1.9, 0.58, 12.0, 6.0],
        [2.1, 0.62, 8.0, 5.5],
        [2.0, 0.59, 10.5, 4.5],
    ];
    let runs = |v: &[[f64; 4]]| {
        v.iter()
            .map(|r| r.iter().map(|&x| Some(x)).collect())
            .collect()
    };
    let rows = vec![
        row("w/o traj.", runs(&ablation), false),
        row("Full", runs(&full), false),
        row(
            "GT",
            vec![vec![Some(0.0), Some(0.6), Some(0.0), Some(1.0)]],
            true,
        ),
    ];
    Table { def, columns, rows }
}

#[test]
fn one_ordering_holds_one_is_reversed_one_undecided() {
    let t = table();
    let got = compare(&t);
    assert_eq!(got.len(), 4);
    let by = |m: Metric| got.iter().find(|c| c.column.metric == m).unwrap();

    let fpd = by(Metric::Fpd);
    assert_eq!(fpd.paper, Some((103.49, 47.74)));
    assert_eq!(fpd.paper_sign, Some(1.0));
    // Advantages: row - Full per seed = 1.0, 1.1, 1.0, 1.1, 0.95; mean 1.03.
    assert_eq!(fpd.advantages.len(), 5);
    assert!((fpd.mean - 1.03).abs() < 1e-9, "{}", fpd.mean);
    let (lo, hi) = fpd.ci.unwrap();
    assert!(lo >= 0.95 && hi <= 1.1 && lo < hi, "{lo} {hi}");
    assert_eq!(fpd.verdict, Verdict::Holds);

    let ba = by(Metric::Ba);
    // Higher is better: Full - row = -0.1 each seed, the paper has Full ahead.
    assert!((ba.mean + 0.096).abs() < 1e-9, "{}", ba.mean);
    assert_eq!(ba.verdict, Verdict::Reversed);

    let fdd = by(Metric::Fdd);
    assert_eq!(fdd.verdict, Verdict::Undecided);
    let (lo, hi) = fdd.ci.unwrap();
    assert!(lo < 0.0 && hi > 0.0, "{lo} {hi}");

    // The ratio column: distance to 1, no paper ordering; Full is closer in every seed.
    let jerk = by(Metric::JerkP50);
    assert!(jerk.column.ratio && jerk.paper.is_none() && jerk.paper_sign.is_none());
    // |row - 1| - |Full - 1| = 3.9, 2.9, 5.0, 4.3, 3.5.
    assert!((jerk.mean - 3.92).abs() < 1e-9, "{}", jerk.mean);
    assert_eq!(jerk.verdict, Verdict::Holds);

    let md = crate::table::render::markdown(&t);
    assert!(
        md.contains("The paper's orderings: 1 hold, 1 reversed, 1 undecided (of 3)."),
        "{md}"
    );
    assert!(
        md.contains("| FPD: Full better than w/o traj. (47.740 vs 103.490) | 5 |"),
        "{md}"
    );
    assert!(md.contains("reference better"), "{md}");
}

#[test]
fn two_paired_seeds_print_their_ci_but_decide_nothing() {
    // Keep 2 of the 5 seeds: the FPD advantages 1.0 and 1.1 would exclude 0, but two seeds
    // of the same sign are no evidence (module docs).
    let mut t = table();
    for r in &mut t.rows {
        if !r.ground_truth {
            r.runs.truncate(2);
        }
    }
    let got = compare(&t);
    let fpd = got.iter().find(|c| c.column.metric == Metric::Fpd).unwrap();
    assert_eq!(fpd.advantages.len(), 2);
    let (lo, hi) = fpd.ci.unwrap();
    assert!(lo > 0.0 && hi > lo, "{lo} {hi}");
    assert!(
        got.iter().all(|c| c.verdict == Verdict::Undecided),
        "{got:?}"
    );
}

#[test]
fn the_bootstrap_ci_of_known_samples() {
    assert_eq!(bootstrap_ci(&[2.0]), None);
    assert_eq!(bootstrap_ci(&[1.0, 1.0, 1.0]), Some((1.0, 1.0)));
    // Two values: the resample means are -1, 0 and 1 (with probabilities 1/4, 1/2, 1/4), so
    // the 2.5 % and 97.5 % points are the extremes.
    assert_eq!(bootstrap_ci(&[-1.0, 1.0]), Some((-1.0, 1.0)));
    // Deterministic: the same values give the same CI.
    let v = [0.3, -0.1, 0.8, 0.2, 0.5];
    assert_eq!(bootstrap_ci(&v), bootstrap_ci(&v));
    let (lo, hi) = bootstrap_ci(&v).unwrap();
    assert!(lo > -0.1 && hi < 0.8 && lo < 0.34 && hi > 0.34, "{lo} {hi}");
}

#[test]
fn verdicts_follow_the_paper_sign_and_one_seed_is_undecided() {
    assert_eq!(verdict(Some((0.1, 0.5)), 1.0), Verdict::Holds);
    assert_eq!(verdict(Some((0.1, 0.5)), -1.0), Verdict::Reversed);
    assert_eq!(verdict(Some((-0.5, -0.1)), -1.0), Verdict::Holds);
    assert_eq!(verdict(Some((-0.1, 0.5)), 1.0), Verdict::Undecided);
    assert_eq!(verdict(None, 1.0), Verdict::Undecided);
}

#[test]
fn the_definition_names_a_missing_reference_and_unpaired_rows() {
    let missing = DEF.replace("reference = \"Full\"", "reference = \"Ful\"");
    let err = TableDef::parse(&missing, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("`reference`") && err.contains("Ful"), "{err}");
    let unpaired = DEF.replace(
        "results = [\"a0.json\", \"a1.json\", \"a2.json\", \"a3.json\", \"a4.json\"]",
        "results = [\"a0.json\", \"a1.json\"]",
    );
    let err = TableDef::parse(&unpaired, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("w/o traj.") && err.contains("2 results files"),
        "{err}"
    );
}
