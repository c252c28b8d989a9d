//! The reactive dual-stream motion denoiser G_m (SPEC 4.1, paper sec. 3.2).
//!
//! In: the noisy future of one person `x_t` `[batch, F, 395]`, step indices `[batch]`, and a
//! [`MotionConditions`]: own past motion `[batch, P, 395]`, own future trajectory
//! `[batch, F, 8]`, own future speech `[batch, F, 29]`, partner past motion `[batch, P, 395]`,
//! partner future speech `[batch, F, 29]`, optional per-sample partner and speech masks
//! `[batch]`. Out: the x0 prediction `[batch, F, 395]`.
//!
//! **Feature space.** The conditions are always given as raw features. A model built with
//! [`MotionDenoiserConfig::standardise`] (training statistics, [`dyad_data::dataset::stats`])
//! standardises its motion and speech conditions itself, and its diffusion runs on
//! standardised motion: `x_t` and the x0 prediction are `(x - mean) / std`. Callers map the
//! clean target in with [`MotionDenoiser::to_model_space`] before noising and the sampled x0
//! out with [`MotionDenoiser::from_model_space`] before FK, losses or output; both are the
//! identity for a raw model. The trajectory condition stays raw (the trajectory model is not
//! standardised).
//!
//! **Masks.** The partner mask replaces both partner groups by their null tokens (CFG). The
//! speech mask ("audio off", [`MotionDenoiserConfig::speech_null`]) replaces both speech
//! groups, the own by its own null token and the partner's by the partner speech null token,
//! so the partner's motion can stay while no voice reaches the model.
//!
//! Every condition group is tokenized separately (own Linear, own learned group embedding,
//! sinusoidal position by frame time: past frame `i` at `i`, future frame `k` at `P + k`, so
//! the `x_t` token of frame `k` shares its position with that frame's conditions). The
//! sequence is `[step | m | m_ref | p | s | s_ref | x_t]`; only `x_t` positions are read out.
//! Ablations remove a group entirely (no parameters, no tokens), or merge all conditions of a
//! frame into one token by summing their embeddings ("w/o SCT"). Both persons of a pair run
//! as one batch; the partner mask (probability 0.15 in training, SPEC 4.3) is drawn by the
//! caller. With [`MotionDenoiserConfig::aligned_speech`] the own speech is also added to the
//! `x_t` token of its frame (`docs/training.md`, "The speech is not read"). The conditions
//! themselves are in [`crate::motion_conditions`]; classifier-free guidance is in
//! [`crate::guidance`].

use burn::module::Module;
use burn::nn::LinearConfig;
use burn::tensor::{Device, Int, Tensor};
use serde::{Deserialize, Serialize};

use crate::backbone::{Backbone, TransformerConfig};
use crate::batch_split::{chunk_count, try_split_batch};
use crate::error::{ModelError, check_shape, ensure};
pub use crate::motion_conditions::MotionConditions;
use crate::options::{DEFAULT_FUTURE_FRAMES, DEFAULT_PAST_FRAMES, MotionOptions};
use crate::sequence::MotionArchitecture;
use crate::standardise::{destandardised, standardised};
use crate::tokens::{NullableTokenGroup, TokenGroup, null_token, with_null};
use burn::module::Param;
use dyad_data::dataset::FeatureStats;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};

/// How the condition groups become tokens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConditionTokens {
    /// One token per group and frame (the paper's separated conditional tokens).
    Separate,
    /// One token per frame: the groups' embeddings summed (the ablation "w/o SCT").
    Merged,
}

/// Configuration of [`MotionDenoiser`], stored with every checkpoint and bundle: the
/// experiment's [`MotionOptions`] (the fields documented there) plus what the data and the
/// training decide; built by [`MotionOptions::config`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionDenoiserConfig {
    /// As [`MotionOptions::transformer`].
    pub transformer: TransformerConfig,
    /// Past frames P (SPEC 3.3: 10; `data.window.past`).
    pub past_frames: usize,
    /// Future frames F (SPEC 3.3: 45; `data.window.future`).
    pub future_frames: usize,
    /// As [`MotionOptions::partner_motion`].
    pub partner_motion: bool,
    /// As [`MotionOptions::trajectory`].
    pub trajectory: bool,
    /// As [`MotionOptions::partner_speech`].
    pub partner_speech: bool,
    /// As [`MotionOptions::condition_tokens`].
    pub condition_tokens: ConditionTokens,
    /// As [`MotionOptions::token_vocab`].
    pub token_vocab: usize,
    /// As [`MotionOptions::cacheable_conditions`] ([`MotionDenoiser::predictor`] then
    /// computes the conditions once per window).
    pub cacheable_conditions: bool,
    /// Training statistics the model standardises motion and speech with (module docs;
    /// [`MotionOptions::standardise`] asks for them); `None`: raw features (every checkpoint
    /// before issue 12).
    pub standardise: Option<FeatureStats>,
    /// A learned null token for the own speech group, trained by speech masking
    /// (`train.speech_mask_probability`); false in checkpoints before issue 12, which then
    /// have no way to switch the audio off but silence.
    pub speech_null: bool,
    /// As [`MotionOptions::root_from_trajectory`] (applied by the runtime's motion step).
    pub root_from_trajectory: bool,
    /// As [`MotionOptions::skip_gate`] ([`Backbone::gated`]); configs without the key (before
    /// issue 24) load without it.
    pub skip_gate: bool,
    /// As [`MotionOptions::frame_gate`]; configs without the key load without it.
    pub frame_gate: bool,
    /// As [`MotionOptions::aligned_speech`]; configs without the key load without it.
    pub aligned_speech: bool,
    /// As [`MotionOptions::aligned_speech_context`]; configs without the key load with 0.
    pub aligned_speech_context: usize,
    /// As [`MotionOptions::architecture`] ([`crate::sequence`]).
    pub architecture: MotionArchitecture,
    /// As [`MotionOptions::attention_radius`].
    pub attention_radius: usize,
    /// As [`MotionOptions::position_offsets`].
    pub position_offsets: usize,
}

impl Default for MotionDenoiserConfig {
    /// [`MotionOptions`]' defaults at P = 10, F = 45, raw features, no speech null token.
    fn default() -> Self {
        MotionOptions::default().config(DEFAULT_PAST_FRAMES, DEFAULT_FUTURE_FRAMES, false)
    }
}

impl MotionDenoiserConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.transformer.validate()?;
        ensure(
            self.token_vocab > 0,
            "token_vocab",
            self.token_vocab,
            "must be > 0",
        )?;
        ensure(
            self.past_frames > 0,
            "past_frames",
            self.past_frames,
            "must be > 0",
        )?;
        ensure(
            self.future_frames > 0,
            "future_frames",
            self.future_frames,
            "must be > 0",
        )?;
        if self.root_from_trajectory && !self.trajectory {
            return Err(ModelError::Config {
                key: "root_from_trajectory",
                value: "true".into(),
                reason: "the root cannot follow a trajectory the model is not given: set \
                         trajectory = true, or root_from_trajectory = false (the \"w/o traj\" \
                         ablation needs both off)"
                    .into(),
            });
        }
        // Options of the autoregressive model that the sequence baselines do not have.
        let plain_readout = "is built for the autoregressive model only; the sequence baselines \
                             keep their plain readout: set it false";
        for (on, key, reason) in [
            (
                self.root_from_trajectory,
                "root_from_trajectory",
                "applies to the autoregressive model's runtime step only; the sequence \
                 baselines generate whole clips without a control path: set it false",
            ),
            (self.skip_gate, "skip_gate", plain_readout),
            (self.frame_gate, "frame_gate", plain_readout),
            (
                self.aligned_speech,
                "aligned_speech",
                "is built for the autoregressive model only; the sequence baselines \
                 already read their speech frame by frame: set it false",
            ),
        ] {
            ensure(!(on && self.architecture.is_sequence()), key, true, reason)?;
        }
        ensure(
            self.aligned_speech_context == 0 || self.aligned_speech,
            "aligned_speech_context",
            self.aligned_speech_context,
            "widens the aligned speech, which is off: set model.aligned_speech = true or the \
             context to 0",
        )?;
        ensure(
            2 * self.aligned_speech_context < self.future_frames,
            "aligned_speech_context",
            self.aligned_speech_context,
            "must leave the window's frames in its reach: 2 * context < future_frames",
        )?;
        if let Some(stats) = &self.standardise {
            stats.validate().map_err(|e| ModelError::Config {
                key: "standardise",
                value: "the stored statistics".into(),
                reason: e.to_string(),
            })?;
        }
        self.validate_sequence()
    }

    /// Builds the denoiser (parameters drawn from the device's seeded RNG).
    pub fn init(&self, device: &Device) -> Result<MotionDenoiser, ModelError> {
        self.validate()?;
        let d = self.transformer.d_model;
        let frames = self.past_frames + self.future_frames;
        let sequence = self.architecture.is_sequence();
        let d_x = MOTION_DIM * self.architecture.persons();
        Ok(MotionDenoiser {
            backbone: Backbone::new(&self.transformer, d_x, frames, device),
            past_motion: (!sequence).then(|| TokenGroup::new(MOTION_DIM, d, device)),
            speech: TokenGroup::with_tokens(SPEECH_DIM, self.token_vocab, d, device),
            trajectory: self
                .trajectory
                .then(|| TokenGroup::new(TRAJ_DIM, d, device)),
            partner_motion: self
                .partner_motion
                .then(|| NullableTokenGroup::new(MOTION_DIM, d, device)),
            partner_speech: self
                .partner_speech
                .then(|| NullableTokenGroup::with_tokens(SPEECH_DIM, self.token_vocab, d, device)),
            speech_null: self.speech_null.then(|| null_token(d, device)),
            skip: self
                .skip_gate
                .then(|| crate::backbone::skip_gate(d, d_x, device)),
            frame_gate: self
                .frame_gate
                .then(|| crate::backbone::skip_gate(d, d_x, device)),
            aligned_speech: self.aligned_speech.then(|| {
                let frames = 2 * self.aligned_speech_context + 1;
                LinearConfig::new((SPEECH_DIM - 1) * frames, d).init(device)
            }),
            config: self.clone(),
        })
    }

    /// Tokens in one sample's sequence (step token, conditions, `x_t`).
    pub fn tokens_per_sample(&self) -> usize {
        let (p, f) = (self.past_frames, self.future_frames);
        if self.architecture.is_sequence() {
            // Step token, own speech, partner speech (LDA-dual), x_t; F frames per window.
            return 1 + (2 + usize::from(self.partner_speech)) * f;
        }
        match self.condition_tokens {
            ConditionTokens::Merged => 1 + p + f + f,
            ConditionTokens::Separate => {
                let partner_motion = if self.partner_motion { p } else { 0 };
                let future_groups =
                    1 + usize::from(self.trajectory) + usize::from(self.partner_speech);
                1 + p + partner_motion + future_groups * f + f
            }
        }
    }

    /// FLOPs of one forward of one sample: encoder and readout ([`TransformerConfig::
    /// flops_per_sample`]) plus the condition and `x_t` projections.
    pub fn flops_per_sample(&self) -> f64 {
        let (p, f, d) = (
            self.past_frames as f64,
            self.future_frames as f64,
            self.transformer.d_model as f64,
        );
        let persons = self.architecture.persons() as f64;
        let own_past = if self.architecture.is_sequence() {
            0.0
        } else {
            p
        };
        let mut inputs =
            own_past * MOTION_DIM as f64 + f * SPEECH_DIM as f64 + persons * f * MOTION_DIM as f64;
        if self.partner_motion {
            inputs += p * MOTION_DIM as f64;
        }
        if self.trajectory {
            inputs += f * TRAJ_DIM as f64;
        }
        if self.partner_speech {
            inputs += f * SPEECH_DIM as f64;
        }
        let encoder = self.transformer.flops_per_sample(
            self.tokens_per_sample(),
            self.future_frames,
            MOTION_DIM * self.architecture.persons(),
        );
        encoder + 2.0 * inputs * d
    }
}

/// G_m: predicts the clean future motion of one person (x0) from `x_t` and the conditions.
#[derive(Module, Debug)]
pub struct MotionDenoiser {
    /// Step token, `x_t` tokens, encoder and readout.
    pub backbone: Backbone,
    /// Own past motion `m` (absent in the sequence architectures, which have no past).
    pub past_motion: Option<TokenGroup>,
    /// Own future speech `s`.
    pub speech: TokenGroup,
    /// Own future trajectory `p` (absent in "w/o traj").
    pub trajectory: Option<TokenGroup>,
    /// Partner past motion `m_ref` with its null token (absent in "w/o ref.Mot").
    pub partner_motion: Option<NullableTokenGroup>,
    /// Partner future speech `s_ref` with its null token (absent without partner speech).
    pub partner_speech: Option<NullableTokenGroup>,
    /// The own speech group's null token `[d_model]` (absent without `speech_null`).
    pub speech_null: Option<Param<Tensor<1>>>,
    /// The skip gate `d_model -> 395` on the step token (absent without `skip_gate`;
    /// [`Backbone::gated`]).
    pub skip: Option<burn::nn::Linear>,
    /// The per-frame gate `d_model -> 395` on each `x_t` row's encoder state (absent without
    /// `frame_gate`; [`MotionOptions::frame_gate`]).
    pub frame_gate: Option<burn::nn::Linear>,
    /// The own speech's projection onto the `x_t` rows of the same frames
    /// ([`MotionOptions::aligned_speech`]).
    pub aligned_speech: Option<burn::nn::Linear>,
    /// The config it was built from.
    #[module(skip)]
    pub config: MotionDenoiserConfig,
}

impl MotionDenoiser {
    /// True when the own speech group has a null token, so the audio can be switched off by
    /// [`MotionConditions::speech_masked`].
    pub fn has_speech_null(&self) -> bool {
        self.speech_null.is_some()
    }

    /// True when the model works on standardised features (module docs).
    pub fn is_standardised(&self) -> bool {
        self.config.standardise.is_some()
    }

    /// Raw motion -> the model's diffusion space (standardised, or unchanged for a raw model).
    ///
    /// # Shapes
    /// - motion, output: `[batch, frames, 395]`
    pub fn to_model_space(&self, motion: Tensor<3>) -> Tensor<3> {
        match &self.config.standardise {
            None => motion,
            Some(s) => standardised(motion, &s.motion_mean, &s.motion_std),
        }
    }

    /// The model's diffusion space -> raw motion (the inverse of [`Self::to_model_space`]).
    ///
    /// # Shapes
    /// - motion, output: `[batch, frames, 395]`
    pub fn from_model_space(&self, motion: Tensor<3>) -> Tensor<3> {
        match &self.config.standardise {
            None => motion,
            Some(s) => destandardised(motion, &s.motion_mean, &s.motion_std),
        }
    }

    /// Raw speech rows -> what the speech groups read (standardised; the token column stays an
    /// index).
    ///
    /// # Shapes
    /// - speech, output: `[batch, frames, 29]`
    fn speech_in(&self, speech: Tensor<3>) -> Tensor<3> {
        match &self.config.standardise {
            None => speech,
            Some(s) => standardised(speech, &s.speech_mean, &s.speech_std),
        }
    }

    /// Predicts x0 (in the model's diffusion space, module docs).
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`, step indices in `0..steps`
    /// - conditions: see [`MotionConditions`]
    /// - output: `[batch, F, 395]`
    pub fn forward(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &MotionConditions,
    ) -> Result<Tensor<3>, ModelError> {
        let batch = conditions.batch();
        let whole = |x_t: Tensor<3>, t: Tensor<1, Int>, conditions: &MotionConditions| {
            let (tokens, p) = self.checked_tokens(&x_t, &t, conditions)?;
            let cacheable = self.config.cacheable_conditions;
            let offset = self.frame_offset(conditions);
            let out = match &self.frame_gate {
                None => self
                    .backbone
                    .forward(x_t.clone(), t.clone(), tokens, p, cacheable, offset),
                Some(gate) => {
                    let (frames, dtype) = (x_t.dims()[1], x_t.dtype());
                    let encoded =
                        self.backbone
                            .encode(x_t.clone(), t.clone(), tokens, p, cacheable, offset);
                    let n = encoded.dims()[1];
                    let rows = encoded.clone().narrow(1, n - frames, frames);
                    let g = crate::tokens::in_dtype(crate::train_ops::linear(gate, rows), dtype);
                    self.backbone.readout(encoded, frames, dtype) + g * x_t.clone()
                }
            };
            Ok(self.backbone.gated(self.skip.as_ref(), out, x_t, t))
        };
        if chunk_count(&x_t.device(), batch) == 1 {
            return whole(x_t, t, conditions);
        }
        // At inference on Flex, one chunk of the batch per thread: tokens, encoder and readout
        // of each chunk serially on its own core (crate::batch_split). Checked before any
        // tensor is cut.
        self.ensure_autoregressive()?;
        conditions.validate(&self.config)?;
        self.check_sample(&x_t, &t, batch)?;
        try_split_batch(&x_t.device(), batch, |start, len| {
            whole(
                x_t.clone().narrow(0, start, len),
                t.clone().narrow(0, start, len),
                &conditions.narrow_batch(start, len),
            )
        })
    }

    /// The encoder states of the whole sequence `[step | conditions | x_t]`
    /// ([`Backbone::encode`]), with the model's own mask setting.
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 395]`
    /// - t: `[batch]`
    /// - output: `[batch, tokens_per_sample, d_model]`
    pub fn encode(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &MotionConditions,
    ) -> Result<Tensor<3>, ModelError> {
        let (tokens, p) = self.checked_tokens(&x_t, &t, conditions)?;
        let cacheable = self.config.cacheable_conditions;
        let offset = self.frame_offset(conditions);
        Ok(self.backbone.encode(x_t, t, tokens, p, cacheable, offset))
    }

    /// The aligned speech ([`MotionOptions::aligned_speech`]) of the own speech rows, zero
    /// where the audio is switched off; `None` without it. Call after the conditions were
    /// checked.
    ///
    /// # Shapes
    /// - output: `[batch, F, d_model]`
    fn frame_offset(&self, conditions: &MotionConditions) -> Option<Tensor<3>> {
        let linear = self.aligned_speech.as_ref()?;
        let speech = self.speech_in(conditions.speech.clone());
        let columns = speech.dims()[2];
        let dtype = self.backbone.dtype();
        let continuous = crate::tokens::in_dtype(speech.narrow(2, 0, columns - 1), dtype);
        let continuous =
            crate::frame_context::with_context(continuous, self.config.aligned_speech_context);
        let offset = crate::train_ops::linear(linear, continuous);
        Some(match conditions.speech_mask() {
            // The `[batch, 1, 1]` keep factor, then one pass over the offset.
            Some(masked) => offset * crate::tokens::in_dtype(masked.neg().add_scalar(1.0), dtype),
            None => offset,
        })
    }

    /// Checks `x_t` and `t` against the conditions, then tokenizes the conditions; also
    /// returns P (the frame-time index of the first `x_t` frame).
    fn checked_tokens(
        &self,
        x_t: &Tensor<3>,
        t: &Tensor<1, Int>,
        conditions: &MotionConditions,
    ) -> Result<(Vec<Tensor<3>>, usize), ModelError> {
        self.ensure_autoregressive()?;
        let tokens = self.condition_tokens(conditions)?;
        self.check_sample(x_t, t, conditions.batch())?;
        Ok((tokens, self.config.past_frames))
    }

    /// Checks `x_t` `[batch, F, 395]` and `t` `[batch]`.
    pub(crate) fn check_sample(
        &self,
        x_t: &Tensor<3>,
        t: &Tensor<1, Int>,
        batch: usize,
    ) -> Result<(), ModelError> {
        let (b, f) = (Some(batch), Some(self.config.future_frames));
        check_shape("x_t", &x_t.dims(), &[b, f, Some(MOTION_DIM)])?;
        check_shape("t", &t.dims(), &[b])
    }

    /// The condition tokens in sequence order `[m | m_ref | p | s | s_ref]` (or the merged
    /// past and future tokens of "w/o SCT"), positions added.
    ///
    /// # Shapes
    /// - output: each `[batch, n_i, d_model]`
    pub fn condition_tokens(
        &self,
        conditions: &MotionConditions,
    ) -> Result<Vec<Tensor<3>>, ModelError> {
        let config = &self.config;
        self.ensure_autoregressive()?;
        conditions.validate(config)?;
        let (p, f) = (config.past_frames, config.future_frames);

        let mask = conditions.null_mask();
        let speech_mask = conditions.speech_mask();
        let partner_speech_mask = conditions.partner_speech_mask();
        let c = conditions.clone();
        let own_past = self
            .past_motion
            .as_ref()
            .expect("auto-regressive denoisers have the own past group")
            .forward(self.to_model_space(c.past_motion));
        let partner_past = self
            .partner_motion
            .as_ref()
            .map(|g| g.forward(self.to_model_space(c.partner_motion), mask.as_ref()));
        let mut future = vec![];
        if let Some(g) = &self.trajectory {
            future.push(g.forward(c.trajectory));
        }
        let speech = self.speech.project(self.speech_in(c.speech));
        let speech = match (&self.speech_null, &speech_mask) {
            (Some(null), Some(m)) => with_null(speech, null, m),
            _ => speech,
        };
        future.push(speech + self.speech.embedding());
        if let Some(g) = &self.partner_speech {
            future.push(g.forward(
                self.speech_in(c.partner_speech),
                partner_speech_mask.as_ref(),
            ));
        }

        let (past_pos, future_pos) = (self.backbone.positions(0, p), self.backbone.positions(p, f));
        Ok(match config.condition_tokens {
            ConditionTokens::Separate => {
                let mut tokens = vec![own_past + past_pos.clone()];
                tokens.extend(partner_past.map(|t| t + past_pos));
                tokens.extend(future.into_iter().map(|t| t + future_pos.clone()));
                tokens
            }
            ConditionTokens::Merged => {
                let past = partner_past.map_or(own_past.clone(), |t| t + own_past) + past_pos;
                let future = future
                    .into_iter()
                    .reduce(|a, b| a + b)
                    .expect("the own speech group always exists")
                    + future_pos;
                vec![past, future]
            }
        })
    }

    /// Parameter count and token count, one line (printed by the trainer and the benchmark).
    pub fn summary(&self) -> String {
        format!(
            "MotionDenoiser: {} parameters, {} tokens per sample, {:.2} GFLOP per sample forward",
            self.num_params(),
            self.config.tokens_per_sample(),
            self.config.flops_per_sample() / 1e9
        )
    }
}
