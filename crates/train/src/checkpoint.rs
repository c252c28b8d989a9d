//! Checkpoints (SPEC 5): the only place that touches Burn's record API for writing; the
//! reading side (marker check, state, newest complete checkpoint) is shared with the runtime in
//! [`dyad_model::stored`].
//!
//! ```text
//! <run>/checkpoints/step-00001000/
//!     motion.bpk  motion_ema.bpk  motion_optim.bpk        (per trained model: weights, EMA, AdamW)
//!     trajectory.bpk  trajectory_ema.bpk  trajectory_optim.bpk
//!     state.json                                          (step, seed, data position, best, architecture)
//!     inference.json  codebook.bin                        (what generation needs: dyad_model::stored)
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
use dyad_fs::atomic::write_atomic;
use dyad_fs::failpoint;

use crate::error::{Cause, TrainError, io};

pub use dyad_model::stored::{
    Architecture, BEST, Best, CHECKPOINTS, CheckpointState, MARKER, step_name,
};
use dyad_model::stored::{STATE, StoredCheckpoint, numbered_checkpoints};

/// A checkpoint error caused by `cause` (kept as the error's source).
fn ck_cause(path: &Path, cause: impl Into<Cause>) -> TrainError {
    let cause = cause.into();
    TrainError::Checkpoint {
        path: path.to_path_buf(),
        message: cause.to_string(),
        cause: Some(cause),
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
pub(crate) struct CheckpointWriter {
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
            .map_err(|e| ck_cause(&path, e))?;
        self.files.insert(file, sync_file(&path)?);
        Ok(())
    }

    /// Saves an optimiser's state as `<name>.bpk`.
    pub fn optimizer(&mut self, name: &str, optim: &ModuleOptimizer) -> Result<(), TrainError> {
        let file = format!("{name}.bpk");
        let path = self.tmp.join(&file);
        failpoint::hit("checkpoint.module", &path).map_err(io(&path))?;
        optim.save(&path).map_err(|e| ck_cause(&path, e))?;
        self.files.insert(file, sync_file(&path)?);
        Ok(())
    }

    /// Writes `bytes` as the file `name` of the checkpoint (the inference manifest, the
    /// tokenizer codebook).
    pub fn file(&mut self, name: &str, bytes: &[u8]) -> Result<(), TrainError> {
        let path = self.tmp.join(name);
        std::fs::write(&path, bytes).map_err(io(&path))?;
        self.files.insert(name.to_string(), sync_file(&path)?);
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

/// A complete checkpoint on disk.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub dir: PathBuf,
    pub state: CheckpointState,
}

impl Checkpoint {
    /// Opens `dir` if its marker exists and every file it lists has the listed size.
    pub fn open(dir: &Path) -> Result<Checkpoint, TrainError> {
        let StoredCheckpoint { dir, state } =
            StoredCheckpoint::open(dir).map_err(|e| ck_cause(dir, e))?;
        Ok(Checkpoint { dir, state })
    }

    /// Loads `<name>.bpk` into `module` (same architecture; parameter ids restored).
    pub fn module<M: Module>(&self, name: &str, module: M) -> Result<M, TrainError> {
        let path = self.dir.join(format!("{name}.bpk"));
        module.try_load_file(&path).map_err(|e| ck_cause(&path, e))
    }

    /// Loads the optimiser state `<name>.bpk`.
    pub fn optimizer(
        &self,
        name: &str,
        optim: ModuleOptimizer,
    ) -> Result<ModuleOptimizer, TrainError> {
        let path = self.dir.join(format!("{name}.bpk"));
        optim.load(&path).map_err(|e| ck_cause(&path, e))
    }
}

/// The newest complete checkpoint of a run, with the reasons the newer ones were skipped.
pub fn latest(run_dir: &Path) -> (Option<Checkpoint>, Vec<String>) {
    let mut skipped = Vec::new();
    for (_, dir) in numbered_checkpoints(run_dir) {
        match Checkpoint::open(&dir) {
            Ok(c) => return (Some(c), skipped),
            Err(e) => skipped.push(e.to_string()),
        }
    }
    (None, skipped)
}

/// Deletes all but the newest `keep` complete checkpoints, and leftover `.tmp-*` folders
/// (unfinished writes and deletions).
pub(crate) fn prune(run_dir: &Path, keep: usize) -> Result<(), TrainError> {
    let dir = run_dir.join(CHECKPOINTS);
    for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(".tmp-") {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
    let complete: Vec<PathBuf> = numbered_checkpoints(run_dir)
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
