//! The sweep file (`experiments/sweeps/*.toml`) and its expansion into named runs.
//!
//! In: a TOML file (format in the [module docs](super)). Out: a validated [`SweepSpec`], and
//! from it a [`Sweep`]: the sweep folder plus one [`SweepRun`] (name, config file, `--set`
//! overrides, run folder) per run, in a fixed order that is also the Slurm array index.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::{Spanned, Value};

use super::SweepError;
use super::slurm::SlurmSection;
use super::values::{is_dotted_key, is_safe_name, name_part, override_text};

/// Where sweeps go when neither the file's `out` nor the CLI's `--out` says (relative to the
/// working directory, next to `runs/` of single training runs).
pub const DEFAULT_OUT: &str = "runs/sweeps";

/// Most runs one sweep may expand to: more is almost surely a typo in the grid, and would
/// only fill the disk with run folders.
pub const MAX_RUNS: usize = 10_000;

/// The file as written; [`SweepSpec::parse`] validates it into a [`SweepSpec`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    base: Option<PathBuf>,
    out: Option<PathBuf>,
    #[serde(default)]
    set: Vec<String>,
    /// Keys come sorted out of `toml` (no `preserve_order`); spans give back the file order.
    #[serde(default)]
    grid: BTreeMap<String, Spanned<Value>>,
    #[serde(default)]
    runs: Vec<RunFile>,
    #[serde(default)]
    slurm: SlurmSection,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunFile {
    name: String,
    config: Option<PathBuf>,
    #[serde(default)]
    set: Vec<String>,
}

/// A validated sweep file. Paths in it are already resolved against the sweep file's folder,
/// except `out`, which is relative to the working directory (the CLI's `--out` replaces it).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// The sweep file, as given to [`SweepSpec::load`].
    pub path: PathBuf,
    /// Sweep name: the folder under `out` that holds the runs, the manifest and the logs.
    pub name: String,
    /// Experiment config of every run without its own `config`.
    pub base: Option<PathBuf>,
    /// Parent folder of the sweep folder.
    pub out: PathBuf,
    /// Overrides applied to every run, first.
    pub set: Vec<String>,
    /// Grid axes in file order; every run is crossed with every point of their product.
    pub grid: Vec<GridAxis>,
    /// Explicit named variants in file order (empty: the grid alone, on `base`).
    pub runs: Vec<RunSpec>,
    /// `[slurm]` settings for `--slurm` (array throttle, extra `#SBATCH` lines, setup lines).
    pub slurm: SlurmSection,
}

/// One grid key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    /// Dotted config key, e.g. `train.lr`.
    pub key: String,
    /// The values, in file order (never empty).
    pub values: Vec<Value>,
}

/// One `[[runs]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Run name (a safe folder name).
    pub name: String,
    /// Its own experiment config instead of `base` (resolved against the sweep file).
    pub config: Option<PathBuf>,
    /// Its overrides, applied after the sweep's `set` and before the grid point's.
    pub set: Vec<String>,
}

/// An expanded sweep: where it lives and what it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// Sweep name.
    pub name: String,
    /// The sweep file it came from.
    pub file: PathBuf,
    /// `<out>/<name>`: manifest, logs, the Slurm output and (by default) the run folders.
    pub dir: PathBuf,
    /// The runs in expansion order (runs outer, grid points inner, last grid key fastest).
    pub runs: Vec<SweepRun>,
}

/// One training run of a sweep: `dyad train --config <config> --set <overrides>... --output <run_dir>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRun {
    /// Unique, folder-safe name.
    pub name: String,
    /// Experiment config file (canonical absolute path; it exists at expansion time).
    pub config: PathBuf,
    /// `key=value` overrides in order (later ones win): sweep `set`, run `set`, grid point.
    pub overrides: Vec<String>,
    /// `<sweep dir>/<name>`.
    pub run_dir: PathBuf,
}

impl SweepSpec {
    /// Reads and validates a sweep file.
    pub fn load(path: &Path) -> Result<Self, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Validates sweep-file text; `path` names the file in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SweepError> {
        let file: SweepFile = toml::from_str(text).map_err(|e| SweepError::Parse {
            path: path.to_owned(),
            message: dyad_fs::toml_error::one_line(text, &e),
        })?;
        let invalid = |key: &str, message: String| SweepError::Invalid {
            path: path.to_owned(),
            key: key.to_owned(),
            message,
        };
        check_name(&file.name, "name", path)?;
        check_overrides(&file.set, "set", path)?;

        let mut grid: Vec<(usize, GridAxis)> = Vec::new();
        for (key, spanned) in file.grid {
            let start = spanned.span().start;
            let key_path = format!("grid.\"{key}\"");
            if !is_dotted_key(&key) {
                return Err(invalid(
                    &key_path,
                    "is not a dotted config key (a.b.c)".into(),
                ));
            }
            let values = match spanned.into_inner() {
                Value::Array(values) if !values.is_empty() => values,
                Value::Array(_) => return Err(invalid(&key_path, "has no values".into())),
                other => {
                    return Err(invalid(
                        &key_path,
                        format!("must be an array of values, e.g. [1e-4, 5e-4], not {other}"),
                    ));
                }
            };
            grid.push((start, GridAxis { key, values }));
        }
        grid.sort_by_key(|(start, _)| *start);
        let grid: Vec<GridAxis> = grid.into_iter().map(|(_, axis)| axis).collect();
        let points = grid
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .filter(|&n| n.saturating_mul(file.runs.len().max(1)) <= MAX_RUNS);
        if points.is_none() {
            return Err(invalid(
                "grid",
                format!("expands to more than {MAX_RUNS} runs; split the sweep"),
            ));
        }

        let dir = path.parent().unwrap_or(Path::new(""));
        let mut names = HashSet::new();
        let mut runs = Vec::with_capacity(file.runs.len());
        for (i, run) in file.runs.into_iter().enumerate() {
            check_name(&run.name, &format!("runs[{i}].name"), path)?;
            if !names.insert(run.name.clone()) {
                return Err(SweepError::DuplicateName {
                    path: path.to_owned(),
                    name: run.name,
                });
            }
            check_overrides(&run.set, &format!("runs[{i}].set"), path)?;
            if run.config.is_none() && file.base.is_none() {
                return Err(invalid(
                    &format!("runs[{i}]"),
                    format!(
                        "(run `{}`) has no `config`, and the sweep has no `base`",
                        run.name
                    ),
                ));
            }
            runs.push(RunSpec {
                name: run.name,
                config: run.config.map(|c| dir.join(c)),
                set: run.set,
            });
        }
        if runs.is_empty() && grid.is_empty() {
            return Err(SweepError::Empty {
                path: path.to_owned(),
            });
        }
        if runs.is_empty() && file.base.is_none() {
            return Err(invalid(
                "base",
                "is missing: a grid without [[runs]] runs on `base`".into(),
            ));
        }
        // A grid key that is also fixed by `set` would be silently overridden by the grid.
        for axis in &grid {
            let fixed = std::iter::once(("set".to_owned(), &file.set)).chain(
                runs.iter()
                    .enumerate()
                    .map(|(i, r)| (format!("runs[{i}].set"), &r.set)),
            );
            for (where_, set) in fixed {
                if set.iter().any(|s| override_key(s) == axis.key) {
                    return Err(invalid(
                        &where_,
                        format!(
                            "sets `{}`, which the grid varies; drop one of them",
                            axis.key
                        ),
                    ));
                }
            }
        }
        Ok(Self {
            path: path.to_owned(),
            name: file.name,
            base: file.base.map(|b| dir.join(b)),
            out: file.out.unwrap_or_else(|| PathBuf::from(DEFAULT_OUT)),
            set: file.set,
            grid,
            runs,
            slurm: file.slurm,
        })
    }

    /// `<out>/<name>`.
    pub fn sweep_dir(&self) -> PathBuf {
        self.out.join(&self.name)
    }

    /// Number of grid points (1 without a grid).
    pub fn grid_points(&self) -> usize {
        self.grid.iter().map(|a| a.values.len()).product()
    }

    /// Expands into runs: every `[[runs]]` entry (or one unnamed run on `base`) crossed with
    /// every grid point, named `<run>-<point>` (`<run>` or `<point>` alone when the other is
    /// absent). Config files must exist. Errors on names that collide or are not folder-safe.
    pub fn expand(&self) -> Result<Sweep, SweepError> {
        let points = self.grid_point_list();
        let implicit;
        let runs: &[RunSpec] = if self.runs.is_empty() {
            implicit = [RunSpec {
                name: String::new(),
                config: None,
                set: Vec::new(),
            }];
            &implicit
        } else {
            &self.runs
        };
        let sweep_dir = self.sweep_dir();
        let mut seen = HashSet::new();
        let mut out = Vec::with_capacity(runs.len() * points.len());
        for (i, run) in runs.iter().enumerate() {
            let (key, config) = match &run.config {
                Some(c) => (format!("runs[{i}].config"), c),
                None => (
                    "base".to_owned(),
                    self.base.as_ref().expect("parse requires base"),
                ),
            };
            let config = std::fs::canonicalize(config).map_err(|_| SweepError::MissingConfig {
                path: self.path.clone(),
                key,
                config: config.clone(),
            })?;
            for (point_name, point_set) in &points {
                let name = match (run.name.is_empty(), point_name.is_empty()) {
                    (true, _) => point_name.clone(),
                    (false, true) => run.name.clone(),
                    (false, false) => format!("{}-{point_name}", run.name),
                };
                if !is_safe_name(&name) {
                    return Err(SweepError::Invalid {
                        path: self.path.clone(),
                        key: "grid".into(),
                        message: format!(
                            "gives run name `{name}`, which is not a safe folder name \
                             (A-Za-z0-9._-, at most {} characters); use [[runs]] with names",
                            super::values::MAX_RUN_NAME_CHARS
                        ),
                    });
                }
                if !seen.insert(name.clone()) {
                    return Err(SweepError::DuplicateName {
                        path: self.path.clone(),
                        name,
                    });
                }
                let overrides = self
                    .set
                    .iter()
                    .chain(&run.set)
                    .chain(point_set)
                    .cloned()
                    .collect();
                out.push(SweepRun {
                    run_dir: sweep_dir.join(&name),
                    name,
                    config: config.clone(),
                    overrides,
                });
            }
        }
        Ok(Sweep {
            name: self.name.clone(),
            file: self.path.clone(),
            dir: sweep_dir,
            runs: out,
        })
    }

    /// Grid points as (name, overrides), first key slowest; one empty point without a grid.
    fn grid_point_list(&self) -> Vec<(String, Vec<String>)> {
        let mut points = vec![(Vec::<String>::new(), Vec::<String>::new())];
        for axis in &self.grid {
            points = points
                .into_iter()
                .flat_map(|(names, sets)| {
                    axis.values.iter().map(move |v| {
                        let mut names = names.clone();
                        let mut sets = sets.clone();
                        names.push(name_part(&axis.key, v));
                        sets.push(override_text(&axis.key, v));
                        (names, sets)
                    })
                })
                .collect();
        }
        points
            .into_iter()
            .map(|(names, sets)| (names.join("_"), sets))
            .collect()
    }
}

/// The key of a `key=value` override (trimmed), or the whole text when it has no `=`.
pub fn override_key(text: &str) -> &str {
    text.split_once('=').map_or(text, |(k, _)| k).trim()
}

fn check_name(name: &str, key: &str, path: &Path) -> Result<(), SweepError> {
    if is_safe_name(name) {
        return Ok(());
    }
    Err(SweepError::Invalid {
        path: path.to_owned(),
        key: key.to_owned(),
        message: format!(
            "= `{name}` is not a safe folder name: use A-Za-z0-9 . _ -, not first . or -, at most {} \
             characters",
            super::values::MAX_RUN_NAME_CHARS
        ),
    })
}

fn check_overrides(set: &[String], key: &str, path: &Path) -> Result<(), SweepError> {
    for (i, text) in set.iter().enumerate() {
        let ok = text
            .split_once('=')
            .is_some_and(|(k, v)| is_dotted_key(k.trim()) && !v.trim().is_empty());
        if !ok {
            return Err(SweepError::Invalid {
                path: path.to_owned(),
                key: format!("{key}[{i}]"),
                message: format!("= `{text}` is not an override of the form `a.b.c=value`"),
            });
        }
    }
    Ok(())
}

/// A sweep `abl` of runs named `names` under `dir`, each `base.toml` with one override (for
/// the tests of the sweep modules).
#[cfg(test)]
pub(crate) fn test_sweep(dir: &Path, names: &[&str]) -> Sweep {
    let sweep_dir = dir.join("abl");
    Sweep {
        name: "abl".into(),
        file: dir.join("abl.toml"),
        runs: names
            .iter()
            .map(|name| SweepRun {
                name: name.to_string(),
                config: dir.join("base.toml"),
                overrides: vec![format!("x.name=\"{name}\"")],
                run_dir: sweep_dir.join(name),
            })
            .collect(),
        dir: sweep_dir,
    }
}

#[cfg(test)]
mod tests;
