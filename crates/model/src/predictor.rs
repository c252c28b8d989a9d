//! Per-window x0 predictors: what a sampler calls once per diffusion step (SPEC 6).
//!
//! In: a window's conditions (and the guidance strength `gamma` for the motion denoiser),
//! given once; then per step `x_t` and the step indices. Out: the (guided) x0 prediction.
//!
//! A model with `cacheable_conditions` takes the [`InferencePath::Cached`] path: building the
//! predictor tokenizes the conditions and runs them through the encoder once
//! ([`crate::encoder::cached`]; for guidance the doubled batch `[conditional; unconditional]`), and every
//! [`GuidedPredictor::predict`] runs only the step and `x_t` tokens. Any other model takes
//! [`InferencePath::Full`], which is exactly [`MotionDenoiser::forward_guided`] (or
//! [`TrajectoryModel::forward`]) on the stored conditions, so callers can use the predictor
//! for every model.
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use dyad_model::{DiffusionConfig, MotionConditions, MotionDenoiserConfig, TransformerConfig};
//! use rand::SeedableRng;
//!
//! let device = Device::flex();
//! let config = MotionDenoiserConfig {
//!     transformer: TransformerConfig { d_model: 16, n_heads: 2, n_layers: 1, d_ff: 32, dropout: 0.0 },
//!     past_frames: 2,
//!     future_frames: 3,
//!     cacheable_conditions: true,
//!     ..Default::default()
//! };
//! let model = config.init(&device).unwrap();
//! let conditions = MotionConditions {
//!     past_motion: Tensor::zeros([2, 2, 395], &device),
//!     trajectory: Tensor::zeros([2, 3, 8], &device),
//!     speech: Tensor::zeros([2, 3, 29], &device),
//!     partner_motion: Tensor::zeros([2, 2, 395], &device),
//!     partner_speech: Tensor::zeros([2, 3, 29], &device),
//!     partner_masked: None,
//!     speech_masked: None,
//! };
//! let diffusion = DiffusionConfig::default().init().unwrap();
//! let mut predictor = model.predictor(&conditions, 2.0).unwrap();
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let x0 = diffusion
//!     .sample([2, 3, 395], &mut rng, &device, |x_t, t| predictor.predict(x_t, t))
//!     .unwrap();
//! assert_eq!(x0.dims(), [2, 3, 395]);
//! ```

use burn::tensor::{Int, Tensor};

use crate::denoiser::{MotionConditions, MotionDenoiser};
use crate::encoder::ConditionCache;
use crate::error::{ModelError, check_shape, ensure};
use crate::guidance::guide;
use crate::trajectory::{TrajectoryConditions, TrajectoryModel};
use dyad_data::layout::MOTION_DIM;

/// Which computation a predictor runs per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InferencePath {
    /// The whole sequence every step (any model).
    Full,
    /// Conditions once per window, the step and `x_t` tokens per step (models with
    /// `cacheable_conditions` only).
    Cached,
}

/// The conditions a predictor keeps between steps.
#[derive(Debug, Clone)]
enum State<C> {
    /// The conditions themselves, for the full forward.
    Full(C),
    /// The encoder's keys and values of the condition tokens.
    Cached(ConditionCache),
}

/// The guided x0 predictor of one window of [`MotionDenoiser`] calls.
#[derive(Debug, Clone)]
pub struct GuidedPredictor<'a> {
    model: &'a MotionDenoiser,
    gamma: f32,
    /// Guidance over the own speech ([`GuidedPredictor::with_speech_guidance`]); 1 = none.
    speech_gamma: f32,
    batch: usize,
    /// Whether the cached path runs the doubled guidance batch.
    doubled: bool,
    state: State<MotionConditions>,
}

impl MotionDenoiser {
    /// The path [`MotionDenoiser::predictor`] takes: cached with `cacheable_conditions`
    /// (and without `aligned_speech`, whose per-frame speech rows the cache does not carry,
    /// and `frame_gate`, which reads the encoder states the cached path does not return).
    pub fn inference_path(&self) -> InferencePath {
        if self.config.cacheable_conditions
            && !self.config.aligned_speech
            && !self.config.frame_gate
        {
            InferencePath::Cached
        } else {
            InferencePath::Full
        }
    }

    /// A predictor for one window on the model's own path ([`MotionDenoiser::inference_path`]).
    /// Its outputs are those of [`MotionDenoiser::forward_guided`] with the same `gamma`.
    ///
    /// # Shapes
    /// - conditions: see [`MotionConditions`], batch `b`; every `predict` then takes batch `b`
    pub fn predictor(
        &self,
        conditions: &MotionConditions,
        gamma: f32,
    ) -> Result<GuidedPredictor<'_>, ModelError> {
        self.predictor_on(conditions, gamma, self.inference_path())
    }

    /// A predictor on a chosen path; [`InferencePath::Cached`] is an error for a model
    /// without `cacheable_conditions` (its conditions depend on the step).
    pub fn predictor_on(
        &self,
        conditions: &MotionConditions,
        gamma: f32,
        path: InferencePath,
    ) -> Result<GuidedPredictor<'_>, ModelError> {
        conditions.validate(&self.config)?;
        let doubled = gamma != 1.0 && self.has_partner();
        let state = match path {
            InferencePath::Full => State::Full(conditions.clone()),
            InferencePath::Cached => {
                ensure(
                    self.config.cacheable_conditions,
                    "cacheable_conditions",
                    false,
                    "the cached inference path needs a model built (and trained) with \
                     cacheable_conditions = true",
                )?;
                ensure(
                    !self.config.aligned_speech,
                    "aligned_speech",
                    true,
                    "the cached inference path does not carry the aligned speech: use the \
                     full path",
                )?;
                ensure(
                    !self.config.frame_gate,
                    "frame_gate",
                    true,
                    "the cached inference path does not return the encoder states the frame \
                     gate reads: use the full path",
                )?;
                let window = if doubled {
                    conditions.with_unconditional()
                } else {
                    conditions.clone()
                };
                State::Cached(self.backbone.cache_in_chunks(
                    &window.past_motion.device(),
                    window.batch(),
                    |start, len| self.condition_tokens(&window.narrow_batch(start, len)),
                )?)
            }
        };
        Ok(GuidedPredictor {
            model: self,
            gamma,
            speech_gamma: 1.0,
            batch: conditions.batch(),
            doubled,
            state,
        })
    }
}

impl GuidedPredictor<'_> {
    /// This predictor with guidance over the own speech at `speech_gamma`
    /// ([`MotionDenoiser::forward_speech_guided`]; 1 = none). Any other value needs the
    /// own-speech null token and the full path (the condition cache holds one pass per
    /// partner mask, not an audio-off one).
    pub fn with_speech_guidance(mut self, speech_gamma: f32) -> Result<Self, ModelError> {
        if speech_gamma != 1.0 {
            self.model.ensure_speech_guidance()?;
            ensure(
                self.path() == InferencePath::Full,
                "speech_guidance",
                speech_gamma,
                "runs on the full inference path only; this model takes the cached one \
                 (model.cacheable_conditions): set the speech guidance to 1",
            )?;
        }
        self.speech_gamma = speech_gamma;
        Ok(self)
    }

    /// The path this predictor runs.
    pub fn path(&self) -> InferencePath {
        match self.state {
            State::Full(_) => InferencePath::Full,
            State::Cached(_) => InferencePath::Cached,
        }
    }

    /// The guided x0 prediction for one step.
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 395]`
    pub fn predict(&mut self, x_t: Tensor<3>, t: Tensor<1, Int>) -> Result<Tensor<3>, ModelError> {
        let cache = match &self.state {
            State::Full(conditions) => {
                return self.model.forward_speech_guided(
                    x_t,
                    t,
                    conditions,
                    self.gamma,
                    self.speech_gamma,
                );
            }
            State::Cached(cache) => cache,
        };
        let (b, f) = (Some(self.batch), Some(self.model.config.future_frames));
        check_shape("x_t", &x_t.dims(), &[b, f, Some(MOTION_DIM)])?;
        check_shape("t", &t.dims(), &[b])?;
        let p = self.model.config.past_frames;
        let backbone = &self.model.backbone;
        let gate = self.model.skip.as_ref();
        if !self.doubled {
            let out = backbone.forward_cached(x_t.clone(), t.clone(), cache, p);
            return Ok(backbone.gated(gate, out, x_t, t));
        }
        let x_t = Tensor::cat(vec![x_t.clone(), x_t], 0);
        let t = Tensor::cat(vec![t.clone(), t], 0);
        let x0 = backbone.forward_cached(x_t.clone(), t.clone(), cache, p);
        Ok(guide(
            backbone.gated(gate, x0, x_t, t),
            self.batch,
            self.gamma,
        ))
    }
}

/// The x0 predictor of one window of [`TrajectoryModel`] calls (no guidance).
#[derive(Debug, Clone)]
pub struct TrajectoryPredictor<'a> {
    model: &'a TrajectoryModel,
    batch: usize,
    state: State<TrajectoryConditions>,
}

impl TrajectoryModel {
    /// The path [`TrajectoryModel::predictor`] takes: cached with `cacheable_conditions`.
    pub fn inference_path(&self) -> InferencePath {
        if self.config.cacheable_conditions {
            InferencePath::Cached
        } else {
            InferencePath::Full
        }
    }

    /// A predictor for one window on the model's own path; its outputs are those of
    /// [`TrajectoryModel::forward`].
    pub fn predictor(
        &self,
        conditions: &TrajectoryConditions,
    ) -> Result<TrajectoryPredictor<'_>, ModelError> {
        self.predictor_on(conditions, self.inference_path())
    }

    /// A predictor on a chosen path ([`InferencePath::Cached`] needs `cacheable_conditions`).
    pub fn predictor_on(
        &self,
        conditions: &TrajectoryConditions,
        path: InferencePath,
    ) -> Result<TrajectoryPredictor<'_>, ModelError> {
        conditions.validate(&self.config)?;
        let state = match path {
            InferencePath::Full => State::Full(conditions.clone()),
            InferencePath::Cached => {
                ensure(
                    self.config.cacheable_conditions,
                    "trajectory.cacheable_conditions",
                    false,
                    "the cached inference path needs a model built (and trained) with \
                     cacheable_conditions = true",
                )?;
                State::Cached(self.backbone.cache_in_chunks(
                    &conditions.activity.device(),
                    conditions.batch(),
                    |start, len| self.condition_tokens(&conditions.narrow_batch(start, len)),
                )?)
            }
        };
        Ok(TrajectoryPredictor {
            model: self,
            batch: conditions.batch(),
            state,
        })
    }
}

impl TrajectoryPredictor<'_> {
    /// The path this predictor runs.
    pub fn path(&self) -> InferencePath {
        match self.state {
            State::Full(_) => InferencePath::Full,
            State::Cached(_) => InferencePath::Cached,
        }
    }

    /// The x0 prediction for one step.
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 16]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 16]`
    pub fn predict(&mut self, x_t: Tensor<3>, t: Tensor<1, Int>) -> Result<Tensor<3>, ModelError> {
        match &self.state {
            State::Full(conditions) => self.model.forward(x_t, t, conditions),
            State::Cached(cache) => {
                self.model.check_sample(&x_t, &t, self.batch)?;
                let p = self.model.config.past_frames;
                let out = self
                    .model
                    .backbone
                    .forward_cached(x_t.clone(), t.clone(), cache, p);
                Ok(self.model.finished(out, x_t, t))
            }
        }
    }
}
