//! The experiment config (SPEC 5): one typed struct for everything a training run needs.
//!
//! In: TOML files layered with `extends` and `--set key=value` overrides ([`load`]). Out: a
//! validated [`ExperimentConfig`] whose derived model configs ([`ExperimentConfig::motion`],
//! [`ExperimentConfig::trajectory_model`]) the trainer builds the models from. `[model]` and
//! `[trajectory]` are the model crate's own option types ([`MotionOptions`],
//! [`TrajectoryOptions`]: fields, docs and defaults live there once). Every section is
//! `deny_unknown_fields` with defaults, so a file only says what differs; `experiments/base.toml`
//! spells out every default with a comment (a test checks it equals [`Default`]).
//!
//! Window length (P, F) lives once, in `data.window`; the models take it from there.

pub mod load;

use std::path::PathBuf;

use dyad_data::dataset::WindowConfig;
use dyad_model::{
    DiffusionConfig, LossWeights, MotionArchitecture, MotionDenoiserConfig, MotionOptions,
    TrajectoryModelConfig, TrajectoryOptions,
};
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::precision::Precision;

pub use load::{ConfigSource, load, load_str};

/// Which models a run trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The motion denoiser G_m.
    Motion,
    /// The trajectory model G_traj.
    Trajectory,
}

impl ModelKind {
    /// The name used in files and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Motion => "motion",
            ModelKind::Trajectory => "trajectory",
        }
    }
}

/// Which clips of a cache a source uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClipFilter {
    /// Every clip.
    All,
    /// Only two-person clips (InterAct layout).
    Pairs,
    /// Only single-person clips (BEAT layout).
    Singles,
}

/// One prepared dataset (a `dyad prepare` cache) and its mixing weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceConfig {
    /// Name used in logs (`train/source/<name>/samp`, `valid/<name>/...`).
    pub name: String,
    /// The cache folder, relative to the working directory.
    pub path: PathBuf,
    /// Mixing weight (need not sum to one over the sources).
    #[serde(default = "one")]
    pub weight: f64,
    /// Which clips of the cache to use.
    #[serde(default = "all_clips")]
    pub clips: ClipFilter,
}

fn one() -> f64 {
    1.0
}

fn all_clips() -> ClipFilter {
    ClipFilter::All
}

/// `[experiment]`: name, root seed and what to train.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentSection {
    /// Run name (the default run folder is `runs/<name>`).
    pub name: String,
    /// Root seed: every random stream of the run (data, noise, masks, dropout, init) is
    /// derived from it.
    pub seed: u64,
    /// Models to train: both, or one of them.
    pub models: Vec<ModelKind>,
}

impl Default for ExperimentSection {
    fn default() -> Self {
        Self {
            name: "base".into(),
            seed: 0,
            models: vec![ModelKind::Motion, ModelKind::Trajectory],
        }
    }
}

/// `[data]`: sources, windows and the validation set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// The mixed sources (`[[data.sources]]`).
    pub sources: Vec<SourceConfig>,
    /// Window shape and augmentation (P, F, stride, normalisation, yaw, mirror).
    pub window: WindowConfig,
    /// Training items per epoch; 0 = the number of training windows of all sources.
    pub epoch_windows: usize,
    /// At most this many held-out windows per source for the validation loss (evenly spaced).
    pub validation_windows: usize,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            sources: vec![SourceConfig {
                name: "synth".into(),
                path: PathBuf::from("out/quickstart/cache"),
                weight: 1.0,
                clips: ClipFilter::All,
            }],
            window: WindowConfig::default(),
            epoch_windows: 0,
            validation_windows: 256,
        }
    }
}

/// `[train]`: the optimisation loop (SPEC 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Optimiser steps of the run (the step budget).
    pub max_steps: u64,
    /// Windows per step, over all devices (the paper: 1024).
    pub batch_size: usize,
    /// Peak learning rate after warm-up (the paper: 5e-4).
    pub lr: f64,
    /// Linear warm-up steps from 0 to `lr`.
    pub warmup_steps: u64,
    /// The cosine decay ends at `lr * final_lr_fraction` at `max_steps`.
    pub final_lr_fraction: f64,
    /// AdamW beta1 (PyTorch default 0.9).
    pub beta1: f64,
    /// AdamW beta2 (PyTorch default 0.999).
    pub beta2: f64,
    /// AdamW epsilon (PyTorch default 1e-8; Burn's default is 1e-5).
    pub epsilon: f64,
    /// AdamW decoupled weight decay (PyTorch default 0.01; Burn's default is 1e-4).
    pub weight_decay: f64,
    /// Clip the global gradient norm to this value; 0 = no clipping.
    pub grad_clip: f64,
    /// EMA decay of the weights used for sampling; 0 = the EMA is the raw weights.
    pub ema_decay: f64,
    /// Probability per sample that both partner groups are replaced by null tokens (SPEC 4.3).
    pub partner_mask_probability: f64,
    /// Probability per sample that both speech groups (own and partner) are replaced by null
    /// tokens ("audio off"). Above 0 the motion denoiser gets a null token for its own speech
    /// (`dyad eval --task interaction --no-audio` then switches the audio off with it);
    /// 0 = no own-speech null token, the architecture of checkpoints before issue 12.
    pub speech_mask_probability: f64,
    /// Std of Gaussian noise added to the own past motion of every training window, in the
    /// motion model's space (standardised units for a standardised model; dyad's, issue 24):
    /// at run time the past is the model's own output, which the data's past never shows.
    /// 0 = none (the paper's training).
    pub past_noise: f64,
    /// Validation loss every this many steps (and at the end).
    pub validate_every: u64,
    /// A checkpoint every this many steps (and at the end, and on Ctrl-C).
    pub checkpoint_every: u64,
    /// Keep the newest this many checkpoints (the best one is kept separately).
    pub keep_checkpoints: usize,
    /// Log training scalars every this many steps.
    pub log_every: u64,
    /// Data-parallel devices of the backend (split of every batch; SPEC 5).
    pub devices: usize,
    /// Float type of the forward and backward passes: "f32" (default), or "bf16" / "f16"
    /// with f32 master weights, EMA and optimiser state (mixed precision for GPUs; see
    /// `dyad_train::precision`). A device without that type is refused before the first step.
    pub precision: Precision,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            max_steps: 100_000,
            batch_size: 1024,
            lr: 5e-4,
            warmup_steps: 1000,
            final_lr_fraction: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            weight_decay: 0.01,
            grad_clip: 1.0,
            ema_decay: 0.999,
            partner_mask_probability: 0.15,
            speech_mask_probability: 0.0,
            past_noise: 0.0,
            validate_every: 1000,
            checkpoint_every: 5000,
            keep_checkpoints: 3,
            log_every: 50,
            devices: 1,
            precision: Precision::F32,
        }
    }
}

/// `[inference]`: defaults carried into the run's inference manifest (SPEC 4.3, 6); the
/// runtime's own options (`dyad generate --gamma`) override them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InferenceSection {
    /// Classifier-free guidance scale gamma over the partner groups:
    /// `x0 = G(null) + gamma * (G(c) - G(null))`; 1 = plain conditional (one pass per step).
    pub guidance: f32,
    /// Guidance scale over the own speech (dyad's, `dyad_model::guidance`): `x0` also moves
    /// by `(speech_guidance - 1) (G(c) - G(c, audio off))`; 1 = none. Any other value needs
    /// the own-speech null token (`train.speech_mask_probability > 0`).
    pub speech_guidance: f32,
}

impl Default for InferenceSection {
    fn default() -> Self {
        Self {
            guidance: 1.0,
            speech_guidance: 1.0,
        }
    }
}

/// A whole experiment.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    pub experiment: ExperimentSection,
    pub data: DataConfig,
    /// `[model]`: the motion denoiser's architecture and ablation switches (SPEC 4.1), the
    /// model crate's own type (its defaults and docs are there).
    pub model: MotionOptions,
    /// `[trajectory]`: G_traj's size and its target masking (SPEC 4.4), the model crate's own
    /// type.
    pub trajectory: TrajectoryOptions,
    pub diffusion: DiffusionConfig,
    pub loss: LossWeights,
    pub train: TrainConfig,
    pub inference: InferenceSection,
}

fn check(
    ok: bool,
    key: &str,
    value: impl std::fmt::Display,
    reason: &str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        })
    }
}

fn probability(key: &str, p: f64) -> Result<(), ConfigError> {
    check(
        (0.0..=1.0).contains(&p),
        key,
        p,
        "must be a probability in [0, 1]",
    )
}

impl ExperimentConfig {
    /// The motion denoiser's config (P and F from `data.window`), without the feature
    /// statistics of `model.standardise` (the trainer adds those of the caches).
    pub fn motion(&self) -> MotionDenoiserConfig {
        let w = &self.data.window;
        // The statistics come from the data: the trainer fills them in.
        self.model
            .config(w.past, w.future, self.train.speech_mask_probability > 0.0)
    }

    /// The trajectory model's config (P and F from `data.window`).
    pub fn trajectory_model(&self) -> TrajectoryModelConfig {
        let w = &self.data.window;
        self.trajectory.config(w.past, w.future)
    }

    /// Whether the run trains `kind`.
    pub fn trains(&self, kind: ModelKind) -> bool {
        self.experiment.models.contains(&kind)
    }

    /// Checks every value; errors name the dotted key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_experiment()?;
        self.validate_data()?;
        self.validate_models()?;
        self.validate_train()
    }

    /// `[experiment]`: a name that can name folders, at least one model.
    fn validate_experiment(&self) -> Result<(), ConfigError> {
        let e = &self.experiment;
        check(
            !e.name.trim().is_empty(),
            "experiment.name",
            "\"\"",
            "must not be empty",
        )?;
        check(
            e.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)),
            "experiment.name",
            &e.name,
            "use letters, digits, '-', '_' and '.' only (it names folders)",
        )?;
        check(
            !e.models.is_empty(),
            "experiment.models",
            "[]",
            "name at least one of \"motion\", \"trajectory\"",
        )?;

        Ok(())
    }

    /// `[data]`: sources with unique names and positive weights, the window's shape.
    fn validate_data(&self) -> Result<(), ConfigError> {
        let d = &self.data;
        check(
            !d.sources.is_empty(),
            "data.sources",
            "[]",
            "add at least one [[data.sources]] with a prepared cache",
        )?;
        for (i, s) in d.sources.iter().enumerate() {
            let key = |f: &str| format!("data.sources[{i}].{f}");
            check(
                !s.name.is_empty(),
                &key("name"),
                "\"\"",
                "must not be empty",
            )?;
            check(
                s.weight.is_finite() && s.weight > 0.0,
                &key("weight"),
                s.weight,
                "must be > 0",
            )?;
            if d.sources[..i].iter().any(|o| o.name == s.name) {
                return Err(ConfigError::Invalid {
                    key: key("name"),
                    value: s.name.clone(),
                    reason: "names must be unique".into(),
                });
            }
        }
        let w = &d.window;
        check(w.past > 0, "data.window.past", w.past, "must be > 0")?;
        check(
            w.future >= 2,
            "data.window.future",
            w.future,
            "must be >= 2 (velocity terms)",
        )?;
        check(w.stride > 0, "data.window.stride", w.stride, "must be > 0")?;
        probability("data.window.mirror_probability", w.mirror_probability)?;
        check(
            d.validation_windows > 0,
            "data.validation_windows",
            d.validation_windows,
            "must be > 0",
        )?;

        Ok(())
    }

    /// `[model]`, `[trajectory]`, `[diffusion]`, `[loss]`, `[inference]`: the model crate's
    /// own checks, with the section's key.
    fn validate_models(&self) -> Result<(), ConfigError> {
        let d = &self.data;
        self.motion()
            .validate()
            .map_err(|err| model_key("model", err))?;
        check(
            self.model.standardise || !self.model.standardise_root,
            "model.standardise_root",
            true,
            "needs model.standardise = true (it standardises the columns standardisation leaves raw)",
        )?;
        if self.model.architecture == MotionArchitecture::SequenceDual {
            // LDA-dual learns both persons together: a single-person clip has no second one.
            for (i, s) in d.sources.iter().enumerate() {
                check(
                    s.clips == ClipFilter::Pairs,
                    &format!("data.sources[{i}].clips"),
                    format!("{:?}", s.clips).to_lowercase(),
                    "must be \"pairs\" for model.architecture = \"sequence_dual\" (both persons are generated together)",
                )?;
            }
        }
        self.trajectory_model()
            .validate()
            .map_err(|err| model_key("trajectory", err))?;
        probability(
            "trajectory.target_mask_probability",
            self.trajectory.target_mask_probability,
        )?;
        self.diffusion
            .init()
            .map_err(|err| model_key("diffusion", err))?;
        self.loss.validate().map_err(|err| model_key("loss", err))?;
        check(
            self.inference.guidance.is_finite() && self.inference.guidance >= 0.0,
            "inference.guidance",
            self.inference.guidance,
            "must be a finite number >= 0 (1 = no guidance)",
        )?;
        let speech = self.inference.speech_guidance;
        check(
            speech.is_finite() && speech >= 0.0,
            "inference.speech_guidance",
            speech,
            "must be a finite number >= 0 (1 = no guidance)",
        )?;
        check(
            speech == 1.0 || self.train.speech_mask_probability > 0.0,
            "inference.speech_guidance",
            speech,
            "guides away from the audio-off prediction, which needs the own-speech null token: \
             set train.speech_mask_probability > 0 (e.g. 0.15) or the speech guidance to 1",
        )?;

        Ok(())
    }

    /// `[train]`: the optimiser, the schedule and the step intervals.
    fn validate_train(&self) -> Result<(), ConfigError> {
        let t = &self.train;
        check(
            t.max_steps > 0,
            "train.max_steps",
            t.max_steps,
            "must be > 0",
        )?;
        check(
            t.batch_size > 0,
            "train.batch_size",
            t.batch_size,
            "must be > 0",
        )?;
        check(
            t.lr.is_finite() && t.lr > 0.0 && t.lr <= 1.0,
            "train.lr",
            t.lr,
            "must be in (0, 1]",
        )?;
        probability("train.final_lr_fraction", t.final_lr_fraction)?;
        check(
            (0.0..1.0).contains(&t.beta1),
            "train.beta1",
            t.beta1,
            "must be in [0, 1)",
        )?;
        check(
            (0.0..1.0).contains(&t.beta2),
            "train.beta2",
            t.beta2,
            "must be in [0, 1)",
        )?;
        check(t.epsilon > 0.0, "train.epsilon", t.epsilon, "must be > 0")?;
        check(
            t.weight_decay >= 0.0,
            "train.weight_decay",
            t.weight_decay,
            "must be >= 0",
        )?;
        check(
            t.grad_clip >= 0.0 && t.grad_clip.is_finite(),
            "train.grad_clip",
            t.grad_clip,
            "must be >= 0 (0 = off)",
        )?;
        check(
            (0.0..1.0).contains(&t.ema_decay),
            "train.ema_decay",
            t.ema_decay,
            "must be in [0, 1) (0 = off)",
        )?;
        probability("train.partner_mask_probability", t.partner_mask_probability)?;
        probability("train.speech_mask_probability", t.speech_mask_probability)?;
        check(
            t.past_noise.is_finite() && t.past_noise >= 0.0,
            "train.past_noise",
            t.past_noise,
            "must be a finite number >= 0 (0 = no noise on the past motion)",
        )?;
        check(
            t.past_noise == 0.0 || !self.model.architecture.is_sequence(),
            "train.past_noise",
            t.past_noise,
            "noises the own past motion, which the sequence baselines do not read: set it to 0",
        )?;
        check(
            t.validate_every > 0,
            "train.validate_every",
            t.validate_every,
            "must be > 0",
        )?;
        check(
            t.checkpoint_every > 0,
            "train.checkpoint_every",
            t.checkpoint_every,
            "must be > 0",
        )?;
        check(
            t.keep_checkpoints > 0,
            "train.keep_checkpoints",
            t.keep_checkpoints,
            "must be > 0",
        )?;
        check(
            t.log_every > 0,
            "train.log_every",
            t.log_every,
            "must be > 0",
        )?;
        check(t.devices > 0, "train.devices", t.devices, "must be > 0")?;
        check(
            t.batch_size >= t.devices,
            "train.batch_size",
            t.batch_size,
            &format!("must be >= train.devices ({})", t.devices),
        )
    }

    /// The resolved config as TOML (what the run folder keeps).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every field of ExperimentConfig serialises to TOML")
    }
}

/// A model-crate config error with the section prefixed to its key.
fn model_key(section: &str, err: dyad_model::ModelError) -> ConfigError {
    match err {
        dyad_model::ModelError::Config { key, value, reason } => {
            let key = key.strip_prefix("trajectory.").unwrap_or(key);
            ConfigError::Invalid {
                key: format!("{section}.{key}"),
                value,
                reason,
            }
        }
        source => ConfigError::Model {
            section: section.to_string(),
            source,
        },
    }
}

#[cfg(test)]
mod tests;
