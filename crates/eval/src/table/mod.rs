//! The paper's tables from results files: a [`TableDef`] (`experiments/tables/*.toml`) names
//! column groups of metrics and rows, each row one results file of `dyad eval`
//! ([`crate::results::SystemResults`]) or its ground-truth block; [`load`] reads them into a
//! [`Table`] of mean ± 95 % CI cells, and [`render`] writes Markdown, CSV and LaTeX with an
//! arrow per column, the best non-GT value of each column in bold, the GT row, and the paper's
//! published numbers as a separate labelled block (never mixed into our rows).

pub mod definition;
pub mod paired;
pub mod render;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use definition::{Column, Group, PaperBlock, PaperRow, RowDef, TableDef};

use crate::metric::Metric;
use crate::metrics::inference_time::InferenceTime;
use crate::results::{MetricSummary, ResultsError, SystemResults};

/// Why a table could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("cannot read table definition {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("table definition {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("table definition {path}: `{key}`: {message}")]
    Invalid {
        path: PathBuf,
        key: String,
        message: String,
    },
    #[error(
        "row `{row}`: results file {path} does not exist; run `dyad eval` for it or fix `results` in the table definition"
    )]
    MissingResults { row: String, path: PathBuf },
    #[error("row `{row}`: {source}")]
    Results {
        row: String,
        #[source]
        source: ResultsError,
    },
    #[error("row `{row}`: {path} has no ground-truth block (`ground_truth = true` needs one)")]
    NoGroundTruth { row: String, path: PathBuf },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// One cell: mean and 95 % CI half-width over seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub mean: f64,
    pub ci95: f64,
}

/// One row of our numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub label: String,
    pub ground_truth: bool,
    /// One per column; `None` where the results file lacks the metric.
    pub cells: Vec<Option<Cell>>,
    /// Per results file (training run), in the definition's order, per column: the run's
    /// mean (what [`paired`] pairs by training seed).
    pub runs: Vec<Vec<Option<f64>>>,
    /// The results files read (several: one per training run, see [`definition`]).
    pub sources: Vec<PathBuf>,
    /// Results files the definition names that did not exist ([`load_partial`] only; their
    /// runs are all `None` in `runs`, so the pairing by training seed stays aligned).
    pub missing: Vec<PathBuf>,
    /// Generation seeds behind the numbers, summed over the runs.
    pub seeds: usize,
    pub inference_time: Option<InferenceTime>,
}

/// A loaded table, ready to render.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub def: TableDef,
    pub columns: Vec<Column>,
    pub rows: Vec<Row>,
}

impl Table {
    /// Per column, whether each row holds the best value: the best mean by the metric's
    /// direction among non-GT rows (ties all best); for a [`crate::Direction::Target`]
    /// column, the mean closest to the first GT row's (closest to 1 for a ratio), none
    /// without a GT row. `best[row][col]`.
    pub fn best(&self) -> Vec<Vec<bool>> {
        let mut best = vec![vec![false; self.columns.len()]; self.rows.len()];
        for (c, col) in self.columns.iter().enumerate() {
            let dir = col.direction();
            let target = if col.ratio {
                Some(1.0)
            } else {
                self.rows
                    .iter()
                    .find(|r| r.ground_truth)
                    .and_then(|r| r.cells[c])
                    .map(|cell| cell.mean)
            };
            let candidates = self
                .rows
                .iter()
                .enumerate()
                .filter(|(_, r)| !r.ground_truth)
                .filter_map(|(i, r)| r.cells[c].map(|cell| (i, cell.mean)));
            let top = candidates
                .clone()
                .map(|(_, v)| v)
                .reduce(|a, b| if dir.better(b, a, target) { b } else { a });
            // A target column without a target has no best value.
            let decided = dir != crate::Direction::Target || target.is_some();
            if let Some(top) = top.filter(|_| decided) {
                for (i, v) in candidates {
                    best[i][c] = match dir {
                        crate::Direction::Target => {
                            let t = target.expect("decided implies a target");
                            (v - t).abs() == (top - t).abs()
                        }
                        _ => v == top,
                    };
                }
            }
        }
        best
    }
}

/// One results file's part a row reads: its metrics, its ratios (none for a GT row), its
/// seed count and its timing.
type Block<'a> = (
    &'a BTreeMap<Metric, MetricSummary>,
    Option<&'a BTreeMap<Metric, MetricSummary>>,
    usize,
    Option<InferenceTime>,
);

/// Reads every row's results files (relative paths against `root`); a missing one is an
/// error ([`TableError::MissingResults`]).
pub fn load(def: TableDef, root: &Path) -> Result<Table, TableError> {
    load_with(def, root, false)
}

/// As [`load`], but a results file that does not exist yet is left out (a benchmark still
/// running: `dyad table --partial`): each row is made of the runs that exist, its missing ones
/// listed in [`Row::missing`]; the paired comparison pairs only the training seeds both rows
/// have. A row none of whose files exist is kept with empty cells.
pub fn load_partial(def: TableDef, root: &Path) -> Result<Table, TableError> {
    load_with(def, root, true)
}

fn load_with(def: TableDef, root: &Path, partial: bool) -> Result<Table, TableError> {
    let columns = def.column_specs();
    let mut cache: BTreeMap<PathBuf, SystemResults> = BTreeMap::new();
    let mut rows = Vec::new();
    for r in &def.rows {
        let mut runs = Vec::with_capacity(r.results.len());
        // Per definition entry: whether its file exists (the run's index in `runs` otherwise).
        let mut present = Vec::with_capacity(r.results.len());
        let mut missing = Vec::new();
        for results in &r.results {
            let path = if results.is_absolute() {
                results.clone()
            } else {
                root.join(results)
            };
            if !path.is_file() {
                if partial {
                    present.push(false);
                    missing.push(path);
                    continue;
                }
                return Err(TableError::MissingResults {
                    row: r.label.clone(),
                    path,
                });
            }
            present.push(true);
            if !cache.contains_key(&path) {
                let res = SystemResults::read(&path).map_err(|source| TableError::Results {
                    row: r.label.clone(),
                    source,
                })?;
                cache.insert(path.clone(), res);
            }
            runs.push(path);
        }
        let mut blocks: Vec<Block<'_>> = Vec::with_capacity(runs.len());
        for path in &runs {
            let res = &cache[path];
            blocks.push(if r.ground_truth {
                let gt = res
                    .ground_truth
                    .as_ref()
                    .ok_or_else(|| TableError::NoGroundTruth {
                        row: r.label.clone(),
                        path: path.clone(),
                    })?;
                (&gt.metrics, None, 1, None)
            } else {
                (
                    &res.metrics,
                    Some(&res.ratios),
                    res.seeds.len(),
                    res.inference_time.clone(),
                )
            });
        }
        // The GT row's ratio is 1 wherever the ground truth has one (`Metric::ratio_floor`).
        let unit = |m: Metric, s: &MetricSummary| {
            (s.mean.abs() >= m.ratio_floor() && s.mean.is_finite()).then(|| MetricSummary {
                mean: 1.0,
                ci95: 0.0,
                values: vec![1.0],
            })
        };
        let summary =
            |(metrics, ratios, _, _): &Block<'_>, col: &Column| -> Option<MetricSummary> {
                match (col.ratio, ratios) {
                    (false, _) => metrics.get(&col.metric).cloned(),
                    (true, Some(ratios)) => ratios.get(&col.metric).cloned(),
                    (true, None) => metrics.get(&col.metric).and_then(|s| unit(col.metric, s)),
                }
            };
        let cell = |col: &Column| -> Option<Cell> {
            if let [block] = blocks.as_slice() {
                return summary(block, col).map(|s| Cell {
                    mean: s.mean,
                    ci95: s.ci95,
                });
            }
            // Several runs: the CI is over the runs' means (module docs of `definition`).
            let means: Option<Vec<f64>> = blocks
                .iter()
                .map(|b| summary(b, col).map(|s| s.mean))
                .collect();
            MetricSummary::from_values(means?).map(|s| Cell {
                mean: s.mean,
                ci95: s.ci95,
            })
        };
        let mut block_means = blocks.iter().map(|b| {
            columns
                .iter()
                .map(|col| summary(b, col).map(|s| s.mean))
                .collect::<Vec<_>>()
        });
        let run_means = present
            .iter()
            .map(|&p| match p {
                true => block_means.next().expect("one block per present file"),
                false => vec![None; columns.len()],
            })
            .collect();
        rows.push(Row {
            label: r.label.clone(),
            ground_truth: r.ground_truth,
            cells: columns.iter().map(cell).collect(),
            runs: run_means,
            seeds: blocks.iter().map(|b| b.2).sum(),
            inference_time: blocks.first().and_then(|b| b.3.clone()),
            sources: runs,
            missing,
        });
    }
    Ok(Table { def, columns, rows })
}
