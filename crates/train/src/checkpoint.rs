//! Checkpoints (SPEC 5): the only place that touches Burn's record API.
//!
//! ```text
//! <run>/checkpoints/step-00001000/
//!     motion.bpk  motion_ema.bpk  motion_optim.bpk        (per trained model: weights, EMA, AdamW)
//!     trajectory.bpk  trajectory_ema.bpk  trajectory_optim.bpk
//!     state.json                                          (step, seed, data position, best, architecture)
//!     COMPLETE                                            (file names and sizes; written last)
//! <run>/best/                                             (the same layout: best validation loss)
//! ```
//!
//! A checkpoint is written into `checkpoints/.tmp-step-XXXXXXXX/`, every file synced, the
//! `COMPLETE` marker written last, and then the folder renamed into place (atomic). A process
//! killed at any moment leaves either no new checkpoint (a `.tmp-*` folder that is ignored and
//! cleaned up) or a complete one. [`latest`] picks the newest folder whose marker exists and
//! whose files have the sizes the marker lists, so a checkpoint that `--resume` would pick can
//! always be loaded.
//!
//! RNG state: every random stream of a run is keyed by (seed, stream, step) (see
//! [`crate::seeding`]), so the seed and the step are the whole RNG state; they are saved.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use dyad_data::atomic::write_atomic;
use dyad_data::failpoint;
use dyad_model::{MotionDenoiserConfig, TrajectoryModelConfig};
use serde::{Deserialize, Serialize};

use crate::error::{TrainError, io};

/// The folder of numbered checkpoints in a run.
pub const CHECKPOINTS: &str = "checkpoints";
/// The folder of the best checkpoint in a run.
pub const BEST: &str = "best";
/// The completion marker.
pub const MARKER: &str = "COMPLETE";
const STATE: &str = "state.json";
const FORMAT: u32 = 1;

/// What must not change between a checkpoint and the config that resumes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    pub motion: Option<MotionDenoiserConfig>,
    pub trajectory: Option<TrajectoryModelConfig>,
    pub diffusion_steps: usize,
}

impl Architecture {
    /// The first difference, as a sentence, or `None`.
    pub fn difference(&self, other: &Architecture) -> Option<String> {
        if self.diffusion_steps != other.diffusion_steps {
            return Some(format!(
                "diffusion.steps is {} in the checkpoint and {} in the config",
                self.diffusion_steps, other.diffusion_steps
            ));
        }
        for (name, a, b) in [
            (
                "model (motion denoiser)",
                show(&self.motion),
                show(&other.motion),
            ),
            (
                "trajectory",
                show(&self.trajectory),
                show(&other.trajectory),
            ),
        ] {
            if a != b {
                return Some(format!(
                    "the {name} architecture differs: checkpoint {a}, config {b}"
                ));
            }
        }
        None
    }
}

/// A compact one-line JSON rendering for messages.
fn show<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_default()
}

/// The best validation loss so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Best {
    pub step: u64,
    pub loss: f64,
}

/// `state.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    pub format: u32,
    /// Optimiser steps completed; a resumed run continues with this step index.
    pub step: u64,
    pub seed: u64,
    /// Data position of the next step: (epoch, index within the epoch).
    pub data_epoch: u64,
    pub data_index: usize,
    pub best: Option<Best>,
    pub config_hash: String,
    pub architecture: Architecture,
    pub dyad_version: String,
}

impl CheckpointState {
    /// A state of the current format.
    pub fn new(
        step: u64,
        seed: u64,
        data: (u64, usize),
        best: Option<Best>,
        config_hash: String,
        architecture: Architecture,
    ) -> Self {
        CheckpointState {
            format: FORMAT,
            step,
            seed,
            data_epoch: data.0,
            data_index: data.1,
            best,
            config_hash,
            architecture,
            dyad_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

fn ck_err(path: &Path, message: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

fn sync_file(path: &Path) -> Result<u64, TrainError> {
    let f = std::fs::File::open(path).map_err(io(path))?;
    f.sync_all().map_err(io(path))?;
    Ok(f.metadata().map_err(io(path))?.len())
}

fn sync_dir(path: &Path) {
    // Directory fsync makes the rename durable; not every filesystem supports it.
    if let Ok(d) = std::fs::File::open(path) {
        let _ = d.sync_all();
    }
}

/// Writes one checkpoint folder.
pub struct CheckpointWriter {
    tmp: PathBuf,
    target: PathBuf,
    files: BTreeMap<String, u64>,
}

impl CheckpointWriter {
    /// Starts `checkpoints/step-<step>` of `run_dir`.
    pub fn numbered(run_dir: &Path, step: u64) -> Result<Self, TrainError> {
        let parent = run_dir.join(CHECKPOINTS);
        Self::begin(&parent, &step_name(step), parent.join(step_name(step)))
    }

    /// Starts `best/` of `run_dir`.
    pub fn best(run_dir: &Path) -> Result<Self, TrainError> {
        Self::begin(run_dir, BEST, run_dir.join(BEST))
    }

    fn begin(parent: &Path, name: &str, target: PathBuf) -> Result<Self, TrainError> {
        let tmp = parent.join(format!(".tmp-{name}"));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
        Ok(CheckpointWriter {
            tmp,
            target,
            files: BTreeMap::new(),
        })
    }

    /// Saves a module as `<name>.bpk`.
    pub fn module<M: Module + Clone>(&mut self, name: &str, module: &M) -> Result<(), TrainError> {
        let file = format!("{name}.bpk");
        let path = self.tmp.join(&file);
        failpoint::hit("checkpoint.module", &path).map_err(io(&path))?;
        module
            .clone()
            .save_file(&path)
            .map_err(|e| ck_err(&path, e))?;
        self.files.insert(file, sync_file(&path)?);
        Ok(())
    }

    /// Saves an optimiser's state as `<name>.bpk`.
    pub fn optimizer(&mut self, name: &str, optim: &ModuleOptimizer) -> Result<(), TrainError> {
        let file = format!("{name}.bpk");
        let path = self.tmp.join(&file);
        failpoint::hit("checkpoint.module", &path).map_err(io(&path))?;
        optim.save(&path).map_err(|e| ck_err(&path, e))?;
        self.files.insert(file, sync_file(&path)?);
        Ok(())
    }

    /// Writes `state.json` and the marker, and moves the folder into place.
    pub fn finish(mut self, state: &CheckpointState) -> Result<PathBuf, TrainError> {
        let path = self.tmp.join(STATE);
        let json = serde_json::to_vec_pretty(state).expect("the checkpoint state serialises");
        write_atomic(&path, &json).map_err(io(&path))?;
        self.files.insert(STATE.into(), sync_file(&path)?);
        let marker = self.tmp.join(MARKER);
        failpoint::hit("checkpoint.before-marker", &self.target).map_err(io(&marker))?;
        write_atomic(
            &marker,
            &serde_json::to_vec_pretty(&self.files).expect("a map of sizes serialises"),
        )
        .map_err(io(&marker))?;
        sync_dir(&self.tmp);
        failpoint::hit("checkpoint.before-rename", &self.target).map_err(io(&self.target))?;
        let old = self
            .target
            .with_file_name(format!(".old-{}", file_name(&self.target)));
        if self.target.exists() {
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(io(&old))?;
            }
            std::fs::rename(&self.target, &old).map_err(io(&self.target))?;
        }
        std::fs::rename(&self.tmp, &self.target).map_err(io(&self.target))?;
        if let Some(parent) = self.target.parent() {
            sync_dir(parent);
        }
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        Ok(std::mem::take(&mut self.target))
    }
}

impl Drop for CheckpointWriter {
    /// A writer dropped before [`CheckpointWriter::finish`] moved its folder into place (a
    /// failed write: disk full, read-only folder) removes its temporary folder.
    fn drop(&mut self) {
        if !self.target.as_os_str().is_empty() && self.tmp.exists() {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// `step-00001000`.
pub fn step_name(step: u64) -> String {
    format!("step-{step:08}")
}

/// A complete checkpoint on disk.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub dir: PathBuf,
    pub state: CheckpointState,
}

impl Checkpoint {
    /// Opens `dir` if its marker exists and every file it lists has the listed size.
    pub fn open(dir: &Path) -> Result<Checkpoint, TrainError> {
        let marker = dir.join(MARKER);
        let text = std::fs::read(&marker)
            .map_err(|_| ck_err(dir, "no completion marker (an interrupted write)"))?;
        let files: BTreeMap<String, u64> =
            serde_json::from_slice(&text).map_err(|e| ck_err(&marker, e))?;
        for (file, size) in &files {
            let path = dir.join(file);
            let found = std::fs::metadata(&path)
                .map(|m| m.len())
                .map_err(|_| ck_err(&path, "listed in the marker but missing"))?;
            if found != *size {
                return Err(ck_err(
                    &path,
                    format!("{found} bytes, the marker says {size}"),
                ));
            }
        }
        let path = dir.join(STATE);
        let state: CheckpointState =
            serde_json::from_slice(&std::fs::read(&path).map_err(io(&path))?)
                .map_err(|e| ck_err(&path, e))?;
        if state.format != FORMAT {
            return Err(ck_err(
                &path,
                format!("format {} (this dyad reads {FORMAT})", state.format),
            ));
        }
        Ok(Checkpoint {
            dir: dir.to_path_buf(),
            state,
        })
    }

    /// Loads `<name>.bpk` into `module` (same architecture; parameter ids restored).
    pub fn module<M: Module>(&self, name: &str, module: M) -> Result<M, TrainError> {
        let path = self.dir.join(format!("{name}.bpk"));
        module.try_load_file(&path).map_err(|e| ck_err(&path, e))
    }

    /// Loads the optimiser state `<name>.bpk`.
    pub fn optimizer(
        &self,
        name: &str,
        optim: ModuleOptimizer,
    ) -> Result<ModuleOptimizer, TrainError> {
        let path = self.dir.join(format!("{name}.bpk"));
        optim.load(&path).map_err(|e| ck_err(&path, e))
    }
}

/// Numbered checkpoint folders of a run (complete or not), newest first.
fn numbered(run_dir: &Path) -> Vec<(u64, PathBuf)> {
    let dir = run_dir.join(CHECKPOINTS);
    let mut found: Vec<(u64, PathBuf)> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_prefix("step-")
                .and_then(|n| n.parse().ok())
                .map(|step| (step, e.path()))
        })
        .collect();
    found.sort_by(|a, b| b.0.cmp(&a.0));
    found
}

/// The newest complete checkpoint of a run, with the reasons the newer ones were skipped.
pub fn latest(run_dir: &Path) -> (Option<Checkpoint>, Vec<String>) {
    let mut skipped = Vec::new();
    for (_, dir) in numbered(run_dir) {
        match Checkpoint::open(&dir) {
            Ok(c) => return (Some(c), skipped),
            Err(e) => skipped.push(e.to_string()),
        }
    }
    (None, skipped)
}

/// Deletes all but the newest `keep` complete checkpoints, and leftover `.tmp-*` folders
/// (unfinished writes and deletions).
pub fn prune(run_dir: &Path, keep: usize) -> Result<(), TrainError> {
    let dir = run_dir.join(CHECKPOINTS);
    for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(".tmp-") {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
    let complete: Vec<PathBuf> = numbered(run_dir)
        .into_iter()
        .map(|(_, d)| d)
        .filter(|d| d.join(MARKER).is_file())
        .collect();
    for old in complete.into_iter().skip(keep) {
        // Renamed out of the way first: a process killed while deleting leaves a `.tmp-*`
        // folder (removed next time), never a half-deleted `step-*` one.
        let doomed = dir.join(format!(".tmp-del-{}", file_name(&old)));
        std::fs::rename(&old, &doomed).map_err(io(&old))?;
        std::fs::remove_dir_all(&doomed).map_err(io(&doomed))?;
    }
    Ok(())
}
