//! # dyad-sweep — a base config and a grid or list of variants, run as named runs (SPEC 5), without Burn
//!
//! `dyad sweep <sweep.toml> [--jobs N] [--slurm out.sh] [--dry-run]` turns one sweep file into
//! training runs. Data flow:
//!
//! ```text
//! sweep.toml --SweepSpec::load--> SweepSpec --expand--> Sweep { dir, runs: [SweepRun] }
//!   Sweep + command builder --runner::run--------> child processes (N at a time),
//!                                                 logs/<run>.log, manifest.{csv,json}
//!   Sweep + command builder --plan::dry_run------> the command lines, nothing run
//!   Sweep + command builder --slurm::write_slurm-> an sbatch array script + the manifest
//! ```
//!
//! Modules: `spec` (the sweep file, [`SweepSpec`], and its expansion into [`SweepRun`]s),
//! `values` (TOML values as `--set` text and as pieces of run names), `manifest` (the
//! [`Manifest`] of run statuses, JSON + CSV), `plan` (what a launch does with each run:
//! [`Launch`], [`SkipReason`], [`dry_run`]), `runner` (the child processes, N at a time:
//! [`run`]), `slurm` (the sbatch array script: [`write_slurm`]) and `shell` (POSIX quoting of
//! the command lines that dry runs, logs and Slurm print).
//!
//! The command builder is the caller's (`FnMut(&SweepRun, Launch) -> Command`): the CLI makes
//! `dyad train --config <config> --set <override>... --output <run_dir>`, so this module knows nothing
//! about training (it links neither the trainer nor Burn) and its tests run fake commands.
//!
//! ## The sweep file
//!
//! ```toml
//! name = "ablation"               # sweep name: runs go to <out>/<name>/<run>
//! base = "../base.toml"           # experiment config, relative to the sweep file's folder
//! out = "runs/sweeps"             # optional (this default); relative to the working dir;
//!                                 # the CLI's --out replaces it
//! set = ["train.max_steps=20000"] # optional: overrides for every run
//!
//! [grid]                          # optional: cartesian product, keys in file order
//! "train.lr" = [1e-4, 5e-4]
//! "model.transformer.d_model" = [256, 512]
//!
//! [[runs]]                        # optional: named variants
//! name = "full"
//! [[runs]]
//! name = "wo_ref_mot"
//! set = ["model.partner_motion=false"]
//! [[runs]]
//! name = "wo_sct"
//! config = "../ablations/wo_sct.toml"   # replaces `base` for this run
//!
//! [slurm]                         # optional: used by --slurm only
//! max_parallel = 4                # `#SBATCH --array=0-(N-1)%4` (--jobs replaces it)
//! sbatch = ["--gres=gpu:1", "--time=2-00:00:00"]   # extra #SBATCH lines
//! setup = ["module load cuda"]    # shell lines run before the selected command
//! ```
//!
//! Expansion (decisions recorded here):
//! - With both grid and runs, every run is crossed with every grid point: `<run>-<point>`,
//!   runs outer, grid points inner, the first grid key slowest. Grid only: the points on `base`,
//!   named `<point>`. Runs only: the runs. Neither: an error. This order is the manifest's and
//!   the Slurm array index.
//! - A point's name joins one piece per key with `_`: the key's last segment, then the value;
//!   numbers directly (`lr1e-4`, `d_model256`), other values after `-`
//!   (`condition_tokens-merged`); see [`values::name_part`]. So the example above gives
//!   `full-lr1e-4_d_model256`, ..., `wo_sct-lr5e-4_d_model512`.
//! - Overrides are `key=value` strings whose value is TOML (`train.lr=0.0001`,
//!   `model.condition_tokens="merged"`), in the order sweep `set`, run `set`, grid point; a key
//!   both fixed by a `set` and varied by the grid is an error (the grid would silently win).
//! - Names are folder-safe (`A-Za-z0-9._-`) and unique; unknown keys anywhere are errors that
//!   name the key; config files must exist when the sweep is expanded.
//!
//! ## Manifest and re-launching
//! `<sweep dir>/manifest.json` (read back by a re-launch) and `manifest.csv` (for people and
//! pandas) list index, name, config, overrides, run dir, log, status
//! (`pending|running|done|failed(code)|skipped`), seconds. Both are rewritten atomically after
//! every change. A re-launch skips runs that are `done` with the same definition unless
//! `force`; an interrupted (`running`) or failed run is started again as [`Launch::Retry`], a
//! done run forced or a run whose definition changed as [`Launch::Redo`]. `only` limits a
//! launch to named runs (the others keep their status, or are `skipped` if they never ran).
//! A Slurm script starts every run as [`Launch::New`] and does not update the manifest.

mod manifest;
mod plan;
mod runner;
mod shell;
mod slurm;
mod spec;
mod values;

use std::path::PathBuf;

pub use manifest::{Manifest, ManifestEntry, RunStatus, UnknownRunStatus};
pub use plan::{Launch, RunOptions, SkipReason, dry_run};
pub use runner::{Progress, ProgressEvent, RunFailure, SweepOutcome, run};
pub use shell::ShellError;
pub use slurm::{SlurmOptions, SlurmSection, slurm_script, write_slurm};
pub use spec::{GridAxis, RunSpec, Sweep, SweepRun, SweepSpec};

/// Everything that can go wrong in a sweep; each message names the file, key or run involved.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The sweep file is not TOML or does not have the sweep file's shape (unknown key, wrong
    /// type); the message comes from `toml` and names the key, line and column.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The sweep file.
        path: PathBuf,
        /// What is wrong, with the place in the file.
        message: String,
    },
    /// A key of the sweep file has a value that cannot be used.
    #[error("{}: `{key}` {message}", path.display())]
    Invalid {
        /// The sweep file.
        path: PathBuf,
        /// The key, as a path in the file (`runs[2].set[0]`).
        key: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// A config file named by the sweep does not exist.
    #[error(
        "{}: `{key}` names {}, which does not exist (paths in a sweep file are relative to its \
         folder)",
        path.display(),
        config.display()
    )]
    MissingConfig {
        /// The sweep file.
        path: PathBuf,
        /// `base` or `runs[i].config`.
        key: String,
        /// The config path as resolved.
        config: PathBuf,
    },
    /// Two runs have the same name (explicitly, or a grid point's values name alike).
    #[error("{}: more than one run is named `{name}`; run names must be unique", path.display())]
    DuplicateName {
        /// The sweep file.
        path: PathBuf,
        /// The repeated name.
        name: String,
    },
    /// The sweep has neither a grid nor runs.
    #[error("{}: the sweep has no runs; add a [grid] table or [[runs]] entries", path.display())]
    Empty {
        /// The sweep file.
        path: PathBuf,
    },
    /// A file or folder could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An existing manifest cannot be read back.
    #[error("{}: not a readable sweep manifest ({message}); move it away to start afresh", path.display())]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        message: String,
        /// The JSON error behind `message`, when the file is not the manifest's JSON.
        #[source]
        cause: Option<serde_json::Error>,
    },
    /// Options from the command line that cannot work (`--jobs 0`, an unknown `--only` run).
    #[error("{0}")]
    Options(String),
    /// A Slurm script cannot express this sweep (non-UTF-8 argument, unquotable path).
    #[error("cannot write a Slurm script: {0}")]
    Slurm(String),
    /// A run's command cannot be written as a line of the Slurm script.
    #[error("cannot write a Slurm script: run `{run}`: {source}")]
    SlurmCommand {
        /// The run's name.
        run: String,
        /// Why its command has no shell form.
        source: shell::ShellError,
    },
    /// Another process runs a sweep in the same folder.
    #[error(transparent)]
    Lock(#[from] dyad_fs::lock::LockError),
}
