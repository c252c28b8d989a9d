//! The run folder (SPEC 5): what is written before step 0 and what `--resume`/`--overwrite`
//! are allowed to touch.
//!
//! ```text
//! <run>/config.toml      the resolved config (every value, after extends and --set)
//! <run>/run.json         config hash, source revision, config files, overrides, backend
//! <run>/log.jsonl  <run>/tensorboard/  <run>/loss.png  <run>/checkpoints/  <run>/best/
//! ```
//!
//! In: a path, a [`RunMode`] and the resolved config. Out: the folder ready for training. A
//! folder that already holds a run is refused unless the mode is `Resume` or `Overwrite`;
//! `Overwrite` deletes only the entries listed above, never anything else in the folder.

use std::path::{Path, PathBuf};

use dyad_data::dataset::cache::Fingerprint;
use dyad_fs::atomic::write_atomic;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigSource, ExperimentConfig};
use crate::error::{TrainError, io};

/// The source revision this binary was built from.
pub const SOURCE_REVISION: &str = env!("DYAD_SOURCE_REVISION");

/// How to treat an existing run folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunMode {
    /// A new run; an existing run there is an error.
    New,
    /// Continue the run there from its newest complete checkpoint.
    Resume,
    /// Delete the run there and start again.
    Overwrite,
}

/// `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub name: String,
    pub config_hash: String,
    pub source_revision: String,
    pub dyad_version: String,
    pub config_files: Vec<PathBuf>,
    pub overrides: Vec<String>,
    pub backend: String,
    pub devices: usize,
    pub started_unix: u64,
}

const OWNED: [&str; 7] = [
    "config.toml",
    "run.json",
    "log.jsonl",
    "tensorboard",
    "loss.png",
    "checkpoints",
    "best",
];

/// The hash of a resolved config (FNV-1a over its TOML).
pub fn config_hash(config: &ExperimentConfig) -> String {
    let mut f = Fingerprint::default();
    f.add_str(&config.to_toml());
    format!("{:016x}", f.finish())
}

/// Whether `path` holds (part of) a run.
pub fn holds_run(path: &Path) -> bool {
    OWNED.iter().any(|e| path.join(e).exists())
}

fn remove_run(path: &Path) -> Result<(), TrainError> {
    for entry in OWNED {
        let p = path.join(entry);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).map_err(io(&p))?;
        } else if p.exists() {
            std::fs::remove_file(&p).map_err(io(&p))?;
        }
    }
    for e in std::fs::read_dir(path).into_iter().flatten().flatten() {
        if e.file_name()
            .to_string_lossy()
            .starts_with("config.resumed-")
        {
            std::fs::remove_file(e.path()).map_err(io(&e.path()))?;
        }
    }
    Ok(())
}

/// Writes the resolved config and `run.json` of a new run (after checking the mode).
pub fn create(
    path: &Path,
    mode: RunMode,
    config: &ExperimentConfig,
    source: &ConfigSource,
    backend: &str,
) -> Result<(), TrainError> {
    match mode {
        RunMode::New if holds_run(path) => {
            return Err(TrainError::RunExists {
                path: path.to_path_buf(),
            });
        }
        RunMode::Overwrite => remove_run(path)?,
        _ => {}
    }
    std::fs::create_dir_all(path).map_err(io(path))?;
    let toml_path = path.join("config.toml");
    let header = format!(
        "# Resolved config of run `{}` (every value; written by dyad {} at revision {}).\n",
        config.experiment.name,
        env!("CARGO_PKG_VERSION"),
        SOURCE_REVISION
    );
    write_atomic(
        &toml_path,
        format!("{header}{}", config.to_toml()).as_bytes(),
    )
    .map_err(io(&toml_path))?;
    let info = RunInfo {
        name: config.experiment.name.clone(),
        config_hash: config_hash(config),
        source_revision: SOURCE_REVISION.to_string(),
        dyad_version: env!("CARGO_PKG_VERSION").to_string(),
        config_files: source.files.clone(),
        overrides: source.overrides.clone(),
        backend: backend.to_string(),
        devices: config.train.devices,
        started_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    };
    let json_path = path.join("run.json");
    write_atomic(
        &json_path,
        &serde_json::to_vec_pretty(&info).expect("run info serialises"),
    )
    .map_err(io(&json_path))
}

/// The config a run folder was started with.
pub fn read_config(path: &Path) -> Result<ExperimentConfig, TrainError> {
    let p = path.join("config.toml");
    if !p.is_file() {
        return Err(TrainError::NoCheckpoint {
            path: path.to_path_buf(),
            reason: "no config.toml: not a dyad run folder".into(),
        });
    }
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    Ok(crate::config::load_str(&text, &[])?)
}

/// On resume with a config that differs (other than architecture, which is refused earlier),
/// keeps the new resolved config next to the original.
pub fn note_resumed_config(
    path: &Path,
    step: u64,
    config: &ExperimentConfig,
) -> Result<Option<PathBuf>, TrainError> {
    let original = read_config(path)?;
    if original == *config {
        return Ok(None);
    }
    let p = path.join(format!("config.resumed-{step:08}.toml"));
    write_atomic(&p, config.to_toml().as_bytes()).map_err(io(&p))?;
    Ok(Some(p))
}
