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

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::Device;
use dyad_data::audio::codebook::Codebook;

use crate::denoiser::MotionDenoiser;
use crate::trajectory::TrajectoryModel;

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
    /// The codebook file of a bundle or checkpoint (its message names the file).
    #[error(transparent)]
    Codebook(Box<dyad_data::audio::AudioError>),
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
    if let Some(c) = &manifest.motion {
        fits_weights(
            &manifest_path,
            &dir,
            "motion",
            kind,
            &c.transformer,
            (c.past_frames, c.future_frames),
            c.token_vocab,
        )?;
    }
    if let Some(c) = &manifest.trajectory {
        fits_weights(
            &manifest_path,
            &dir,
            "trajectory",
            kind,
            &c.transformer,
            (c.past_frames, c.future_frames),
            c.token_vocab,
        )?;
    }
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
        Some(Codebook::load(&path).map_err(|e| StoreError::Codebook(Box::new(e)))?)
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

/// Most frame positions times `d_model` a manifest may ask for (the backbone's sinusoid
/// table, a constant built before any weight is read): 2^26 values, 256 MiB of `f32`.
const MAX_POSITION_VALUES: u128 = 1 << 26;

/// Refuses, before a model is built, a manifest whose architecture cannot be the weights file
/// beside it: its transformer layers (attention 4 d^2, feed-forward 2 d d_ff) and token table
/// (vocab d) need more parameters than the file holds at 2 bytes each (the narrowest float a
/// store writes), or its frame positions ask for a table beyond [`MAX_POSITION_VALUES`]. A
/// hostile or damaged manifest would otherwise allocate what it claims (2^31 frames: 64 GiB).
fn fits_weights(
    manifest: &Path,
    dir: &Path,
    name: &str,
    kind: StoredKind,
    t: &crate::backbone::TransformerConfig,
    (past, future): (usize, usize),
    vocab: usize,
) -> Result<(), StoreError> {
    let refuse = |difference: String| StoreError::Mismatch {
        path: manifest.to_path_buf(),
        difference,
    };
    let (d, ff, layers) = (t.d_model as u128, t.d_ff as u128, t.n_layers as u128);
    let frames = past as u128 + future as u128;
    if frames.saturating_mul(d) > MAX_POSITION_VALUES {
        return Err(refuse(format!(
            "{name}: {past} past + {future} future frames at d_model {d} is beyond any model dyad trains ({} frame-position values, at most {MAX_POSITION_VALUES})",
            frames.saturating_mul(d)
        )));
    }
    let weights = weights_path(dir, name, kind);
    let Ok(meta) = std::fs::metadata(&weights) else {
        // A missing file is reported where the weights are read.
        return Ok(());
    };
    let params = layers
        .saturating_mul(
            d.saturating_mul(d).saturating_mul(4) + d.saturating_mul(ff).saturating_mul(2),
        )
        .saturating_add((vocab as u128).saturating_mul(d));
    if params.saturating_mul(2) > u128::from(meta.len()) {
        return Err(refuse(format!(
            "{name}: {} layers of d_model {d} and d_ff {ff} need at least {params} parameters, more than {} holds ({} bytes)",
            t.n_layers,
            weights.display(),
            meta.len()
        )));
    }
    Ok(())
}

fn weights_path(dir: &Path, name: &str, kind: StoredKind) -> PathBuf {
    match kind {
        StoredKind::Checkpoint => dir.join(format!("{name}_ema.bpk")),
        StoredKind::Bundle => dir.join(format!("{name}.safetensors")),
    }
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
            // Partial and unvalidated, so that the result lists what did not fit and the
            // refusal below names the first difference on one line (the store's own error is
            // a multi-line table); any difference refuses the whole bundle.
            let mut store = SafetensorsStore::from_file(&path)
                .validate(false)
                .allow_partial(true);
            let result = module
                .load_from(&mut store)
                .map_err(|e| StoreError::Mismatch {
                    path: path.clone(),
                    difference: one_line(&e.to_string()),
                })?;
            let first = result
                .errors
                .first()
                .map(|e| one_line(&e.to_string()))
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

/// `text` on one line: its non-empty lines trimmed and joined with `; ` (error messages of
/// other crates that span several lines).
fn one_line(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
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
        book.save(&path)
            .map_err(|e| StoreError::Codebook(Box::new(e)))?;
    }
    let path = dir.join(BUNDLE_MANIFEST);
    let json = serde_json::to_vec_pretty(&models.manifest).expect("the manifest serialises");
    dyad_fs::atomic::write_atomic(&path, &json).map_err(|e| invalid(&path, e))
}

mod checkpoint;
mod manifest;
#[cfg(test)]
mod tests;

pub use checkpoint::{
    Architecture, Best, CheckpointChoice, CheckpointState, StoredCheckpoint, latest_checkpoint,
    numbered_checkpoints, step_name,
};
pub use manifest::{FeatureLayout, InferenceManifest, RigJoint, rig_description};
