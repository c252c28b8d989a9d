//! The checkpoint side of [`super`]: what a trainer checkpoint's `state.json` holds, the
//! completion-marker check, the newest complete checkpoint of a run, and the choice of one
//! (`best`, `latest`, `step-N`). The trainer's resume and the runtime read checkpoints here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{CHECKPOINT_FORMAT, CHECKPOINTS, MARKER, STATE, StoreError, invalid, io};
use crate::denoiser::MotionDenoiserConfig;
use crate::trajectory::TrajectoryModelConfig;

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
        let stats = |a: &Option<MotionDenoiserConfig>| a.as_ref().map(|m| m.standardise.clone());
        let without_stats = |a: &Option<MotionDenoiserConfig>| {
            a.as_ref().map(|m| MotionDenoiserConfig {
                standardise: None,
                ..m.clone()
            })
        };
        let (mine, theirs) = (stats(&self.motion), stats(&other.motion));
        if mine != theirs {
            let describe = |s: &Option<Option<dyad_data::dataset::FeatureStats>>| match s {
                Some(Some(s)) => format!("standardised ({} training frames)", s.frames),
                Some(None) => "raw features".into(),
                None => "no motion denoiser".into(),
            };
            return Some(format!(
                "the motion denoiser's feature statistics differ: checkpoint {}, config and data {} (model.standardise changed, or the cache was prepared again)",
                describe(&mine),
                describe(&theirs)
            ));
        }
        for (name, a, b) in [
            (
                "model (motion denoiser)",
                show(&without_stats(&self.motion)),
                show(&without_stats(&other.motion)),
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
            format: CHECKPOINT_FORMAT,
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

/// `step-00001000`.
pub fn step_name(step: u64) -> String {
    format!("step-{step:08}")
}

/// A complete checkpoint folder and its state.
#[derive(Debug, Clone)]
pub struct StoredCheckpoint {
    pub dir: PathBuf,
    pub state: CheckpointState,
}

impl StoredCheckpoint {
    /// Opens `dir` if its marker exists and every file it lists has the listed size.
    pub fn open(dir: &Path) -> Result<StoredCheckpoint, StoreError> {
        let marker = dir.join(MARKER);
        let text = std::fs::read(&marker)
            .map_err(|_| invalid(dir, "no completion marker (an interrupted write)"))?;
        let files: BTreeMap<String, u64> =
            serde_json::from_slice(&text).map_err(|e| invalid(&marker, e))?;
        for (file, size) in &files {
            let path = dir.join(file);
            let found = std::fs::metadata(&path)
                .map(|m| m.len())
                .map_err(|_| invalid(&path, "listed in the marker but missing"))?;
            if found != *size {
                return Err(invalid(
                    &path,
                    format!("{found} bytes, the marker says {size}"),
                ));
            }
        }
        let path = dir.join(STATE);
        let state: CheckpointState =
            serde_json::from_slice(&std::fs::read(&path).map_err(io("read", &path))?)
                .map_err(|e| invalid(&path, e))?;
        if state.format != CHECKPOINT_FORMAT {
            return Err(invalid(
                &path,
                format!(
                    "format {} (this dyad reads {CHECKPOINT_FORMAT})",
                    state.format
                ),
            ));
        }
        Ok(StoredCheckpoint {
            dir: dir.to_path_buf(),
            state,
        })
    }
}

/// Numbered checkpoint folders of a run (complete or not), newest first.
pub fn numbered_checkpoints(run_dir: &Path) -> Vec<(u64, PathBuf)> {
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
    found.sort_by_key(|entry| std::cmp::Reverse(entry.0));
    found
}

/// The newest complete checkpoint of a run, with the reasons the newer ones were skipped.
pub fn latest_checkpoint(run_dir: &Path) -> (Option<StoredCheckpoint>, Vec<String>) {
    let mut skipped = Vec::new();
    for (_, dir) in numbered_checkpoints(run_dir) {
        match StoredCheckpoint::open(&dir) {
            Ok(c) => return (Some(c), skipped),
            Err(e) => skipped.push(e.to_string()),
        }
    }
    (None, skipped)
}

/// Which checkpoint of a run to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CheckpointChoice {
    /// `best/` (the lowest validation loss), else the newest complete checkpoint.
    #[default]
    Best,
    /// The newest complete numbered checkpoint.
    Latest,
    /// `checkpoints/step-N`.
    Step(u64),
}

impl std::str::FromStr for CheckpointChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "best" => Ok(CheckpointChoice::Best),
            "latest" => Ok(CheckpointChoice::Latest),
            other => other
                .strip_prefix("step-")
                .and_then(|n| n.parse().ok())
                .map(CheckpointChoice::Step)
                .ok_or_else(|| {
                    format!("`{other}` is not a checkpoint: use best, latest or step-N")
                }),
        }
    }
}
