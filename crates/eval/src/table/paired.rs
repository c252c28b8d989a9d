//! The paired comparison of a table's rows against its reference row (`reference = "Full"`
//! in the definition; issue 24): does each of the paper's orderings hold on our runs?
//!
//! Rows list their results files in training-seed order, so run `i` of an ablation and run
//! `i` of the reference share their training seed (and their data and budget). For each
//! non-GT row, each column and each seed the comparison takes the reference's **advantage**
//! `g_i` in the metric's own direction: `row_i - ref_i` for a lower-is-better metric,
//! `ref_i - row_i` for higher-is-better, and `|row_i - gt_i| - |ref_i - gt_i|` for a
//! closest-to-the-ground-truth metric (`gt_i` the GT row's run `i`, or its only run; 1 for a
//! ratio column). Positive means the reference is better. Its mean over the seeds gets a
//! percentile bootstrap 95 % CI ([`bootstrap_ci`]: 10,000 resamples of the seeds, a fixed
//! seed, so the table is reproducible).
//!
//! The paper's ordering of the pair is the sign of the same advantage computed on the paper
//! block's values (its row of the same label, or of the label followed by " (paper)") (a closest-to-GT metric needs the paper's GT row, labelled like ours). The
//! verdict ([`Verdict`]): **holds** when the CI excludes 0 on the paper's side, **reversed**
//! when it excludes 0 on the other side, **undecided** otherwise, and always with fewer than
//! [`MIN_VERDICT_SEEDS`] paired seeds: with two, the percentile bootstrap's CI is the two
//! seeds' values themselves, so "excludes 0" would only say that both have the same sign (a
//! one-in-four chance when the two rows are alike); the CI is still printed. Columns the paper does not report (the quality battery's, BA_gain) get the
//! same CI with no paper ordering: the verdict then says whether the reference is better,
//! worse, or undecided.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Column, Row, Table};
use crate::metric::Direction;

/// Paired training seeds a verdict needs (module docs).
pub const MIN_VERDICT_SEEDS: usize = 3;

/// Bootstrap resamples per comparison.
pub const RESAMPLES: usize = 10_000;
/// The bootstrap's RNG seed (fixed: the same results give the same table).
const BOOTSTRAP_SEED: u64 = 24;

/// What the paired CI says about one ordering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The CI excludes 0 on the paper's side (or, without a paper ordering: the reference
    /// is better).
    Holds,
    /// The CI excludes 0 on the other side (without a paper ordering: the reference is worse).
    Reversed,
    /// The CI includes 0, or fewer than [`MIN_VERDICT_SEEDS`] seeds are paired.
    Undecided,
}

impl Verdict {
    /// The word printed, with or without a paper ordering to check.
    pub fn word(self, has_paper: bool) -> &'static str {
        match (self, has_paper) {
            (Verdict::Holds, true) => "holds",
            (Verdict::Reversed, true) => "reversed",
            (Verdict::Holds, false) => "reference better",
            (Verdict::Reversed, false) => "reference worse",
            (Verdict::Undecided, _) => "undecided",
        }
    }
}

/// One row-against-reference comparison in one column.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub row: String,
    pub column: Column,
    /// The paper's values of (row, reference), when it reports both.
    pub paper: Option<(f64, f64)>,
    /// The sign of the reference's advantage in the paper (+1: the paper's reference is
    /// better), `None` without paper values or at a tie.
    pub paper_sign: Option<f64>,
    /// The reference's advantage per paired seed (module docs).
    pub advantages: Vec<f64>,
    pub mean: f64,
    /// Bootstrap 95 % CI of the mean advantage; `None` with fewer than 2 seeds.
    pub ci: Option<(f64, f64)>,
    pub verdict: Verdict,
}

/// Percentile bootstrap 95 % CI of the mean of `values` (`RESAMPLES` resamples with
/// replacement, seeded); `None` for fewer than 2 values.
pub fn bootstrap_ci(values: &[f64]) -> Option<(f64, f64)> {
    let n = values.len();
    if n < 2 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut means: Vec<f64> = (0..RESAMPLES)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * (RESAMPLES - 1) as f64).round() as usize).min(RESAMPLES - 1)];
    Some((at(0.025), at(0.975)))
}

/// The verdict of a CI of the reference's advantage against the expected sign (+1 when the
/// paper's reference is better, -1 when worse; +1 without a paper ordering).
pub fn verdict(ci: Option<(f64, f64)>, sign: f64) -> Verdict {
    match ci {
        Some((lo, hi)) => {
            let (lo, hi) = if sign >= 0.0 { (lo, hi) } else { (-hi, -lo) };
            if lo > 0.0 {
                Verdict::Holds
            } else if hi < 0.0 {
                Verdict::Reversed
            } else {
                Verdict::Undecided
            }
        }
        None => Verdict::Undecided,
    }
}

/// The reference's advantage over `row` for one metric direction (module docs).
fn advantage(direction: Direction, row: f64, reference: f64, target: Option<f64>) -> Option<f64> {
    match direction {
        Direction::Lower => Some(row - reference),
        Direction::Higher => Some(reference - row),
        Direction::Target => target.map(|t| (row - t).abs() - (reference - t).abs()),
    }
}

/// Every comparison of the table's non-GT rows against the row labelled `reference`
/// (the definition's `reference`; none without one). The definition's validation has
/// checked that the reference names a non-GT row and that every non-GT row lists as many
/// results files as it.
pub fn compare(table: &Table) -> Vec<Comparison> {
    let Some(label) = &table.def.reference else {
        return Vec::new();
    };
    let Some(reference) = table
        .rows
        .iter()
        .find(|r| r.label == *label && !r.ground_truth)
    else {
        return Vec::new();
    };
    let gt = table.rows.iter().find(|r| r.ground_truth);
    // The paper's row of ours: the same label, or the label with " (paper)" (how the
    // synthetic tables tell the paper's "Ours" from ours).
    let paper_row = |l: &str| {
        let rows = &table.def.paper.as_ref()?.rows;
        let quoted = format!("{l} (paper)");
        rows.iter()
            .find(|r| r.label == l)
            .or_else(|| rows.iter().find(|r| r.label == quoted))
    };
    let paper_gt = gt.and_then(|g| paper_row(&g.label));
    let mut out = Vec::new();
    for row in table
        .rows
        .iter()
        .filter(|r| !r.ground_truth && r.label != *label)
    {
        for (c, &column) in table.columns.iter().enumerate() {
            if let Some(cmp) = compare_column(
                row,
                reference,
                gt,
                c,
                column,
                |l| {
                    paper_row(l).and_then(|p| {
                        (!column.ratio)
                            .then(|| p.values.get(&column.metric).copied())
                            .flatten()
                    })
                },
                paper_gt.and_then(|p| p.values.get(&column.metric).copied()),
            ) {
                out.push(cmp);
            }
        }
    }
    out
}

fn compare_column(
    row: &Row,
    reference: &Row,
    gt: Option<&Row>,
    c: usize,
    column: Column,
    paper: impl Fn(&str) -> Option<f64>,
    paper_gt: Option<f64>,
) -> Option<Comparison> {
    let direction = column.direction();
    let target = |i: usize| -> Option<f64> {
        if column.ratio {
            return Some(1.0);
        }
        let g = gt?;
        g.runs.get(i).or(g.runs.first())?[c]
    };
    let mut advantages = Vec::new();
    for i in 0..row.runs.len() {
        let (Some(a), Some(r)) = (row.runs[i][c], reference.runs[i][c]) else {
            continue;
        };
        advantages.push(advantage(direction, a, r, target(i))?);
    }
    if advantages.is_empty() {
        return None;
    }
    let paper_values = paper(&row.label).zip(paper(&reference.label));
    let paper_sign = paper_values
        .and_then(|(a, r)| advantage(direction, a, r, paper_gt))
        .filter(|g| *g != 0.0)
        .map(f64::signum);
    let mean = advantages.iter().sum::<f64>() / advantages.len() as f64;
    let ci = bootstrap_ci(&advantages);
    Some(Comparison {
        row: row.label.clone(),
        column,
        paper: paper_values,
        paper_sign,
        verdict: match advantages.len() >= MIN_VERDICT_SEEDS {
            true => verdict(ci, paper_sign.unwrap_or(1.0)),
            false => Verdict::Undecided,
        },
        advantages,
        mean,
        ci,
    })
}

/// The comparisons as a Markdown section: the paper's orderings first with a count of those
/// that hold, are reversed and are undecided, then the columns the paper does not report.
pub fn markdown(table: &Table, comparisons: &[Comparison]) -> String {
    use std::fmt::Write;
    let Some(reference) = &table.def.reference else {
        return String::new();
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n#### Paired comparison against {reference} (per training seed; bootstrap 95 % CI of the mean, {RESAMPLES} resamples)\n"
    );
    let _ = writeln!(
        s,
        "{reference}'s advantage per seed: the row's value minus {reference}'s for ↓ metrics, {reference}'s minus the row's for ↑, the difference of their distances to the ground truth for ≈; positive = {reference} better.\n"
    );
    let number = |c: Column, v: f64| format!("{:.*}", c.decimals() + 1, v);
    let (with, without): (Vec<&Comparison>, Vec<&Comparison>) =
        comparisons.iter().partition(|c| c.paper_sign.is_some());
    if !with.is_empty() {
        let count = |v: Verdict| with.iter().filter(|c| c.verdict == v).count();
        let _ = writeln!(
            s,
            "The paper's orderings: {} hold, {} reversed, {} undecided (of {}).\n",
            count(Verdict::Holds),
            count(Verdict::Reversed),
            count(Verdict::Undecided),
            with.len()
        );
        let _ = writeln!(
            s,
            "| ordering (paper) | seeds | {reference}'s advantage | 95 % CI | verdict |"
        );
        let _ = writeln!(s, "|---|---:|---:|---|---|");
        for c in &with {
            let (a, r) = c.paper.expect("a paper sign implies paper values");
            let better = if c.paper_sign == Some(1.0) {
                "better"
            } else {
                "worse"
            };
            let _ = writeln!(
                s,
                "| {}: {reference} {better} than {} ({} vs {}) | {} | {} | {} | {} |",
                c.column.flat_label(),
                c.row,
                number(c.column, r),
                number(c.column, a),
                c.advantages.len(),
                number(c.column, c.mean),
                ci_text(c, number),
                c.verdict.word(true)
            );
        }
    }
    if !without.is_empty() {
        let _ = writeln!(s, "\nColumns the paper does not report:\n");
        let _ = writeln!(
            s,
            "| metric: row | seeds | {reference}'s advantage | 95 % CI | verdict |"
        );
        let _ = writeln!(s, "|---|---:|---:|---|---|");
        for c in &without {
            let _ = writeln!(
                s,
                "| {}: {} | {} | {} | {} | {} |",
                c.column.flat_label(),
                c.row,
                c.advantages.len(),
                number(c.column, c.mean),
                ci_text(c, number),
                c.verdict.word(false)
            );
        }
    }
    s
}

fn ci_text(c: &Comparison, number: impl Fn(Column, f64) -> String) -> String {
    c.ci.map_or("– (one seed)".into(), |(lo, hi)| {
        format!("[{}, {}]", number(c.column, lo), number(c.column, hi))
    })
}

#[cfg(test)]
mod tests;
