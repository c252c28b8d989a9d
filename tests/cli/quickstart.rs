//! `dyad quickstart` end to end (a few training steps, one evaluation seed): its final
//! headline table shows BA_gain and the quality battery's headline figures beside the ground
//! truth, and the ground truth's row reads the couplings of the synthetic generator (issue 22).

use crate::common::{dyad_serial, json, succeeded};

/// The cells of the Markdown table row that starts with `| {label} |` after `header`.
fn row<'a>(table: &'a str, header: &str, label: &str) -> Vec<&'a str> {
    let at = table
        .find(header)
        .unwrap_or_else(|| panic!("no headline table {header:?} in:\n{table}"));
    let line = table[at..]
        .lines()
        .find(|l| l.starts_with(&format!("| {label} |")))
        .unwrap_or_else(|| panic!("no {label} row under the headline table:\n{table}"));
    line.trim_matches('|')
        .split('|')
        .skip(1)
        .map(str::trim)
        .collect()
}

#[test]
fn the_quickstart_ends_with_the_headline_figures_beside_the_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("qs");
    let done = succeeded(
        dyad_serial()
            .args(["quickstart", "--steps", "4", "-R", "1", "-o"])
            .arg(&out)
            .output()
            .expect("the dyad binary runs"),
    );
    let stdout = String::from_utf8_lossy(&done.stdout);
    let header = "| | BA ↑ | BA_gain ↑ | Jerk p50 ≈ | Hand p95 ≈ | Drift ≈ | Facing ≈ |";
    let ours = row(&stdout, header, "Ours (tiny)");
    let gt = row(&stdout, header, "GT");
    assert_eq!((ours.len(), gt.len()), (6, 6), "{stdout}");
    let num = |s: &str| -> f64 { s.parse().unwrap_or_else(|_| panic!("{s:?} in {stdout}")) };
    // One seed: plain numbers, every figure present for the model.
    for cell in &ours {
        num(cell);
    }
    // The ground truth of the default test split: the generator's couplings.
    let (ba, gain, drift, facing) = (num(gt[0]), num(gt[1]), num(gt[4]), num(gt[5]));
    assert!(gain >= 0.10, "GT BA_gain {gain}: {stdout}");
    assert!(ba > gain, "{stdout}");
    // The pair walks side by side for about 3 s of the 20 s clip (0.7 m/s): about 1 m per
    // 10 s over the clip's two 10 s windows.
    assert!((0.5..2.0).contains(&drift), "GT drift {drift}: {stdout}");
    assert!(facing >= 0.7, "GT facing {facing}: {stdout}");
    // The same figures as results.json holds them.
    let results = json(&out.join("eval").join("results.json"));
    let stored = results["ground_truth"]["metrics"]["ba_gain"]["mean"]
        .as_f64()
        .unwrap_or_else(|| panic!("no ground-truth ba_gain in {results}"));
    assert!((stored - gain).abs() <= 0.005, "{stored} vs {gain}");
}
