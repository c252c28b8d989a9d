//! The values the loop logs: running means of the step reports between two log lines
//! ([`Accumulator`]), validation records, process memory.
//!
//! In: [`StepReport`]s (the [`crate::optimizer_step::StepStats`] of each trained model) with the batch's items (source and diffusion step of
//! each sample). Out: named values for [`crate::logging::ScalarLog::record`]:
//! `motion/loss`, `motion/<term>`, `motion/grad_norm`, `motion/source/<name>` and
//! `motion/t<k>` (per-sample prediction MSE by source and by diffusion step), the same for
//! `trajectory/...`, and `lr`, `steps_per_s`, `windows_per_s`, `data_fraction` (share of the
//! step spent reading windows), `rss_mb`.

use std::collections::BTreeMap;

use crate::observer::StepReport;
use crate::validation::ValidationReport;

/// Running sums between two log lines.
#[derive(Debug, Default)]
pub struct Accumulator {
    sums: BTreeMap<String, (f64, usize)>,
    seconds: f64,
    data_seconds: f64,
    steps: usize,
    windows: usize,
}

impl Accumulator {
    fn add(&mut self, key: String, value: f64) {
        let e = self.sums.entry(key).or_insert((0.0, 0));
        e.0 += value;
        e.1 += 1;
    }

    /// Adds a step; `sources[i]` and `steps[i]` are sample i's source index and diffusion step
    /// per model (the same items feed both models; the diffusion steps differ).
    pub fn push(
        &mut self,
        report: &StepReport,
        source_of: &[(&'static str, Vec<usize>)],
        source_names: &[String],
        t_of: &[(&'static str, Vec<i64>)],
    ) {
        self.seconds += report.seconds;
        self.data_seconds += report.data_seconds;
        self.steps += 1;
        self.windows += report.batch;
        self.add("lr".into(), report.lr);
        for (model, stats) in &report.models {
            self.add(format!("{model}/loss"), stats.total);
            self.add(format!("{model}/grad_norm"), stats.grad_norm);
            for (name, v) in &stats.terms {
                self.add(format!("{model}/{name}"), *v);
            }
            let sources = source_of
                .iter()
                .find(|(m, _)| m == model)
                .map_or(&[][..], |(_, s)| s.as_slice());
            for (i, &e) in stats.per_sample.iter().enumerate() {
                if let Some(name) = sources.get(i).and_then(|&s| source_names.get(s)) {
                    self.add(format!("{model}/source/{name}"), f64::from(e));
                }
            }
            if let Some((_, ts)) = t_of.iter().find(|(m, _)| m == model) {
                for (&t, &e) in ts.iter().zip(&stats.per_sample) {
                    self.add(format!("{model}/t{t}"), f64::from(e));
                }
            }
        }
    }

    /// The means since the last call, with throughput and memory; resets.
    pub fn take(&mut self) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = self
            .sums
            .iter()
            .map(|(k, (s, n))| (k.clone(), s / *n as f64))
            .collect();
        if self.seconds > 0.0 {
            out.push(("steps_per_s".into(), self.steps as f64 / self.seconds));
            out.push(("windows_per_s".into(), self.windows as f64 / self.seconds));
            out.push(("data_fraction".into(), self.data_seconds / self.seconds));
        }
        if let Some(rss) = memory_mb().0 {
            out.push(("rss_mb".into(), rss));
        }
        *self = Accumulator::default();
        out
    }
}

/// Validation values of one model, prefixed: `<prefix>/total`, `<prefix>/<source>/total`,
/// `<prefix>/<source>/<term>`, `<prefix>/t<k>`.
pub fn validation_values(prefix: &str, report: &ValidationReport) -> Vec<(String, f64)> {
    let mut out = vec![(format!("{prefix}/total"), report.total)];
    for s in &report.sources {
        out.push((format!("{prefix}/{}/total", s.name), s.total));
        for (term, v) in &s.terms {
            out.push((format!("{prefix}/{}/{term}", s.name), *v));
        }
    }
    for (t, v) in report.per_step.iter().enumerate() {
        if v.is_finite() {
            out.push((format!("{prefix}/t{t}"), *v));
        }
    }
    out
}

/// Resident and peak resident memory of this process in MiB (Linux `/proc/self/status`;
/// `None` elsewhere).
pub fn memory_mb() -> (Option<f64>, Option<f64>) {
    let Ok(status) = std::fs::read_to_string("/proc/self/status") else {
        return (None, None);
    };
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimizer_step::StepStats;

    #[test]
    fn accumulator_means_group_by_source_and_step() {
        let mut acc = Accumulator::default();
        let stats = StepStats {
            total: 2.0,
            terms: vec![("samp", 1.0)],
            grad_norm: 3.0,
            per_sample: vec![1.0, 3.0, 5.0],
        };
        let report = StepReport {
            step: 1,
            max_steps: 10,
            lr: 0.1,
            models: vec![("motion", stats)],
            seconds: 0.5,
            data_seconds: 0.1,
            batch: 3,
        };
        let names = vec!["a".to_string(), "b".to_string()];
        acc.push(
            &report,
            &[("motion", vec![0, 1, 1])],
            &names,
            &[("motion", vec![0, 0, 7])],
        );
        acc.push(
            &report,
            &[("motion", vec![0, 1, 1])],
            &names,
            &[("motion", vec![0, 0, 7])],
        );
        let out: BTreeMap<String, f64> = acc.take().into_iter().collect();
        assert_eq!(out["motion/loss"], 2.0);
        assert_eq!(out["motion/source/a"], 1.0);
        assert_eq!(out["motion/source/b"], 4.0);
        assert_eq!(out["motion/t0"], 2.0);
        assert_eq!(out["motion/t7"], 5.0);
        assert_eq!(out["windows_per_s"], 6.0);
        assert!(acc.take().iter().all(|(k, _)| k == "rss_mb"));
    }
}
