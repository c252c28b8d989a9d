//! A table definition (`experiments/tables/<name>.toml`): which metrics in which column
//! groups, which rows from which results files, and the paper's published numbers.
//!
//! ```toml
//! title = "Two-person speech-to-motion benchmark (paper Table 3)"
//!
//! [[groups]]
//! label = "Motion Quality"
//! metrics = ["fpd", "ba", "div", "dyn", "foot_slid"]
//!
//! [[groups]]
//! label = "Interaction"
//! metrics = ["fdd", "interaction_div"]
//!
//! [[rows]]
//! label = "Ours"
//! results = "runs/eval/ours/results.json"
//!
//! [[rows]]
//! label = "GT"
//! results = "runs/eval/ours/results.json"
//! ground_truth = true          # the file's ground-truth block, never "best"
//!
//! [paper]
//! source = "It Takes Two (CVPR 2025), Table 3, InterAct++ test split"
//! [[paper.rows]]
//! label = "Ours"
//! values = { fpd = 47.74, ba = 0.63, div = 14.80 }
//! ```
//!
//! A row may name several results files, one per training run of the same config (e.g. one per
//! training seed): `results = ["runs/a/seed-0/results.json", "runs/a/seed-1/results.json"]`.
//! Its cell is then the mean over the runs of each run's mean over its generation seeds, and
//! the CI is over the runs' means (so the spread between trained models is what it shows).
//!
//! A group with `ratio = true` shows its metrics as ratios to the ground truth (the results
//! file's `ratios` block: the generated value over the ground truth's, mean and CI over
//! seeds; the GT row reads 1), e.g. the quality battery's layout
//! (`experiments/tables/quality.toml`):
//!
//! ```toml
//! [[groups]]
//! label = "Jitter / GT"
//! metrics = ["jerk_p50", "accel_p50"]
//! ratio = true
//! ```
//!
//! With `reference = "Full"` the other non-GT rows are compared with that row per training
//! seed (run `i` of each row against run `i` of the reference; every non-GT row must list as
//! many results files as the reference), and the Markdown ends with which of the paper's
//! orderings hold, are reversed or are undecided ([`super::paired`]).
//!
//! Relative `results` paths resolve against the results root (`dyad table --results-root`,
//! by default the current directory). Unknown keys and unknown metric names are errors that
//! name the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::TableError;
use crate::metric::Metric;

/// A column group ("Motion Quality", "Interaction").
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Group {
    #[serde(default)]
    pub label: String,
    pub metrics: Vec<Metric>,
    /// Show the metrics as ratios to the ground truth (see the module docs).
    #[serde(default)]
    pub ratio: bool,
}

/// One column: a metric, as its value or as its ratio to the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    pub metric: Metric,
    pub ratio: bool,
}

impl Column {
    /// The metric's label, with ` / GT` for a ratio.
    pub fn label(self) -> String {
        if self.ratio {
            format!("{} / GT", self.metric.label())
        } else {
            self.metric.label().to_string()
        }
    }

    /// [`Column::label`] outside the table's group headings (Interaction Div. is "Int. Div.",
    /// [`Metric::column_label`]): for flat lists such as the paired comparisons.
    pub fn flat_label(self) -> String {
        if self.ratio {
            format!("{} / GT", self.metric.column_label())
        } else {
            self.metric.column_label().to_string()
        }
    }

    /// Decimals shown (2 for ratios).
    pub fn decimals(self) -> usize {
        if self.ratio {
            2
        } else {
            self.metric.decimals()
        }
    }

    /// Which way is better: a ratio is best at 1 for the battery's figures and keeps the
    /// metric's arrow otherwise.
    pub fn direction(self) -> crate::metric::Direction {
        self.metric.direction()
    }

    /// The CSV key: the metric key, with `_ratio` for a ratio.
    pub fn key(self) -> String {
        if self.ratio {
            format!("{}_ratio", self.metric.key())
        } else {
            self.metric.key().to_string()
        }
    }
}

/// One row of our numbers.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowDef {
    pub label: String,
    /// The results file(s) of `dyad eval` this row reads: one path, or a list of runs of the
    /// same config (see the module docs).
    #[serde(deserialize_with = "one_or_many")]
    pub results: Vec<PathBuf>,
    /// Read the file's ground-truth block instead of the system's numbers.
    #[serde(default)]
    pub ground_truth: bool,
}

/// `results = "a.json"` or `results = ["a.json", "b.json"]`.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<PathBuf>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany {
        One(PathBuf),
        Many(Vec<PathBuf>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(p) => vec![p],
        OneOrMany::Many(v) => v,
    })
}

/// One quoted row of the paper.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperRow {
    pub label: String,
    /// Published values by metric key; metrics the paper does not report are left out.
    pub values: BTreeMap<Metric, f64>,
}

/// The paper's published numbers, rendered as a separate labelled block.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperBlock {
    /// Where the numbers come from (paper, table, dataset).
    pub source: String,
    pub rows: Vec<PaperRow>,
}

/// A whole table definition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableDef {
    pub title: String,
    /// Output file stem; by default the definition file's stem.
    #[serde(default)]
    pub name: Option<String>,
    /// A note printed under the table (budget, dataset, ...).
    #[serde(default)]
    pub note: Option<String>,
    pub groups: Vec<Group>,
    pub rows: Vec<RowDef>,
    #[serde(default)]
    pub paper: Option<PaperBlock>,
    /// The label of the row every other non-GT row is compared against, per training seed
    /// (`super::paired`: which of the paper's orderings hold); none: no comparison.
    #[serde(default)]
    pub reference: Option<String>,
}

impl TableDef {
    /// Parses a definition; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<TableDef, TableError> {
        let def: TableDef = toml::from_str(text).map_err(|e| TableError::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        })?;
        def.validate(origin)?;
        Ok(def)
    }

    /// Reads and parses a definition file.
    pub fn read(path: &Path) -> Result<TableDef, TableError> {
        let text = std::fs::read_to_string(path).map_err(|source| TableError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut def = Self::parse(&text, path)?;
        if def.name.is_none() {
            def.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        Ok(def)
    }

    /// The metric of each column, in order.
    pub fn columns(&self) -> Vec<Metric> {
        self.groups
            .iter()
            .flat_map(|g| g.metrics.iter().copied())
            .collect()
    }

    /// The columns in order, each with whether it shows a ratio.
    pub fn column_specs(&self) -> Vec<Column> {
        self.groups
            .iter()
            .flat_map(|g| {
                g.metrics.iter().map(|&metric| Column {
                    metric,
                    ratio: g.ratio,
                })
            })
            .collect()
    }

    fn validate(&self, origin: &Path) -> Result<(), TableError> {
        let bad = |key: &str, message: String| TableError::Invalid {
            path: origin.to_path_buf(),
            key: key.to_string(),
            message,
        };
        let specs = self.column_specs();
        if specs.is_empty() {
            return Err(bad("groups", "name at least one metric".into()));
        }
        for (i, c) in specs.iter().enumerate() {
            if specs[..i].contains(c) {
                let what = if c.ratio { " as a ratio" } else { "" };
                return Err(bad(
                    "groups.metrics",
                    format!("`{}` appears twice{what}", c.metric),
                ));
            }
        }
        let cols = self.columns();
        if self.rows.is_empty() {
            return Err(bad("rows", "name at least one row".into()));
        }
        if let Some(r) = self.rows.iter().find(|r| r.results.is_empty()) {
            return Err(bad(
                "rows.results",
                format!("row `{}` names no results file", r.label),
            ));
        }
        if let Some(label) = &self.reference {
            let Some(reference) = self
                .rows
                .iter()
                .find(|r| r.label == *label && !r.ground_truth)
            else {
                return Err(bad(
                    "reference",
                    format!("no non-GT row is labelled `{label}`"),
                ));
            };
            let n = reference.results.len();
            if let Some(r) = self
                .rows
                .iter()
                .find(|r| !r.ground_truth && r.results.len() != n)
            {
                return Err(bad(
                    "rows.results",
                    format!(
                        "row `{}` lists {} results files and the reference `{label}` {n}: the paired comparison pairs them by training seed, list the same seeds in the same order",
                        r.label,
                        r.results.len()
                    ),
                ));
            }
        }
        if let Some(p) = &self.paper {
            for r in &p.rows {
                if let Some(m) = r.values.keys().find(|m| !cols.contains(m)) {
                    return Err(bad(
                        "paper.rows.values",
                        format!("row `{}` quotes `{m}`, which is not a column", r.label),
                    ));
                }
            }
        }
        Ok(())
    }
}
