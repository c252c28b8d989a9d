//! The inference manifest of [`super`]: everything generation needs besides the weights, and
//! the check that a manifest fits this code (feature layout, rig, format).

use std::path::Path;

use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::layout::{JOINTS, MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use super::{MANIFEST_FORMAT, StoreError, io};
use crate::denoiser::MotionDenoiserConfig;
use crate::diffusion::DiffusionConfig;
use crate::trajectory::TrajectoryModelConfig;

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
    /// Guidance scale over the own speech used by default at inference
    /// ([`crate::guidance`]; 1 = none). Absent in models before it existed: 1.
    #[serde(default = "no_guidance")]
    pub speech_guidance: f32,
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
    /// Mean activity level of the training data's two-person clips (SPEC 4.4; before issue 23
    /// the mean over two-person *windows* of each window's own future speed).
    pub activity_mean: f32,
    /// Median activity level of the training data's two-person clips, the default at
    /// inference ([`InferenceManifest::default_activity`]). Absent in models before issue 23.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub activity_median: Option<f32>,
    /// Hash of the resolved experiment config.
    pub config_hash: String,
    /// Source revision of the dyad that trained it.
    pub source_revision: String,
    /// dyad version that trained it.
    pub dyad_version: String,
}

impl InferenceManifest {
    /// The activity level generation uses when the user sets none: the training clips'
    /// median; for a model trained before issue 23, which stored no median, its
    /// `activity_mean` (the documented fallback, `dyad_data::dataset::activity`).
    pub fn default_activity(&self) -> f32 {
        self.activity_median.unwrap_or(self.activity_mean)
    }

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
        let bytes = std::fs::read(path).map_err(io("read", path))?;
        let text = String::from_utf8(bytes).map_err(|e| StoreError::Invalid {
            path: path.to_path_buf(),
            reason: format!(
                "not UTF-8 text (a bad byte at offset {}); is this a bundle manifest?",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let manifest: InferenceManifest =
            serde_path_to_error::deserialize(de).map_err(|e| StoreError::Mismatch {
                path: path.to_path_buf(),
                // One line even when a key or value holds line breaks (found by fuzzing).
                difference: super::one_line(&match e.path().to_string().as_str() {
                    "." => e.inner().to_string(),
                    key => format!("`{key}`: {}", e.inner()),
                }),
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

/// The guidance scale that changes nothing (the default of older manifests).
fn no_guidance() -> f32 {
    1.0
}
