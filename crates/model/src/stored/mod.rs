//! Trained models on disk, read without the trainer (SPEC 6 "inference bundle").
//!
//! Two layouts hold trained weights:
//!
//! ```text
//! <run>/checkpoints/step-00001000/      written by the trainer (crate dyad-train)
//!     motion.bpk motion_ema.bpk motion_optim.bpk trajectory*.bpk   Burn's burnpack files
//!     state.json                          step, seed, data position, best, architecture
//!     inference.json                      the InferenceManifest (what generation needs)
//!     codebook.bin                        the built-in tokenizer (when the data used it)
//!     COMPLETE                            file names and sizes, written last
//! <run>/best/                             the same layout
//!
//! <bundle>/                               written by `dyad export` ([`export`])
//!     bundle.json                         the InferenceManifest
//!     motion.safetensors                  EMA weights (safetensors: numpy / PyTorch can open it)
//!     trajectory.safetensors
//!     codebook.bin
//! ```
//!
//! [`load`] accepts a bundle, a checkpoint folder or a run folder (then `best/`, the newest
//! complete checkpoint, or `step-N`, per [`CheckpointChoice`]) and returns [`TrainedModels`]:
//! the manifest, both EMA models built on the given device and the codebook. A manifest that
//! does not fit this code (an unknown key, another feature layout or rig, weights of another
//! shape) is refused with one line naming the first difference. The checkpoint reading here
//! (marker check, newest complete checkpoint) is the one the trainer's resume uses too.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use dyad_data::audio::codebook::Codebook;
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::layout::{JOINTS, MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use crate::denoiser::{MotionDenoiser, MotionDenoiserConfig};
use crate::diffusion::DiffusionConfig;
use crate::trajectory::{TrajectoryModel, TrajectoryModelConfig};

/// The folder of numbered checkpoints in a run.
pub const CHECKPOINTS: &str = "checkpoints";
/// The folder of the best checkpoint in a run.
pub const BEST: &str = "best";
/// The completion marker of a checkpoint.
pub const MARKER: &str = "COMPLETE";
/// A checkpoint's training state.
pub const STATE: &str = "state.json";
/// A checkpoint's inference manifest.
pub const MANIFEST: &str = "inference.json";
/// A bundle's manifest.
pub const BUNDLE_MANIFEST: &str = "bundle.json";
/// The tokenizer codebook in checkpoints and bundles.
pub const CODEBOOK: &str = "codebook.bin";
/// Format of `state.json`.
pub const CHECKPOINT_FORMAT: u32 = 1;
/// Format of the inference manifest.
pub const MANIFEST_FORMAT: u32 = 1;

/// Why trained models could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("{path}: does not fit this dyad: {difference}")]
    Mismatch { path: PathBuf, difference: String },
    #[error("{path}: {reason}")]
    NotFound { path: PathBuf, reason: String },
    #[error("cannot {action} {path}: {source}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn invalid(path: &Path, reason: impl std::fmt::Display) -> StoreError {
    StoreError::Invalid {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> StoreError {
    let path = path.to_path_buf();
    move |source| StoreError::Io {
        action,
        path,
        source,
    }
}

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

/// The feature layout a model was trained on (compared with this code's constants).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureLayout {
    pub joints: usize,
    pub motion_dim: usize,
    pub trajectory_dim: usize,
    pub speech_dim: usize,
}

impl FeatureLayout {
    /// This code's layout (`dyad_data::layout`).
    pub fn current() -> Self {
        FeatureLayout {
            joints: JOINTS,
            motion_dim: MOTION_DIM,
            trajectory_dim: TRAJ_DIM,
            speech_dim: SPEECH_DIM,
        }
    }
}

/// One joint of the rig a model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigJoint {
    pub name: String,
    pub parent: Option<usize>,
    /// Rest offset from the parent, metres.
    pub offset: [f64; 3],
}

/// The rig as stored in a manifest.
pub fn rig_description(skeleton: &Skeleton) -> Vec<RigJoint> {
    skeleton
        .joints()
        .iter()
        .map(|j| RigJoint {
            name: j.name.clone(),
            parent: j.parent,
            offset: j.offset.to_array(),
        })
        .collect()
}

/// Everything generation needs besides the weights (SPEC 6): written by the trainer into every
/// checkpoint (`inference.json`) and by `dyad export` into a bundle (`bundle.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InferenceManifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// The experiment's name.
    pub experiment: String,
    /// Training steps behind these weights.
    pub step: u64,
    /// The motion denoiser's architecture (absent when the run did not train it).
    pub motion: Option<MotionDenoiserConfig>,
    /// The trajectory model's architecture (absent when the run did not train it).
    pub trajectory: Option<TrajectoryModelConfig>,
    /// The diffusion process both models were trained with.
    pub diffusion: DiffusionConfig,
    /// Classifier-free guidance scale gamma used by default at inference (SPEC 4.3).
    pub guidance: f32,
    /// Speech features of the training data.
    pub features: FeatureConfig,
    /// Motion frame rate of the training data.
    pub fps: f64,
    /// Feature widths of the training data.
    pub layout: FeatureLayout,
    /// The motion rig.
    pub rig: Vec<RigJoint>,
    /// Whether `codebook.bin` (the built-in tokenizer) belongs to the models.
    pub codebook: bool,
    /// Mean activity level of the training data's two-person windows (SPEC 4.4), the default
    /// at inference.
    pub activity_mean: f32,
    /// Hash of the resolved experiment config.
    pub config_hash: String,
    /// Source revision of the dyad that trained it.
    pub source_revision: String,
    /// dyad version that trained it.
    pub dyad_version: String,
}

impl InferenceManifest {
    /// The first way this manifest does not fit this code, as a sentence.
    pub fn difference(&self) -> Option<String> {
        if self.format != MANIFEST_FORMAT {
            return Some(format!(
                "manifest format {} (this dyad reads {MANIFEST_FORMAT})",
                self.format
            ));
        }
        let now = FeatureLayout::current();
        for (name, a, b) in [
            ("joints", self.layout.joints, now.joints),
            ("motion_dim", self.layout.motion_dim, now.motion_dim),
            (
                "trajectory_dim",
                self.layout.trajectory_dim,
                now.trajectory_dim,
            ),
            ("speech_dim", self.layout.speech_dim, now.speech_dim),
        ] {
            if a != b {
                return Some(format!(
                    "layout.{name} is {a} in the model and {b} in this dyad"
                ));
            }
        }
        let rig = rig_description(&Skeleton::mixamo());
        if self.rig.len() != rig.len() {
            return Some(format!(
                "the rig has {} joints in the model and {} in this dyad",
                self.rig.len(),
                rig.len()
            ));
        }
        for (i, (a, b)) in self.rig.iter().zip(&rig).enumerate() {
            if a.name != b.name || a.parent != b.parent {
                return Some(format!(
                    "rig joint {i} is `{}` (parent {:?}) in the model and `{}` (parent {:?}) in this dyad",
                    a.name, a.parent, b.name, b.parent
                ));
            }
        }
        if self.motion.is_none() && self.trajectory.is_none() {
            return Some("it holds neither a motion denoiser nor a trajectory model".into());
        }
        None
    }

    /// Reads and checks a manifest file.
    pub fn read(path: &Path) -> Result<Self, StoreError> {
        let text = std::fs::read_to_string(path).map_err(io("read", path))?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let manifest: InferenceManifest =
            serde_path_to_error::deserialize(de).map_err(|e| StoreError::Mismatch {
                path: path.to_path_buf(),
                difference: match e.path().to_string().as_str() {
                    "." => e.inner().to_string(),
                    key => format!("`{key}`: {}", e.inner()),
                },
            })?;
        if let Some(difference) = manifest.difference() {
            return Err(StoreError::Mismatch {
                path: path.to_path_buf(),
                difference,
            });
        }
        Ok(manifest)
    }
}

/// Where [`TrainedModels`] were read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredKind {
    /// A `dyad export` bundle (safetensors).
    Bundle,
    /// A trainer checkpoint (burnpack).
    Checkpoint,
}

/// Trained models ready for inference (EMA weights, no autodiff).
#[derive(Debug, Clone)]
pub struct TrainedModels {
    pub manifest: InferenceManifest,
    pub motion: Option<MotionDenoiser>,
    pub trajectory: Option<TrajectoryModel>,
    pub codebook: Option<Codebook>,
    /// The folder the weights came from (bundle or checkpoint).
    pub dir: PathBuf,
    pub kind: StoredKind,
}

/// Resolves a bundle, checkpoint or run folder to the folder holding the weights.
pub fn resolve(path: &Path, choice: CheckpointChoice) -> Result<(PathBuf, StoredKind), StoreError> {
    if !path.exists() {
        return Err(StoreError::NotFound {
            path: path.to_path_buf(),
            reason: "no such file or folder; give a bundle (`dyad export`), a run folder or a checkpoint folder".into(),
        });
    }
    if path.join(BUNDLE_MANIFEST).is_file() {
        return Ok((path.to_path_buf(), StoredKind::Bundle));
    }
    if path.join(STATE).is_file() || path.join(MARKER).is_file() {
        StoredCheckpoint::open(path)?;
        return Ok((path.to_path_buf(), StoredKind::Checkpoint));
    }
    if !path.join(CHECKPOINTS).is_dir() && !path.join(BEST).is_dir() {
        return Err(StoreError::NotFound {
            path: path.to_path_buf(),
            reason: "neither a bundle (bundle.json), a checkpoint (state.json) nor a run folder (checkpoints/)".into(),
        });
    }
    let latest = || {
        let (found, skipped) = latest_checkpoint(path);
        found.map(|c| c.dir).ok_or_else(|| StoreError::NotFound {
            path: path.join(CHECKPOINTS),
            reason: if skipped.is_empty() {
                "no checkpoint yet; train longer or wait for the first checkpoint".into()
            } else {
                format!("no complete checkpoint ({})", skipped.join("; "))
            },
        })
    };
    let dir = match choice {
        CheckpointChoice::Best => match StoredCheckpoint::open(&path.join(BEST)) {
            Ok(c) => c.dir,
            Err(_) => latest()?,
        },
        CheckpointChoice::Latest => latest()?,
        CheckpointChoice::Step(step) => {
            let dir = path.join(CHECKPOINTS).join(step_name(step));
            StoredCheckpoint::open(&dir)?.dir
        }
    };
    Ok((dir, StoredKind::Checkpoint))
}

/// Loads trained models from a bundle, a checkpoint folder or a run folder onto `device`.
pub fn load(
    path: &Path,
    choice: CheckpointChoice,
    device: &Device,
) -> Result<TrainedModels, StoreError> {
    let (dir, kind) = resolve(path, choice)?;
    let manifest_path = match kind {
        StoredKind::Bundle => dir.join(BUNDLE_MANIFEST),
        StoredKind::Checkpoint => dir.join(MANIFEST),
    };
    if !manifest_path.is_file() {
        return Err(StoreError::NotFound {
            path: manifest_path,
            reason: "missing: this checkpoint was written by a dyad without inference manifests; train it again (or resume it for one checkpoint) with this dyad".into(),
        });
    }
    let manifest = InferenceManifest::read(&manifest_path)?;
    let motion = match &manifest.motion {
        Some(config) => Some(read_weights(
            config
                .init(device)
                .map_err(|e| invalid(&manifest_path, e))?,
            &dir,
            "motion",
            kind,
        )?),
        None => None,
    };
    let trajectory = match &manifest.trajectory {
        Some(config) => Some(read_weights(
            config
                .init(device)
                .map_err(|e| invalid(&manifest_path, e))?,
            &dir,
            "trajectory",
            kind,
        )?),
        None => None,
    };
    let codebook = if manifest.codebook {
        let path = dir.join(CODEBOOK);
        Some(Codebook::load(&path).map_err(|e| invalid(&path, e))?)
    } else {
        None
    };
    Ok(TrainedModels {
        manifest,
        motion,
        trajectory,
        codebook,
        dir,
        kind,
    })
}

fn read_weights<M: Module>(
    module: M,
    dir: &Path,
    name: &str,
    kind: StoredKind,
) -> Result<M, StoreError> {
    match kind {
        StoredKind::Checkpoint => {
            let path = dir.join(format!("{name}_ema.bpk"));
            module
                .try_load_file(&path)
                .map_err(|e| StoreError::Mismatch {
                    path: path.clone(),
                    difference: e.to_string(),
                })
        }
        StoredKind::Bundle => {
            let path = dir.join(format!("{name}.safetensors"));
            if !path.is_file() {
                return Err(StoreError::NotFound {
                    path,
                    reason: "missing from the bundle".into(),
                });
            }
            let mut module = module;
            let mut store = SafetensorsStore::from_file(&path);
            let result = module
                .load_from(&mut store)
                .map_err(|e| StoreError::Mismatch {
                    path: path.clone(),
                    difference: e.to_string(),
                })?;
            let first = result
                .errors
                .first()
                .map(|e| format!("{e:?}"))
                .or_else(|| {
                    result
                        .missing
                        .first()
                        .map(|(p, _)| format!("tensor `{p}` is missing"))
                })
                .or_else(|| {
                    result
                        .unused
                        .first()
                        .map(|p| format!("tensor `{p}` is not part of this architecture"))
                });
            match first {
                Some(difference) => Err(StoreError::Mismatch { path, difference }),
                None => Ok(module),
            }
        }
    }
}

/// Writes `models` as a bundle into `out` (a new folder; an existing bundle there is
/// replaced only when `overwrite`). Written into a temporary sibling folder and renamed, so a
/// failed export leaves nothing that looks like a bundle.
pub fn export(models: &TrainedModels, out: &Path, overwrite: bool) -> Result<(), StoreError> {
    if out.exists() {
        let is_bundle = out.join(BUNDLE_MANIFEST).is_file();
        let empty = std::fs::read_dir(out)
            .map(|mut d| d.next().is_none())
            .unwrap_or(false);
        if !(empty || (overwrite && is_bundle)) {
            return Err(invalid(
                out,
                if is_bundle {
                    "a bundle is already here; pass --overwrite to replace it"
                } else {
                    "exists and is not an empty folder or a bundle; choose another output"
                },
            ));
        }
    }
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bundle".into());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io("create", &parent))?;
    let tmp = parent.join(format!(".tmp-{name}-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io("remove", &tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io("create", &tmp))?;
    let written = write_bundle(models, &tmp);
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(io("replace", out))?;
    }
    std::fs::rename(&tmp, out).map_err(io("move the bundle into", out))
}

fn write_bundle(models: &TrainedModels, dir: &Path) -> Result<(), StoreError> {
    fn save<M: Module>(module: &M, path: &Path) -> Result<(), StoreError> {
        let mut store = SafetensorsStore::from_file(path)
            .overwrite(true)
            .metadata("format", "dyad inference bundle");
        module.save_into(&mut store).map_err(|e| invalid(path, e))
    }
    if let Some(m) = &models.motion {
        save(m, &dir.join("motion.safetensors"))?;
    }
    if let Some(t) = &models.trajectory {
        save(t, &dir.join("trajectory.safetensors"))?;
    }
    if let Some(book) = &models.codebook {
        let path = dir.join(CODEBOOK);
        book.save(&path).map_err(|e| invalid(&path, e))?;
    }
    let path = dir.join(BUNDLE_MANIFEST);
    let json = serde_json::to_vec_pretty(&models.manifest).expect("the manifest serialises");
    dyad_data::atomic::write_atomic(&path, &json).map_err(|e| invalid(&path, e))
}

#[cfg(test)]
mod tests;
