//! `dyad table --partial`: a benchmark still running, rendered from the seeds done.

use std::path::Path;

use dyad_eval::table::{TableDef, TableError, load, load_partial, render};

use crate::results;

#[test]
fn a_partial_table_leaves_out_the_runs_not_there_yet_and_pairs_the_seeds_both_rows_have() {
    let tmp = tempfile::tempdir().unwrap();
    // Full has seeds 0, 1, 2; the ablation only 0 and 2 so far (FPD 10/12/17 against 11/20).
    for (config, fpds) in [
        ("full", [Some(10.0), Some(12.0), Some(17.0)]),
        ("abl", [Some(11.0), None, Some(20.0)]),
    ] {
        for (k, fpd) in fpds.into_iter().enumerate() {
            let Some(fpd) = fpd else { continue };
            let dir = tmp.path().join(format!("{config}/seed-{k}"));
            std::fs::create_dir_all(&dir).unwrap();
            results(config, fpd, 0.5, 100.0, Some((0.0, 0.9, 0.0)))
                .write(&dir.join("results.json"))
                .unwrap();
        }
    }
    let def = r#"
title = "Partial"
reference = "Full"
[[groups]]
metrics = ["fpd"]
[[rows]]
label = "Abl"
results = ["abl/seed-0/results.json", "abl/seed-1/results.json", "abl/seed-2/results.json"]
[[rows]]
label = "Full"
results = ["full/seed-0/results.json", "full/seed-1/results.json", "full/seed-2/results.json"]
[[rows]]
label = "Later"
results = ["later/seed-0/results.json", "later/seed-1/results.json", "later/seed-2/results.json"]
"#;
    let parse = || TableDef::parse(def, Path::new("t.toml")).unwrap();
    // Without --partial a missing file is refused.
    assert!(matches!(
        load(parse(), tmp.path()).unwrap_err(),
        TableError::MissingResults { .. }
    ));
    let table = load_partial(parse(), tmp.path()).unwrap();
    let abl = &table.rows[0];
    assert_eq!((abl.sources.len(), abl.missing.len()), (2, 1));
    assert!(abl.missing[0].ends_with("abl/seed-1/results.json"));
    // The cell is over the runs that exist: (11 + 20) / 2.
    assert!((abl.cells[0].unwrap().mean - 15.5).abs() < 1e-12);
    // Seed 1 stays in its place: run 1 is empty, run 2 is seed 2's.
    assert_eq!(abl.runs[1], vec![None]);
    assert_eq!(abl.runs[2], vec![Some(20.0)]);
    // Paired against Full on seeds 0 and 2 only: advantages 11 - 10 and 20 - 17 (lower FPD
    // is better, so positive = Full better).
    let comparisons = dyad_eval::table::paired::compare(&table);
    let fpd = comparisons.iter().find(|c| c.row == "Abl").unwrap();
    assert_eq!(fpd.advantages, vec![1.0, 3.0]);
    // A row with no file yet is kept, empty, and said so.
    assert!(table.rows[2].cells[0].is_none());
    let md = render::markdown(&table);
    assert!(
        md.contains("Abl 2 runs x 2 seeds, 1 of 3 runs missing"),
        "{md}"
    );
    assert!(md.contains("Later no run yet, 3 of 3 runs missing"), "{md}");
}
