//! The trajectory model G_traj (SPEC 4.4, supplementary "Trajectory Prediction").
//!
//! In: the noisy joint future trajectories of both persons `x_t` `[batch, F, 16]` (person A in
//! columns 0..8, B in 8..16, each (x, z, yaw 6D)), step indices `[batch]`, and a
//! [`TrajectoryConditions`]: both past trajectories `[batch, P, 8]`, both persons' speech
//! `[batch, F, 29]` (the rhythm column is dropped here: mel + semantic token only, as the
//! paper does), the activity level `[batch]` in [0, 10], target positions `[batch, 2, 2]`
//! (person, x/z) that can be masked per person and sample, and (with
//! [`TrajectoryModelConfig::anchor`]) each person's anchor `[batch, 1, 8]`: the path row where
//! the conversation started, in the window frame (the supplementary's "initial body position
//! and facing direction"). Out: x0 `[batch, F, 16]`.
//!
//! The same diffusion family as the motion denoiser ([`crate::backbone`]): every condition
//! group its own projection and group embedding, framed groups with frame-time positions,
//! global groups (activity, targets, anchors) without. Sequence:
//! `[step | past A | past B | speech A | speech B | activity | target A | target B |
//! anchor A | anchor B | x_t]` (no anchor tokens without the anchor groups).
//!
//! ## The skip gate (issue 24, `trajectory.skip_gate`)
//! The readout alone has to carry `x_t` through the encoder to the output, and the trained
//! small models did not learn to: the probe of `docs/training.md` measured G_traj's x0 error
//! as flat from 60 % noise down to 1 % (it predicts the conditional mean, a slow creep where
//! the data stands or walks). With the gate, the prediction is `F + g(t) * x_t`: `g(t)`
//! `[batch, 1, 16]` is a `Linear(d_model -> 16)` of the step token (zero at initialisation,
//! so a new model starts as the plain readout), a per-step, per-column share of the noisy
//! input that the model learns (near 1 where the noise is small, near 0 where it is pure
//! noise). It is an in-model, learned form of the skip connection of Karras et al.'s
//! preconditioning (`diffusion.precondition`, whose fixed `c_skip` applies to both models).
//!
//! ## The band-limited path (issue 24, `trajectory.dct_bases`)
//! With the gate open at the small-noise steps, the last step's input noise (sigma_min of
//! the schedule, in raw metres for a raw model: 1 cm per frame at 0.01) is copied into the
//! path, and a centimetre of per-frame jitter reads as 0.3 m/s of walking. With `dct_bases`
//! K > 0 the x0 prediction (after the gate) is projected onto the first K DCT-II bases along
//! the window's frames ([`crate::band_limit`]), in training and in sampling alike: the
//! path can turn and stop within a window but cannot shake. This is G_traj's own band limit;
//! `diffusion.x0_dct_bases` band-limits both models.
//!
//! Why the anchor (issue 23): the runtime re-centres every window on a person's last
//! position, so without it nothing in G_traj's inputs says where the pair began; with it the
//! model sees how far and in which direction each person is from its start.

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::backbone::{Backbone, TransformerConfig};
use crate::band_limit::BandLimit;
use crate::batch_split::{chunk_count, try_split_batch};
use crate::error::{ModelError, check_shape, ensure};
use crate::options::{DEFAULT_FUTURE_FRAMES, DEFAULT_PAST_FRAMES, TrajectoryOptions};
use crate::path_stats::PathStats;
use crate::standardise::{destandardised, standardised};
use crate::tokens::{NullableTokenGroup, TokenGroup};
use dyad_data::layout::{MEL, SPEECH_DIM, TOKEN, TRAJ_DIM};

/// Upper end of the activity scale (SPEC 4.4: f in [0, 10]); the token sees f / 10.
pub const ACTIVITY_MAX: f32 = 10.0;

/// Configuration of [`TrajectoryModel`], stored with every checkpoint and bundle: the
/// experiment's [`TrajectoryOptions`] (the fields documented there) plus the window length;
/// built by [`TrajectoryOptions::config`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryModelConfig {
    /// As [`TrajectoryOptions::transformer`].
    pub transformer: TransformerConfig,
    /// Past frames P (`data.window.past`).
    pub past_frames: usize,
    /// Future frames F (`data.window.future`).
    pub future_frames: usize,
    /// As [`TrajectoryOptions::token_vocab`].
    pub token_vocab: usize,
    /// As [`TrajectoryOptions::cacheable_conditions`] ([`TrajectoryModel::predictor`] then
    /// computes the conditions once per window).
    pub cacheable_conditions: bool,
    /// As [`TrajectoryOptions::anchor`] (module docs); checkpoints without the key (before
    /// issue 23) load with it off.
    #[serde(default)]
    pub anchor: bool,
    /// Training statistics the model standardises its paths and speech with
    /// ([`crate::path_stats`]; [`TrajectoryOptions::standardise`] asks for them); `None`: raw
    /// features (every checkpoint before issue 24's `trajectory.standardise`).
    #[serde(default)]
    pub standardise: Option<PathStats>,
    /// As [`TrajectoryOptions::skip_gate`] (module docs, "The skip gate"); stored model
    /// configs without the key (before issue 24) load without it.
    #[serde(default)]
    pub skip_gate: bool,
    /// As [`TrajectoryOptions::dct_bases`] (module docs, "The band-limited path"); 0 = off,
    /// and stored model configs without the key (before issue 24) load with it off.
    #[serde(default)]
    pub dct_bases: usize,
}

impl Default for TrajectoryModelConfig {
    /// [`TrajectoryOptions`]' defaults at P = 10, F = 45.
    fn default() -> Self {
        TrajectoryOptions::default().config(DEFAULT_PAST_FRAMES, DEFAULT_FUTURE_FRAMES)
    }
}

/// Speech features the trajectory model uses: mel + token (no rhythm).
const TRAJ_SPEECH_DIM: usize = MEL.end - MEL.start + 1;

impl TrajectoryModelConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.transformer.validate()?;
        ensure(
            self.token_vocab > 0,
            "trajectory.token_vocab",
            self.token_vocab,
            "must be > 0",
        )?;
        ensure(
            self.past_frames > 0,
            "trajectory.past_frames",
            self.past_frames,
            "must be > 0",
        )?;
        ensure(
            self.future_frames > 0,
            "trajectory.future_frames",
            self.future_frames,
            "must be > 0",
        )?;
        ensure(
            self.dct_bases <= self.future_frames,
            "trajectory.dct_bases",
            self.dct_bases,
            &format!(
                "must be at most the window's {} future frames (0 = off)",
                self.future_frames
            ),
        )?;
        match &self.standardise {
            Some(stats) => stats.validate(),
            None => Ok(()),
        }
    }

    /// Builds the model.
    pub fn init(&self, device: &Device) -> Result<TrajectoryModel, ModelError> {
        self.validate()?;
        let d = self.transformer.d_model;
        let frames = self.past_frames + self.future_frames;
        Ok(TrajectoryModel {
            backbone: Backbone::new(&self.transformer, 2 * TRAJ_DIM, frames, device),
            past: [
                TokenGroup::new(TRAJ_DIM, d, device),
                TokenGroup::new(TRAJ_DIM, d, device),
            ],
            speech: [
                TokenGroup::with_tokens(TRAJ_SPEECH_DIM, self.token_vocab, d, device),
                TokenGroup::with_tokens(TRAJ_SPEECH_DIM, self.token_vocab, d, device),
            ],
            activity: TokenGroup::new(1, d, device),
            target: [
                NullableTokenGroup::new(2, d, device),
                NullableTokenGroup::new(2, d, device),
            ],
            anchor: self.anchor.then(|| {
                [
                    TokenGroup::new(TRAJ_DIM, d, device),
                    TokenGroup::new(TRAJ_DIM, d, device),
                ]
            }),
            // Zero weights: a new model starts as the plain readout.
            skip: self
                .skip_gate
                .then(|| crate::backbone::skip_gate(d, 2 * TRAJ_DIM, device)),
            config: self.clone(),
        })
    }

    /// Tokens in one sample's sequence.
    pub fn tokens_per_sample(&self) -> usize {
        let anchors = if self.anchor { 2 } else { 0 };
        1 + 2 * self.past_frames + 2 * self.future_frames + 3 + anchors + self.future_frames
    }
}

/// The conditions of one batch of [`TrajectoryModel`] calls.
#[derive(Debug, Clone)]
pub struct TrajectoryConditions {
    /// Past trajectories of A and B, each `[batch, P, 8]`.
    pub past: [Tensor<3>; 2],
    /// Future speech features of A and B, each `[batch, F, 29]`.
    pub speech: [Tensor<3>; 2],
    /// Activity level f in [0, 10]: `[batch]`.
    pub activity: Tensor<1>,
    /// Target planar positions `[batch, 2, 2]` (person A/B, x/z).
    pub target: Tensor<3>,
    /// `[batch, 2]`, true = that person's target is omitted (null token). `None`: all given.
    pub target_masked: Option<Tensor<2, Bool>>,
    /// Anchors of A and B (where each person's conversation started, window frame), each
    /// `[batch, 1, 8]`; required by a model with anchor groups, ignored by one without.
    pub anchor: Option<[Tensor<3>; 2]>,
}

impl TrajectoryConditions {
    /// Number of samples.
    pub fn batch(&self) -> usize {
        self.activity.dims()[0]
    }

    /// Samples `start..start + len` (views, no copy).
    pub fn narrow_batch(&self, start: usize, len: usize) -> Self {
        let rows = |x: &Tensor<3>| x.clone().narrow(0, start, len);
        Self {
            past: self.past.each_ref().map(rows),
            speech: self.speech.each_ref().map(rows),
            activity: self.activity.clone().narrow(0, start, len),
            target: rows(&self.target),
            target_masked: self
                .target_masked
                .as_ref()
                .map(|m| m.clone().narrow(0, start, len)),
            anchor: self.anchor.as_ref().map(|a| a.each_ref().map(rows)),
        }
    }

    /// Checks every tensor against the config.
    pub fn validate(&self, config: &TrajectoryModelConfig) -> Result<(), ModelError> {
        let b = Some(self.batch());
        let (p, f) = (Some(config.past_frames), Some(config.future_frames));
        for (i, past) in self.past.iter().enumerate() {
            check_shape(
                ["past[A]", "past[B]"][i],
                &past.dims(),
                &[b, p, Some(TRAJ_DIM)],
            )?;
        }
        for (i, speech) in self.speech.iter().enumerate() {
            check_shape(
                ["speech[A]", "speech[B]"][i],
                &speech.dims(),
                &[b, f, Some(SPEECH_DIM)],
            )?;
        }
        check_shape("target", &self.target.dims(), &[b, Some(2), Some(2)])?;
        if let Some(mask) = &self.target_masked {
            check_shape("target_masked", &mask.dims(), &[b, Some(2)])?;
        }
        match (&self.anchor, config.anchor) {
            (Some(anchor), _) => {
                for (i, a) in anchor.iter().enumerate() {
                    check_shape(
                        ["anchor[A]", "anchor[B]"][i],
                        &a.dims(),
                        &[b, Some(1), Some(TRAJ_DIM)],
                    )?;
                }
            }
            (None, true) => {
                return Err(ModelError::Config {
                    key: "trajectory.anchor",
                    value: "true".into(),
                    reason: "the model reads each person's anchor; the conditions have none".into(),
                });
            }
            (None, false) => {}
        }
        Ok(())
    }
}

/// G_traj: predicts both persons' clean future trajectories (x0).
#[derive(Module, Debug)]
pub struct TrajectoryModel {
    /// Step token, `x_t` tokens, encoder and readout.
    pub backbone: Backbone,
    /// Past trajectory groups of A and B.
    pub past: [TokenGroup; 2],
    /// Speech groups (mel + token) of A and B.
    pub speech: [TokenGroup; 2],
    /// The activity level token.
    pub activity: TokenGroup,
    /// Target position groups of A and B, with null tokens for omitted targets.
    pub target: [NullableTokenGroup; 2],
    /// Anchor groups of A and B (absent in models before issue 23).
    pub anchor: Option<[TokenGroup; 2]>,
    /// The skip gate `d_model -> 16` on the step token (absent without
    /// [`TrajectoryModelConfig::skip_gate`]; module docs).
    pub skip: Option<Linear>,
    /// The config it was built from.
    #[module(skip)]
    pub config: TrajectoryModelConfig,
}

impl TrajectoryModel {
    /// Predicts x0 (in the model's diffusion space: standardised paths for a model with
    /// [`TrajectoryModelConfig::standardise`]; the conditions are always raw).
    ///
    /// # Shapes
    /// - x_t: `[batch, F, 16]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 16]`
    pub fn forward(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        c: &TrajectoryConditions,
    ) -> Result<Tensor<3>, ModelError> {
        let batch = c.batch();
        let whole = |x_t: Tensor<3>, t: Tensor<1, Int>, c: &TrajectoryConditions| {
            let tokens = self.condition_tokens(c)?;
            self.check_sample(&x_t, &t, c.batch())?;
            let (p, cacheable) = (self.config.past_frames, self.config.cacheable_conditions);
            let out = self
                .backbone
                .forward(x_t.clone(), t.clone(), tokens, p, cacheable, None);
            Ok(self.finished(out, x_t, t))
        };
        if chunk_count(&x_t.device(), batch) == 1 {
            return whole(x_t, t, c);
        }
        // At inference on Flex, one chunk of the batch per thread (crate::batch_split), checked
        // before any tensor is cut.
        c.validate(&self.config)?;
        self.check_sample(&x_t, &t, batch)?;
        try_split_batch(&x_t.device(), batch, |start, len| {
            whole(
                x_t.clone().narrow(0, start, len),
                t.clone().narrow(0, start, len),
                &c.narrow_batch(start, len),
            )
        })
    }

    /// The x0 prediction from the readout: plus the skip gate's share of `x_t`, then projected
    /// onto the low DCT bases (module docs; the readout unchanged with neither).
    ///
    /// # Shapes
    /// - out, x_t: `[batch, F, 16]`
    /// - t: `[batch]`
    /// - output: `[batch, F, 16]`
    pub(crate) fn finished(&self, out: Tensor<3>, x_t: Tensor<3>, t: Tensor<1, Int>) -> Tensor<3> {
        let out = self.backbone.gated(self.skip.as_ref(), out, x_t, t);
        match self.config.dct_bases {
            0 => out,
            k => BandLimit::new(k).apply(out),
        }
    }

    /// Checks `x_t` `[batch, F, 16]` and `t` `[batch]`.
    pub(crate) fn check_sample(
        &self,
        x_t: &Tensor<3>,
        t: &Tensor<1, Int>,
        batch: usize,
    ) -> Result<(), ModelError> {
        let f = self.config.future_frames;
        check_shape(
            "x_t",
            &x_t.dims(),
            &[Some(batch), Some(f), Some(2 * TRAJ_DIM)],
        )?;
        check_shape("t", &t.dims(), &[Some(batch)])
    }

    /// The condition tokens in sequence order
    /// `[past A | past B | speech A | speech B | activity | target A | target B | anchor A |
    /// anchor B]` (the anchors only in a model with anchor groups).
    ///
    /// # Shapes
    /// - output: each `[batch, n_i, d_model]`
    pub fn condition_tokens(&self, c: &TrajectoryConditions) -> Result<Vec<Tensor<3>>, ModelError> {
        let config = &self.config;
        c.validate(config)?;
        let b = c.batch();
        let (p, f) = (config.past_frames, config.future_frames);
        let device = c.activity.device();
        let keep: Vec<i64> = MEL.map(|c| c as i64).chain([TOKEN as i64]).collect();
        let keep = Tensor::<1, Int>::from_data(TensorData::new(keep, [TRAJ_SPEECH_DIM]), &device);

        let (past_pos, future_pos) = (self.backbone.positions(0, p), self.backbone.positions(p, f));
        let mut tokens = Vec::with_capacity(7);
        let stats = config.standardise.as_ref();
        // A person's path rows (past, anchor) in the model's space.
        let path_in = |person: usize, x: Tensor<3>| match stats {
            None => x,
            Some(s) => {
                let (mean, std) = s.person(person);
                standardised(x, mean, std)
            }
        };
        for (person, (group, past)) in self.past.iter().zip(&c.past).enumerate() {
            tokens.push(group.forward(path_in(person, past.clone())) + past_pos.clone());
        }
        for (group, speech) in self.speech.iter().zip(&c.speech) {
            let speech = match stats {
                None => speech.clone(),
                // The token column is an index: its mean 0 / std 1 keep it one.
                Some(s) => {
                    let (mut mean, mut std) = (s.speech_mean.clone(), s.speech_std.clone());
                    (mean[TOKEN], std[TOKEN]) = (0.0, 1.0);
                    standardised(speech.clone(), &mean, &std)
                }
            };
            let speech = speech.select(2, keep.clone());
            tokens.push(group.forward(speech) + future_pos.clone());
        }
        let activity = c
            .activity
            .clone()
            .div_scalar(ACTIVITY_MAX)
            .reshape([b, 1, 1]);
        tokens.push(self.activity.forward(activity));
        let target_all = match stats {
            None => c.target.clone(),
            Some(s) => {
                let (mean, std) = s.target();
                standardised(c.target.clone().reshape([b, 1, 4]), &mean, &std).reshape([b, 2, 2])
            }
        };
        for (person, group) in self.target.iter().enumerate() {
            let target = target_all.clone().narrow(1, person, 1);
            let mask = c
                .target_masked
                .as_ref()
                .map(|m| m.clone().narrow(1, person, 1).float().reshape([b, 1, 1]));
            tokens.push(group.forward(target, mask.as_ref()));
        }
        if let (Some(groups), Some(anchor)) = (&self.anchor, &c.anchor) {
            for (person, (group, a)) in groups.iter().zip(anchor).enumerate() {
                tokens.push(group.forward(path_in(person, a.clone())));
            }
        }
        Ok(tokens)
    }

    /// True when the model works on standardised paths ([`crate::path_stats`]).
    pub fn is_standardised(&self) -> bool {
        self.config.standardise.is_some()
    }

    /// Raw pair paths -> the model's diffusion space (standardised, or unchanged for a raw
    /// model).
    ///
    /// # Shapes
    /// - paths, output: `[batch, frames, 16]`
    pub fn to_model_space(&self, paths: Tensor<3>) -> Tensor<3> {
        match &self.config.standardise {
            None => paths,
            Some(s) => standardised(paths, &s.path_mean, &s.path_std),
        }
    }

    /// The model's diffusion space -> raw pair paths (the inverse of [`Self::to_model_space`]).
    ///
    /// # Shapes
    /// - paths, output: `[batch, frames, 16]`
    pub fn from_model_space(&self, paths: Tensor<3>) -> Tensor<3> {
        match &self.config.standardise {
            None => paths,
            Some(s) => destandardised(paths, &s.path_mean, &s.path_std),
        }
    }

    /// Whether the model reads each person's anchor ([`TrajectoryModelConfig::anchor`]).
    pub fn has_anchor(&self) -> bool {
        self.anchor.is_some()
    }

    /// Parameter and token count, one line.
    pub fn summary(&self) -> String {
        format!(
            "TrajectoryModel: {} parameters, {} tokens per sample",
            self.num_params(),
            self.config.tokens_per_sample()
        )
    }
}

/// The trajectory loss `L_traj = MSE(A) + MSE(B)` (supplementary "Trajectory Prediction").
#[derive(Debug, Clone)]
pub struct TrajectoryLoss {
    /// MSE of person A's trajectory `[1]`.
    pub person_a: Tensor<1>,
    /// MSE of person B's trajectory `[1]`.
    pub person_b: Tensor<1>,
    /// Their sum `[1]`.
    pub total: Tensor<1>,
}

/// Computes [`TrajectoryLoss`].
///
/// # Shapes
/// - prediction, target: `[batch, F, 16]`
pub fn trajectory_loss(
    prediction: Tensor<3>,
    target: Tensor<3>,
) -> Result<TrajectoryLoss, ModelError> {
    let dims = target.dims();
    check_shape("target", &dims, &[None, None, Some(2 * TRAJ_DIM)])?;
    check_shape(
        "prediction",
        &prediction.dims(),
        &[Some(dims[0]), Some(dims[1]), Some(2 * TRAJ_DIM)],
    )?;
    let error = (prediction - target).square();
    let person_a = error.clone().narrow(2, 0, TRAJ_DIM).mean();
    let person_b = error.narrow(2, TRAJ_DIM, TRAJ_DIM).mean();
    let total = person_a.clone() + person_b.clone();
    Ok(TrajectoryLoss {
        person_a,
        person_b,
        total,
    })
}
