//! A loaded model with the options of one generation: builds [`Generator`]s and
//! [`TwoPersonStream`]s.

use std::path::Path;

use burn::tensor::Device;
use dyad_data::audio::tokens::TokenSource;
use dyad_model::Backend;
use dyad_model::stored::{CheckpointChoice, TrainedModels, load};

use crate::dead_blend::{DeadBlend, SeamMode};
use crate::error::RuntimeError;
use crate::generator::{Generator, LoopConfig, Start};
use crate::step::{MotionStep, TrajectoryStep};
use crate::stream::TwoPersonStream;
use crate::trajectory::TrajectorySource;

/// Everything a generation can set; `Default` is the paper's runtime.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationOptions {
    /// Guidance gamma; `None` = the model's manifest value.
    pub gamma: Option<f32>,
    /// Guidance over the own speech (`dyad_model::guidance`; 1 = none); `None` = the model's
    /// manifest value. Any other value needs a model with an own-speech null token.
    pub speech_gamma: Option<f32>,
    /// Trajectory blending weight of the input path (1 = "w/o blending").
    pub alpha: f32,
    /// Frames played per window.
    pub play: usize,
    /// Dead-blending frames M at each seam (0 = off).
    pub blend_frames: usize,
    /// How the seam is blended over those frames (the paper's: dead blending).
    pub seam_mode: SeamMode,
    pub seed: u64,
    pub trajectory: TrajectorySource,
    pub start: Start,
    /// Per person: its frames when given instead of generated (world space rows).
    pub given: [Option<Vec<Vec<f32>>>; 2],
    /// Per person: force its partner groups to the null tokens.
    pub partner_masked: [bool; 2],
    /// Per person: replace both its speech groups by their null tokens (audio off), so no
    /// voice reaches its motion model; only for a model with an own-speech null token
    /// (`MotionDenoiser::has_speech_null`). The trajectory model still hears the voices.
    pub speech_masked: [bool; 2],
    /// Personal space of the control paths, metres (0 = off; [`crate::pair`]).
    pub min_distance: f64,
    /// Leash radius about the start midpoint, metres (0 = off; [`crate::pair`]).
    pub leash: f64,
    /// Path seam frames (0 = off; [`crate::path_seam::path_seam`], dyad's addition).
    pub path_seam: usize,
    /// The floor guard (true = on; [`crate::floor`], dyad's addition; false = the paper's).
    pub floor_guard: bool,
}

impl Default for GenerationOptions {
    fn default() -> Self {
        let l = LoopConfig::default();
        Self {
            gamma: None,
            speech_gamma: None,
            alpha: l.alpha,
            play: l.play,
            blend_frames: l.dead_blend.frames,
            seam_mode: l.dead_blend.mode,
            seed: l.seed,
            trajectory: TrajectorySource::Model {
                activity: None,
                target: [None, None],
            },
            start: Start::default(),
            given: [None, None],
            partner_masked: [false, false],
            speech_masked: [false, false],
            min_distance: l.min_distance,
            leash: l.leash,
            path_seam: l.path_seam,
            floor_guard: l.floor_guard,
        }
    }
}

/// Trained models ready to generate, on one device.
#[derive(Debug, Clone)]
pub struct Runtime {
    pub models: TrainedModels,
    pub device: Device,
    /// The backend and device as the latency reports name them (`flex (CPU)`,
    /// `wgpu (<adapter name>)`; [`Backend::describe`]).
    pub backend: String,
}

impl Runtime {
    /// Loads a bundle, run folder or checkpoint folder onto Flex (CPU).
    pub fn open(path: &Path, choice: CheckpointChoice) -> Result<Self, RuntimeError> {
        Self::open_on(path, choice, Backend::Flex)
    }

    /// Loads a bundle, run folder or checkpoint folder onto `backend`'s first device (checked:
    /// a backend that is not compiled in or has no working device is one clear error). Off
    /// Flex the models run Burn's kernels (`dyad_model::Kernels::for_device`).
    pub fn open_on(
        path: &Path,
        choice: CheckpointChoice,
        backend: Backend,
    ) -> Result<Self, RuntimeError> {
        let device = backend.device()?;
        let models = load(path, choice, &device)?;
        if models.motion.is_none() {
            return Err(RuntimeError::Input(format!(
                "{} holds no motion denoiser (the run trained only the trajectory model)",
                models.dir.display()
            )));
        }
        let backend = backend.describe(&device);
        Ok(Runtime {
            models,
            device,
            backend,
        })
    }

    /// Wraps already loaded models (on Flex, or on a device of another backend: then named
    /// `other` in the latency reports).
    pub fn new(models: TrainedModels, device: Device) -> Self {
        let backend = if device == Device::flex() {
            Backend::Flex.describe(&device)
        } else {
            "other".to_string()
        };
        Runtime {
            models,
            device,
            backend,
        }
    }

    /// The token source of the models' speech features (the built-in tokenizer's codebook, or
    /// none: token column -1).
    pub fn tokens(&self) -> TokenSource {
        match &self.models.codebook {
            Some(book) => TokenSource::Codebook(Box::new(book.clone())),
            None => TokenSource::None,
        }
    }

    /// The guidance gamma `options` resolves to.
    pub fn gamma(&self, options: &GenerationOptions) -> f32 {
        options.gamma.unwrap_or(self.models.manifest.guidance)
    }

    /// The speech guidance `options` resolves to.
    pub fn speech_gamma(&self, options: &GenerationOptions) -> f32 {
        options
            .speech_gamma
            .unwrap_or(self.models.manifest.speech_guidance)
    }

    /// A generator at frame 0.
    pub fn generator(&self, options: &GenerationOptions) -> Result<Generator, RuntimeError> {
        let m = &self.models;
        if let Some(motion) = m
            .motion
            .as_ref()
            .filter(|d| d.config.architecture.is_sequence())
        {
            return Err(RuntimeError::Input(format!(
                "{} is a sequence-level baseline (model.architecture = \"{}\"): it generates whole clips in one diffusion (dyad eval, dyad_runtime::generate_sequence), not windows",
                m.dir.display(),
                motion.config.architecture.as_str()
            )));
        }
        let diffusion = m.manifest.diffusion.init()?;
        let (gamma, speech_gamma) = (self.gamma(options), self.speech_gamma(options));
        for (name, value) in [("gamma", gamma), ("speech gamma", speech_gamma)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(RuntimeError::Input(format!(
                    "{name} = {value}; the guidance scale must be a finite number >= 0"
                )));
            }
        }
        let motion = MotionStep {
            model: m
                .motion
                .clone()
                .ok_or_else(|| RuntimeError::Input("the model holds no motion denoiser".into()))?,
            diffusion: diffusion.clone(),
            gamma,
            speech_gamma,
            device: self.device.clone(),
        };
        if speech_gamma != 1.0 && !motion.model.has_speech_null() {
            return Err(RuntimeError::Input(format!(
                "speech guidance {speech_gamma}: the motion model has no null token for its own speech (trained with train.speech_mask_probability = 0, or before it existed), so there is no audio-off prediction to guide away from; use a speech guidance of 1"
            )));
        }
        if options.speech_masked.iter().any(|&s| s) && !motion.model.has_speech_null() {
            return Err(RuntimeError::Input(
                "the motion model has no null token for its own speech (trained with train.speech_mask_probability = 0, or before it existed): the audio cannot be masked; feed silence instead".into(),
            ));
        }
        let trajectory = m.trajectory.clone().map(|model| TrajectoryStep {
            model,
            diffusion,
            device: self.device.clone(),
        });
        let config = LoopConfig {
            play: options.play,
            dead_blend: DeadBlend {
                frames: options.blend_frames,
                mode: options.seam_mode,
                ..DeadBlend::default()
            },
            alpha: options.alpha,
            seed: options.seed,
            partner_masked: options.partner_masked,
            speech_masked: options.speech_masked,
            fps: m.manifest.fps,
            min_distance: options.min_distance,
            leash: options.leash,
            path_seam: options.path_seam,
            floor_guard: options.floor_guard,
        };
        Generator::new(
            motion,
            trajectory,
            options.trajectory.clone(),
            config,
            options.start.clone(),
            options.given.clone(),
            m.manifest.default_activity(),
        )
    }

    /// A stream for audio at `sample_rates`, with each person's token source.
    pub fn stream(
        &self,
        options: &GenerationOptions,
        sample_rates: [u32; 2],
        tokens: [TokenSource; 2],
    ) -> Result<TwoPersonStream, RuntimeError> {
        TwoPersonStream::new(
            self.generator(options)?,
            &self.models.manifest.features,
            sample_rates,
            tokens,
        )
    }
}
