//! The results file of one evaluated system (`results.json`): what `dyad eval` writes and
//! `dyad table` reads.
//!
//! One file per system (a trained model or baseline on one task and split):
//! `metrics` maps each metric key ([`Metric::key`]) to a [`MetricSummary`] — the mean and the
//! half-width of the 95 % confidence interval over the R generation seeds, plus the R per-seed
//! values; `clips` holds the per-clip values of every seed; `ground_truth` is the GT row,
//! computed by the same scoring code on the reference motion; `inference_time` records the
//! timing with backend and device. Example (abridged):
//!
//! ```json
//! { "format": "dyad-eval-results", "version": 2, "system": "ours", "task": "two_person",
//!   "split": "test", "seeds": [0, 1, 2],
//!   "metrics": { "fpd": { "mean": 47.7, "ci95": 1.2, "values": [47.1, 48.9, 47.2] } },
//!   "clips": [ { "seed": 0, "name": "c01", "persons": 2, "frames": 600,
//!                "metrics": { "ba": 0.61 } } ],
//!   "ground_truth": { "metrics": { "fpd": { "mean": 0.0, "ci95": 0.0, "values": [0.0] } },
//!                     "clips": [] },
//!   "inference_time": null,
//!   "ratios": { "jerk_p50": { "mean": 1.04, "ci95": 0.02, "values": [1.03, 1.06, 1.03] } } }
//! ```
//!
//! `ratios` holds, for BA, BA_rand, BA_gain and each figure of the quality battery, the
//! generated value over the ground truth's per seed (mean and CI over seeds). Version 1
//! files (before the battery) are read as they are: they lack those keys.
//!
//! The 95 % CI is Student's t: `t(0.975, R - 1) * s / sqrt(R)`, `s` the sample standard
//! deviation over seeds (0 for a single seed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::metric::Metric;
use crate::metrics::inference_time::InferenceTime;
use crate::score::Scores;

/// The `format` field of every results file.
pub const RESULTS_FORMAT: &str = "dyad-eval-results";
/// The schema version this build writes. Version 2 added BA_rand, BA_gain, the quality
/// battery and `ratios`; this build also reads version 1 files (they lack those keys).
pub const RESULTS_VERSION: u32 = 2;
/// The oldest schema version this build reads.
pub const RESULTS_OLDEST_VERSION: u32 = 1;

/// Student's t quantile at 0.975 for 1..=30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// `t(0.975, df)`: the table for `df <= 30`, above it the Cornish-Fisher approximation
/// `1.96 + 2.37 / df` (within 0.003 of the exact value).
pub fn t_quantile_975(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df - 1],
        _ => 1.959964 + 2.37 / df as f64,
    }
}

/// Which evaluation a results file belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Both persons generated from both speeches (Table 3, Table 5).
    TwoPerson,
    /// One person from own speech, BEAT layout (Table 2).
    Single,
    /// One person generated, the partner's ground truth given (Table 4).
    Interaction,
}

/// Mean and 95 % CI of one metric over seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricSummary {
    pub mean: f64,
    /// Half-width of the 95 % confidence interval of the mean.
    pub ci95: f64,
    /// One value per seed, in seed order.
    pub values: Vec<f64>,
}

impl MetricSummary {
    /// Mean and Student-t 95 % CI of `values`; `None` when empty.
    pub fn from_values(values: Vec<f64>) -> Option<MetricSummary> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let ci95 = if n < 2 {
            0.0
        } else {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            t_quantile_975(n - 1) * (var / n as f64).sqrt()
        };
        Some(MetricSummary { mean, ci95, values })
    }
}

/// Per-clip values of one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipResult {
    pub seed: u64,
    pub name: String,
    pub persons: usize,
    pub frames: usize,
    pub metrics: BTreeMap<Metric, f64>,
}

/// The ground-truth row: the reference motion scored by the same code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundTruth {
    pub metrics: BTreeMap<Metric, MetricSummary>,
    pub clips: Vec<ClipResult>,
}

/// The results of one evaluated system (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemResults {
    pub format: String,
    pub version: u32,
    /// The system's name (run or baseline).
    pub system: String,
    pub task: Task,
    pub split: String,
    /// Generation seeds, one replication each.
    pub seeds: Vec<u64>,
    pub metrics: BTreeMap<Metric, MetricSummary>,
    pub clips: Vec<ClipResult>,
    pub ground_truth: Option<GroundTruth>,
    pub inference_time: Option<InferenceTime>,
    /// Metrics that some seed could not compute, with the reason (e.g. Foot.Slid when no foot
    /// ever touched the floor); a metric skipped by every seed is absent from `metrics`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub skipped: BTreeMap<Metric, String>,
    /// Per metric of [`crate::score::ratio_metrics`] (BA, BA_rand, BA_gain and the quality
    /// battery): the generated value over the ground truth's, mean and CI over the seeds
    /// ([`Scores::ratio`]); absent where the ground truth's value is 0 or missing (or no
    /// ground truth was scored), and in version-1 files.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ratios: BTreeMap<Metric, MetricSummary>,
    /// The counterfactual probes (`dyad eval --probes`, [`crate::probes`]); absent without.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probes: Option<crate::probes::ProbeResults>,
}

/// Why a results file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("cannot read results file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a results file of `dyad eval`: {message}")]
    Parse { path: PathBuf, message: String },
    #[error(
        "{path}: results format `{format}` version {version}; this build reads `{RESULTS_FORMAT}` \
         versions {RESULTS_OLDEST_VERSION} to {RESULTS_VERSION} (re-run `dyad eval`)"
    )]
    Version {
        path: PathBuf,
        format: String,
        version: u32,
    },
    #[error("cannot write results file {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

fn clip_results(seed: u64, s: &Scores) -> impl Iterator<Item = ClipResult> + '_ {
    s.clips.iter().map(move |c| ClipResult {
        seed,
        name: c.name.clone(),
        persons: c.persons,
        frames: c.frames,
        metrics: c.metrics.clone(),
    })
}

fn summarise(
    replications: &[&Scores],
    timing: Option<&InferenceTime>,
) -> BTreeMap<Metric, MetricSummary> {
    let mut out = BTreeMap::new();
    for m in Metric::ALL {
        let values: Vec<f64> = replications.iter().filter_map(|s| s.value(m)).collect();
        if let Some(summary) = MetricSummary::from_values(values) {
            out.insert(m, summary);
        }
    }
    if let Some(t) = timing {
        out.insert(
            Metric::InfTime,
            MetricSummary {
                mean: t.ms_per_100_frames,
                ci95: 0.0,
                values: vec![t.ms_per_100_frames],
            },
        );
    }
    out
}

/// Per metric of [`crate::score::ratio_metrics`]: the per-seed ratios to the ground truth's
/// value; empty without a ground truth.
fn ratios(
    replications: &[&Scores],
    ground_truth: Option<&Scores>,
) -> BTreeMap<Metric, MetricSummary> {
    let mut out = BTreeMap::new();
    let Some(gt) = ground_truth else {
        return out;
    };
    for m in crate::score::ratio_metrics() {
        let values: Option<Vec<f64>> = replications
            .iter()
            .map(|s| s.ratio(m, &gt.metrics))
            .collect();
        if let Some(summary) = values.and_then(MetricSummary::from_values) {
            out.insert(m, summary);
        }
    }
    out
}

/// Per metric skipped by any seed: the reason, and which seeds when not all of them.
fn skipped(replications: &[&Scores]) -> BTreeMap<Metric, String> {
    let mut out = BTreeMap::new();
    // Inf.Time is timed by the generator, never computed from motion: not a skip.
    for m in Metric::ALL.into_iter().filter(|&m| m != Metric::InfTime) {
        let by: Vec<&String> = replications
            .iter()
            .filter_map(|s| s.skipped.get(&m))
            .collect();
        if let Some(why) = by.first() {
            let reason = if by.len() == replications.len() {
                (*why).clone()
            } else {
                format!("{why} ({} of {} seeds)", by.len(), replications.len())
            };
            out.insert(m, reason);
        }
    }
    out
}

impl SystemResults {
    /// Aggregates one [`Scores`] per seed (`seeds[i]` made `replications[i]`) and the
    /// ground-truth scores into a results file.
    pub fn from_replications(
        system: impl Into<String>,
        task: Task,
        split: impl Into<String>,
        seeds: &[u64],
        replications: &[Scores],
        ground_truth: Option<&Scores>,
        inference_time: Option<InferenceTime>,
    ) -> Result<SystemResults, ResultsError> {
        if seeds.len() != replications.len() || seeds.is_empty() {
            return Err(ResultsError::Invalid(format!(
                "{} seeds for {} replications; need one seed per replication and at least one",
                seeds.len(),
                replications.len()
            )));
        }
        let reps: Vec<&Scores> = replications.iter().collect();
        Ok(SystemResults {
            format: RESULTS_FORMAT.into(),
            version: RESULTS_VERSION,
            system: system.into(),
            task,
            split: split.into(),
            seeds: seeds.to_vec(),
            metrics: summarise(&reps, inference_time.as_ref()),
            clips: seeds
                .iter()
                .zip(replications)
                .flat_map(|(&seed, s)| clip_results(seed, s))
                .collect(),
            ground_truth: ground_truth.map(|g| GroundTruth {
                metrics: summarise(&[g], None),
                clips: clip_results(0, g).collect(),
            }),
            inference_time,
            skipped: skipped(&reps),
            ratios: ratios(&reps, ground_truth),
            probes: None,
        })
    }

    /// Reads and checks a results file.
    pub fn read(path: &Path) -> Result<SystemResults, ResultsError> {
        let text = std::fs::read_to_string(path).map_err(|source| ResultsError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses a results file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<SystemResults, ResultsError> {
        let parse = |message: String| ResultsError::Parse {
            path: path.to_path_buf(),
            message,
        };
        let head: serde_json::Value =
            serde_json::from_str(text).map_err(|e| parse(e.to_string()))?;
        let format = head.get("format").and_then(|v| v.as_str()).unwrap_or("");
        let version = head.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        let known = u64::from(RESULTS_OLDEST_VERSION)..=u64::from(RESULTS_VERSION);
        if format != RESULTS_FORMAT || !known.contains(&version) {
            return Err(ResultsError::Version {
                path: path.to_path_buf(),
                format: format.to_string(),
                version: version as u32,
            });
        }
        serde_json::from_value(head).map_err(|e| parse(e.to_string()))
    }

    /// Writes the file atomically (pretty JSON).
    pub fn write(&self, path: &Path) -> Result<(), ResultsError> {
        let text = serde_json::to_string_pretty(self).expect("results serialise to JSON");
        dyad_fs::atomic::write_atomic(path, text.as_bytes()).map_err(|source| ResultsError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ci_is_student_t_over_seeds() {
        // values 1, 2, 3: mean 2, s = 1, t(0.975, 2) = 4.303, CI = 4.303 / sqrt(3).
        let s = MetricSummary::from_values(vec![1.0, 2.0, 3.0]).unwrap();
        assert!((s.mean - 2.0).abs() < 1e-12);
        assert!((s.ci95 - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(MetricSummary::from_values(vec![5.0]).unwrap().ci95, 0.0);
        assert!(MetricSummary::from_values(vec![]).is_none());
        assert!((t_quantile_975(60) - 2.000).abs() < 3e-3);
        assert!((t_quantile_975(120) - 1.980).abs() < 3e-3);
    }

    #[test]
    fn version_1_files_still_load() {
        let v1 = r#"{"format": "dyad-eval-results", "version": 1, "system": "old",
            "task": "two_person", "split": "test", "seeds": [0],
            "metrics": {"ba": {"mean": 0.5, "ci95": 0.0, "values": [0.5]}},
            "clips": [{"seed": 0, "name": "c", "persons": 2, "frames": 9,
                       "metrics": {"ba": 0.5}}],
            "ground_truth": null, "inference_time": null}"#;
        let r = SystemResults::parse(v1, Path::new("old.json")).unwrap();
        assert_eq!(r.version, 1);
        assert!(r.ratios.is_empty());
        assert_eq!(r.metrics[&Metric::Ba].mean, 0.5);
    }

    #[test]
    fn ratios_are_per_seed_over_the_reference() {
        let scores = |v: f64| Scores {
            metrics: [(Metric::JerkP50, v), (Metric::Fpd, v)].into(),
            skipped: BTreeMap::new(),
            clips: vec![],
            generated_clips: 1,
            reference_clips: 1,
        };
        let results = |reps: &[Scores], gt: Option<&Scores>| {
            SystemResults::from_replications("m", Task::TwoPerson, "test", &[0, 1], reps, gt, None)
                .unwrap()
        };
        let r = results(&[scores(4.0), scores(6.0)], Some(&scores(2.0)));
        assert_eq!(r.ratios[&Metric::JerkP50].values, vec![2.0, 3.0]);
        // Only BA and the battery have ratios (FPD is a distance to the ground truth).
        assert!(!r.ratios.contains_key(&Metric::Fpd));
        // A ground-truth value of 0, or no ground truth, has no ratio; nor has a toe height
        // under 1 mm (feet on the floor: `Metric::ratio_floor`).
        let toe = |v: f64| Scores {
            metrics: [(Metric::ToeHeightP50, v)].into(),
            ..scores(0.0)
        };
        let r = results(&[toe(0.01), toe(0.02)], Some(&toe(0.0005)));
        assert!(r.ratios.is_empty());
        let r = results(&[toe(0.01), toe(0.02)], Some(&toe(0.005)));
        assert_eq!(r.ratios[&Metric::ToeHeightP50].values, vec![2.0, 4.0]);
        assert!(
            results(&[scores(4.0), scores(6.0)], Some(&scores(0.0)))
                .ratios
                .is_empty()
        );
        assert!(results(&[scores(4.0), scores(6.0)], None).ratios.is_empty());
    }

    #[test]
    fn wrong_format_or_version_is_named() {
        let err = SystemResults::parse(
            r#"{"format": "dyad-eval-results", "version": 7}"#,
            Path::new("r.json"),
        )
        .unwrap_err();
        assert!(err.to_string().contains("version 7"), "{err}");
        let err = SystemResults::parse("not json", Path::new("r.json")).unwrap_err();
        assert!(err.to_string().contains("r.json"), "{err}");
    }
}
