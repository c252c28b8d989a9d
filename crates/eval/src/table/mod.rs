//! The paper's tables from results files: a [`TableDef`] (`experiments/tables/*.toml`) names
//! column groups of metrics and rows, each row one results file of `dyad eval`
//! ([`crate::results::SystemResults`]) or its ground-truth block; [`load`] reads them into a
//! [`Table`] of mean ± 95 % CI cells, and [`render`] writes Markdown, CSV and LaTeX with an
//! arrow per column, the best non-GT value of each column in bold, the GT row, and the paper's
//! published numbers as a separate labelled block (never mixed into our rows).

pub mod definition;
pub mod render;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use definition::{Group, PaperBlock, PaperRow, RowDef, TableDef};

use crate::metric::Metric;
use crate::metrics::inference_time::InferenceTime;
use crate::results::{ResultsError, SystemResults};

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
    /// The results file read.
    pub source: PathBuf,
    /// Seeds behind the numbers.
    pub seeds: usize,
    pub inference_time: Option<InferenceTime>,
}

/// A loaded table, ready to render.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub def: TableDef,
    pub columns: Vec<Metric>,
    pub rows: Vec<Row>,
}

impl Table {
    /// Per column, whether each row holds the best value: the best mean by the metric's
    /// direction among non-GT rows (ties all best). `best[row][col]`.
    pub fn best(&self) -> Vec<Vec<bool>> {
        let mut best = vec![vec![false; self.columns.len()]; self.rows.len()];
        for (c, m) in self.columns.iter().enumerate() {
            let dir = m.direction();
            let candidates = self
                .rows
                .iter()
                .enumerate()
                .filter(|(_, r)| !r.ground_truth)
                .filter_map(|(i, r)| r.cells[c].map(|cell| (i, cell.mean)));
            let top = candidates
                .clone()
                .map(|(_, v)| v)
                .reduce(|a, b| if dir.better(b, a) { b } else { a });
            if let Some(top) = top {
                for (i, v) in candidates {
                    best[i][c] = v == top;
                }
            }
        }
        best
    }
}

/// Reads every row's results file (relative paths against `root`).
pub fn load(def: TableDef, root: &Path) -> Result<Table, TableError> {
    let columns = def.columns();
    let mut cache: BTreeMap<PathBuf, SystemResults> = BTreeMap::new();
    let mut rows = Vec::new();
    for r in &def.rows {
        let path = if r.results.is_absolute() {
            r.results.clone()
        } else {
            root.join(&r.results)
        };
        if !path.is_file() {
            return Err(TableError::MissingResults {
                row: r.label.clone(),
                path,
            });
        }
        if !cache.contains_key(&path) {
            let res = SystemResults::read(&path).map_err(|source| TableError::Results {
                row: r.label.clone(),
                source,
            })?;
            cache.insert(path.clone(), res);
        }
        let res = &cache[&path];
        let (metrics, seeds, timing) = if r.ground_truth {
            let gt = res
                .ground_truth
                .as_ref()
                .ok_or_else(|| TableError::NoGroundTruth {
                    row: r.label.clone(),
                    path: path.clone(),
                })?;
            (&gt.metrics, 1, None)
        } else {
            (&res.metrics, res.seeds.len(), res.inference_time.clone())
        };
        rows.push(Row {
            label: r.label.clone(),
            ground_truth: r.ground_truth,
            cells: columns
                .iter()
                .map(|m| {
                    metrics.get(m).map(|s| Cell {
                        mean: s.mean,
                        ci95: s.ci95,
                    })
                })
                .collect(),
            source: path,
            seeds,
            inference_time: timing,
        });
    }
    Ok(Table { def, columns, rows })
}
