//! Console reports of one results file beside its ground truth: the quality battery as one
//! row per figure (what `dyad eval` prints under the paper's table), a one-row headline of
//! the figures a user checks first (what `dyad quickstart` ends with), and the counterfactual
//! probes.

use std::fmt::Write as _;

use crate::metric::Metric;
use crate::results::{MetricSummary, SystemResults};

/// The figures of the headline table: the paper's BA, its chance-corrected gain, and the
/// battery's jitter, gesture size, drift and facing.
pub const HEADLINE: [Metric; 6] = [
    Metric::Ba,
    Metric::BaGain,
    Metric::JerkP50,
    Metric::HandSpeedP95,
    Metric::Drift,
    Metric::Facing,
];

fn cell(m: Metric, s: Option<&MetricSummary>) -> String {
    match s {
        Some(s) if s.values.len() > 1 => {
            format!("{:.*} ± {:.*}", m.decimals(), s.mean, m.decimals(), s.ci95)
        }
        Some(s) => format!("{:.*}", m.decimals(), s.mean),
        None => "-".into(),
    }
}

fn gt(results: &SystemResults, m: Metric) -> Option<&MetricSummary> {
    results
        .ground_truth
        .as_ref()
        .and_then(|g| g.metrics.get(&m))
}

fn ratio(results: &SystemResults, m: Metric) -> String {
    results
        .ratios
        .get(&m)
        .map_or("-".into(), |r| format!("{:.2}", r.mean))
}

/// BA's chance level and the quality battery, one row per figure: the system (mean ± 95 % CI
/// over seeds), the ground truth and the system's ratio to it (`docs/metrics.md` defines
/// each figure). Figures neither side has are left out.
pub fn quality_table(results: &SystemResults, label: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| figure | unit | {label} | GT | {label} / GT |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|");
    for m in crate::score::ratio_metrics() {
        let (own, truth) = (results.metrics.get(&m), gt(results, m));
        if own.is_none() && truth.is_none() {
            continue;
        }
        let _ = writeln!(
            s,
            "| {} {} | {} | {} | {} | {} |",
            m.column_label(),
            m.direction().arrow(),
            m.unit(),
            cell(m, own),
            cell(m, truth),
            ratio(results, m)
        );
    }
    s.push_str(
        "↑ higher is better, ↓ lower is better, ≈ closest to the ground truth is better \
         (ratio 1); definitions: docs/metrics.md\n",
    );
    s
}

/// The headline figures ([`HEADLINE`]) of the system and the ground truth as a two-row
/// Markdown table.
pub fn headline_table(results: &SystemResults, label: &str) -> String {
    let mut s = String::from("| |");
    for m in HEADLINE {
        let _ = write!(s, " {} {} |", m.column_label(), m.direction().arrow());
    }
    s.push_str("\n|---|");
    s.push_str(&"---:|".repeat(HEADLINE.len()));
    let _ = write!(s, "\n| {label} |");
    for m in HEADLINE {
        let _ = write!(s, " {} |", cell(m, results.metrics.get(&m)));
    }
    s.push_str("\n| GT |");
    for m in HEADLINE {
        let _ = write!(s, " {} |", cell(m, gt(results, m)));
    }
    s.push('\n');
    s
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.3}"))
}

/// The probes ([`crate::probes`]) as a Markdown table: each sensitivity with the mean raw
/// distance behind it.
pub fn probe_table(p: &crate::probes::ProbeResults) -> String {
    let raw = |f: fn(&crate::probes::ProbeUnit) -> f64| {
        let n = p.units.len().max(1) as f64;
        p.units.iter().map(f).sum::<f64>() / n
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| probe (seed {}, {} unit(s), donors from {}) | motion change | relative to the GT's between-clip difference |",
        p.seed,
        p.units.len(),
        p.donor_split
    );
    let _ = writeln!(s, "|---|---:|---:|");
    let _ = writeln!(
        s,
        "| GT between clips | {:.4} m | 1 |",
        p.ground_truth_difference
    );
    for (what, d, rel) in [
        (
            "(a) own speech swapped: audio sensitivity",
            raw(|u| u.own_speech),
            p.audio_sensitivity,
        ),
        (
            "(b) partner swapped: partner sensitivity",
            raw(|u| u.partner),
            p.partner_sensitivity,
        ),
        (
            "seed + 1 (the generator's own spread)",
            raw(|u| u.seed),
            p.seed_spread,
        ),
    ] {
        let _ = writeln!(s, "| {what} | {d:.4} m | {} |", opt(rel));
    }
    let _ = writeln!(
        s,
        "| (c) activity 0 -> 10: activity response | Dyn {:.2} -> {:.2} m/10 s | {} (GT between clips: {:.2} m/10 s) |",
        p.activity_dyn[0],
        p.activity_dyn[1],
        opt(p.activity_response),
        p.ground_truth_dyn_difference
    );
    s.push_str(
        "motion change: pose distance of the generated person (heading-aligned root-relative \
         upper body, metres) to its base generation; about 0 = the model ignores the condition \
         (docs/metrics.md)\n",
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Task;
    use crate::score::Scores;
    use std::collections::BTreeMap;

    fn scores(jerk: f64) -> Scores {
        Scores {
            metrics: BTreeMap::from([(Metric::JerkP50, jerk), (Metric::Ba, 0.5)]),
            skipped: BTreeMap::new(),
            clips: vec![],
            generated_clips: 1,
            reference_clips: 1,
        }
    }

    #[test]
    fn rows_show_the_system_the_ground_truth_and_the_ratio() {
        let r = SystemResults::from_replications(
            "m",
            Task::TwoPerson,
            "test",
            &[0, 1],
            &[scores(400.0), scores(440.0)],
            Some(&scores(1.0)),
            None,
        )
        .unwrap();
        let t = quality_table(&r, "m");
        assert!(
            t.contains("| Jerk p50 ≈ | m/s^3 | 420.0 ± 254.1 | 1.0 | 420.00 |"),
            "{t}"
        );
        assert!(!t.contains("Facing"), "{t}");
        let h = headline_table(&r, "m");
        assert!(h.contains("| m | 0.50 ± 0.00 | - | 420.0 ± 254.1 |"), "{h}");
        assert!(h.contains("| GT | 0.50 | - | 1.0 |"), "{h}");
    }
}
