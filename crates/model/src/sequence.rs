//! Sequence-level denoising: the LDA baselines of SPEC 7 (LDA-single, LDA-dual) as an
//! architecture of [`MotionDenoiser`].
//!
//! Listen-Denoise-Action (Alexanderson et al. 2023, "Listen, denoise, action! Audio-driven
//! motion synthesis with diffusion models", `simonalexanderson/ListenDenoiseAction`) denoises
//! a whole motion sequence from the audio features of the same frames, with no past motion and
//! no auto-regression: a stack of conformer blocks (translation-invariant relative
//! self-attention plus a convolution module) over one token per frame, audio features added to
//! the frame's token, the diffusion step as a conditioning embedding. Trained on short windows,
//! it generates clips of any length in one diffusion, because relative attention depends only
//! on frame differences.
//!
//! **The network used here** is this framework's denoising transformer ([`crate::backbone`]),
//! so that the baselines differ from our model only in what they condition on and how they
//! generate:
//! - Tokens `[step | s | s_ref | x_t]` over the T frames of the sequence: the step token
//!   (sinusoid -> MLP), the own speech `s` `[T, 29]` (mel, rhythm, semantic token: the same
//!   features as our model), for LDA-dual the second person's speech `s_ref` as its own token
//!   group, and the noisy sequence `x_t`: `[T, 395]` (LDA-single, one person) or `[T, 790]`
//!   (LDA-dual: both persons' features per frame, A then B, in one shared frame). No past
//!   motion, no partner motion, no trajectory.
//! - Positions: the sinusoid of the frame index, shared by the frame's tokens, plus **local
//!   attention**: a token attends only to tokens within `attention_radius` frames of its own
//!   frame (and to the step token; the step token attends only to itself). Every token thus
//!   sees the same neighbourhood whatever the sequence length, which gives the translation
//!   invariance LDA gets from relative attention. In training each window's positions start at
//!   a random offset in `0..position_offsets` (randomised positional encodings, Ruoss et al.
//!   2023), so the absolute sinusoid of every frame of a clip up to that length has been seen
//!   and the attention must rely on frame differences; generation uses offset 0.
//! - Post-norm transformer encoder layers (GELU, the configured width), read out at the `x_t`
//!   positions, x0 prediction, the same 8-step cosine DDPM and the same losses.
//!
//! Differences from LDA's network: transformer layers instead of conformer blocks (no
//! depth-wise convolution module, no macaron feed-forward); a banded attention mask over
//! absolute (randomly offset) sinusoids instead of learned relative position encodings; the
//! step as a token instead of an additive embedding; the audio as separate tokens (our speech
//! features, not LDA's mel + pitch + beat features); no style conditioning; x0 prediction
//! with 8 steps instead of LDA's noise prediction with a longer schedule.
//!
//! Data flow: training windows are the window item's F future frames (the past is not read)
//! with the window normalisation of the data pipeline (origin at the root just before the
//! window, random yaw); the generator ([`dyad-runtime`'s `sequence` module]) runs one
//! diffusion over all frames of a clip and places the result at the ground-truth start.

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::denoiser::{ConditionTokens, MotionDenoiser, MotionDenoiserConfig};
use crate::error::{ModelError, check_shape, ensure};
use crate::tokens::in_dtype;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM};

/// Which kind of motion denoiser a config builds (`model.architecture`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionArchitecture {
    /// The paper's reactive dual-stream denoiser over windows of P past and F future frames.
    #[default]
    Autoregressive,
    /// LDA-single: one person over a whole sequence from its own speech only.
    SequenceSingle,
    /// LDA-dual: both persons together over a whole sequence from both speeches.
    SequenceDual,
}

impl MotionArchitecture {
    /// Whether the model generates whole sequences ([`MotionDenoiser::forward_sequence`]).
    pub fn is_sequence(self) -> bool {
        self != MotionArchitecture::Autoregressive
    }

    /// Persons per sample of `x_t` (2 only for LDA-dual).
    pub fn persons(self) -> usize {
        match self {
            MotionArchitecture::SequenceDual => 2,
            _ => 1,
        }
    }

    /// The config value.
    pub fn as_str(self) -> &'static str {
        match self {
            MotionArchitecture::Autoregressive => "autoregressive",
            MotionArchitecture::SequenceSingle => "sequence_single",
            MotionArchitecture::SequenceDual => "sequence_dual",
        }
    }
}

impl MotionDenoiserConfig {
    /// The checks that only concern the sequence architectures: they have no past, partner
    /// motion or trajectory group, LDA-dual has the second speech group and LDA-single not.
    pub(crate) fn validate_sequence(&self) -> Result<(), ModelError> {
        let a = self.architecture;
        if !a.is_sequence() {
            return Ok(());
        }
        let why = |what: &str| format!("must be {what} for architecture `{}`", a.as_str());
        ensure(
            !self.partner_motion,
            "partner_motion",
            self.partner_motion,
            &why("false"),
        )?;
        ensure(
            !self.trajectory,
            "trajectory",
            self.trajectory,
            &why("false"),
        )?;
        let dual = a == MotionArchitecture::SequenceDual;
        ensure(
            self.partner_speech == dual,
            "partner_speech",
            self.partner_speech,
            &why(if dual { "true" } else { "false" }),
        )?;
        ensure(
            !self.cacheable_conditions,
            "cacheable_conditions",
            self.cacheable_conditions,
            &why("false"),
        )?;
        ensure(
            self.condition_tokens == ConditionTokens::Separate,
            "condition_tokens",
            "merged",
            &why("\"separate\""),
        )?;
        // Standardisation and the own-speech null token act in the window forward only; the
        // sequence forward reads raw features and has no speech masking.
        ensure(
            self.standardise.is_none(),
            "standardise",
            true,
            &why("off (the sequence baselines run on raw features)"),
        )?;
        ensure(
            !self.speech_null,
            "speech_null",
            self.speech_null,
            &why("false (set train.speech_mask_probability = 0)"),
        )?;
        ensure(
            self.attention_radius > 0,
            "attention_radius",
            self.attention_radius,
            "must be > 0",
        )?;
        ensure(
            self.position_offsets > 0,
            "position_offsets",
            self.position_offsets,
            "must be > 0 (1 = no random offset)",
        )
    }
}

/// The conditions of one batch of [`MotionDenoiser::forward_sequence`] calls.
#[derive(Debug, Clone)]
pub struct SequenceConditions {
    /// Own speech `s` (LDA-dual: person A's): `[batch, T, 29]`.
    pub speech: Tensor<3>,
    /// LDA-dual only: person B's speech `[batch, T, 29]`.
    pub partner_speech: Option<Tensor<3>>,
    /// LDA-dual only: per-sample mask `[batch]` replacing B's speech by its null token.
    pub partner_masked: Option<Tensor<1, Bool>>,
    /// Per sample, the position of its first frame (empty: all 0, as in generation).
    pub offsets: Vec<usize>,
}

/// Sinusoidal frame positions `offset_b + 0..frames` per sample, computed in f64 on the CPU
/// (the interleaved layout of [`crate::sinusoid`]).
///
/// # Shapes
/// - output: `[batch, frames, d]` with `batch = offsets.len()`
pub fn offset_positions(offsets: &[usize], frames: usize, d: usize, device: &Device) -> Tensor<3> {
    let freqs: Vec<f64> = (0..d / 2)
        .map(|i| 10_000f64.powf(-2.0 * i as f64 / d as f64))
        .collect();
    let mut values = Vec::with_capacity(offsets.len() * frames * d);
    for &offset in offsets {
        for k in 0..frames {
            let pos = (offset + k) as f64;
            for &w in &freqs {
                values.push((pos * w).sin() as f32);
                values.push((pos * w).cos() as f32);
            }
        }
    }
    Tensor::from_data(TensorData::new(values, [offsets.len(), frames, d]), device)
}

/// The local-attention mask of a sequence `[step | groups x T frames]` (true = masked): frame
/// tokens attend to the step token and to frame tokens at most `radius` frames away; the step
/// token attends only to itself (so no state depends on the sequence length).
///
/// # Shapes
/// - output: `[n, n]` with `n = 1 + groups * frames`
pub fn local_attention_mask(
    groups: usize,
    frames: usize,
    radius: usize,
    device: &Device,
) -> Tensor<2, Bool> {
    let n = 1 + groups * frames;
    let frame = |i: usize| (i - 1) % frames;
    let mut mask = vec![false; n * n];
    for i in 0..n {
        for j in 0..n {
            mask[i * n + j] = match (i, j) {
                (0, 0) => false,
                (0, _) => true,
                (_, 0) => false,
                _ => frame(i).abs_diff(frame(j)) > radius,
            };
        }
    }
    Tensor::from_data(TensorData::new(mask, [n, n]), device)
}

impl MotionDenoiser {
    /// The error for calling the window forward on a sequence model (or the reverse).
    pub(crate) fn ensure_autoregressive(&self) -> Result<(), ModelError> {
        let a = self.config.architecture;
        ensure(
            !a.is_sequence(),
            "architecture",
            a.as_str(),
            "a sequence-level model (LDA baseline) has no window forward; it generates whole sequences (forward_sequence)",
        )
    }

    /// Predicts the clean sequence x0 of a sequence-level model (module docs).
    ///
    /// # Shapes
    /// - x_t: `[batch, T, 395 * persons]` (LDA-dual: A's 395 features, then B's, per frame)
    /// - t: `[batch]`, step indices
    /// - conditions: see [`SequenceConditions`] (`[batch, T, 29]` each)
    /// - output: `[batch, T, 395 * persons]`
    pub fn forward_sequence(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: &SequenceConditions,
    ) -> Result<Tensor<3>, ModelError> {
        let a = self.config.architecture;
        ensure(
            a.is_sequence(),
            "architecture",
            a.as_str(),
            "forward_sequence needs a sequence architecture",
        )?;
        let [b, frames, _] = x_t.dims();
        let d_x = MOTION_DIM * a.persons();
        check_shape("x_t", &x_t.dims(), &[Some(b), None, Some(d_x)])?;
        ensure(
            frames > 0,
            "frames",
            frames,
            "a sequence needs at least one frame",
        )?;
        check_shape("t", &t.dims(), &[Some(b)])?;
        let speech_shape = [Some(b), Some(frames), Some(SPEECH_DIM)];
        check_shape("speech", &conditions.speech.dims(), &speech_shape)?;
        let offsets = match conditions.offsets.len() {
            0 => vec![0; b],
            n if n == b => conditions.offsets.clone(),
            n => {
                return Err(ModelError::Shape {
                    name: "offsets",
                    actual: vec![n],
                    expected: format!("[{b}] or []"),
                });
            }
        };
        let device = x_t.device();
        let d = self.config.transformer.d_model;
        let positions = in_dtype(
            offset_positions(&offsets, frames, d, &device),
            self.backbone.dtype(),
        );
        let dtype = x_t.dtype();

        let mut sequence = vec![self.backbone.timestep.forward(t)];
        sequence.push(self.speech.forward(conditions.speech.clone()) + positions.clone());
        match (&self.partner_speech, &conditions.partner_speech) {
            (Some(group), Some(s)) => {
                check_shape("partner_speech", &s.dims(), &speech_shape)?;
                let mask = conditions
                    .partner_masked
                    .as_ref()
                    .map(|m| m.clone().float().unsqueeze_dims::<3>(&[1, 2]));
                sequence.push(group.forward(s.clone(), mask.as_ref()) + positions.clone());
            }
            (None, None) => {}
            (Some(_), None) => {
                return Err(ModelError::Shape {
                    name: "partner_speech",
                    actual: vec![],
                    expected: format!("[{b}, {frames}, {SPEECH_DIM}] (LDA-dual hears both)"),
                });
            }
            (None, Some(s)) => {
                return Err(ModelError::Shape {
                    name: "partner_speech",
                    actual: s.dims().to_vec(),
                    expected: "none (LDA-single hears only its own speech)".into(),
                });
            }
        }
        let groups = sequence.len();
        sequence.push(self.backbone.noisy.forward(x_t) + positions);
        let tokens = self.backbone.dropout.forward(Tensor::cat(sequence, 1));
        let mask = local_attention_mask(groups, frames, self.config.attention_radius, &device);
        let encoded = if device.is_autodiff() {
            // Burn's own encoder, its dropout drawn by Burn (the baselines' runs were trained
            // so; crate::encoder::train would draw other masks).
            self.backbone.encode_burn(tokens, Some(mask))
        } else {
            self.backbone.encode_inference(tokens, Some(mask))
        };
        Ok(self.backbone.readout(encoded, frames, dtype))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::TransformerConfig;
    use burn::tensor::Distribution;

    fn config(architecture: MotionArchitecture, radius: usize) -> MotionDenoiserConfig {
        MotionDenoiserConfig {
            transformer: TransformerConfig {
                d_model: 16,
                n_heads: 2,
                n_layers: 2,
                d_ff: 32,
                dropout: 0.0,
            },
            past_frames: 1,
            future_frames: 8,
            partner_motion: false,
            trajectory: false,
            partner_speech: architecture == MotionArchitecture::SequenceDual,
            token_vocab: 8,
            architecture,
            attention_radius: radius,
            ..Default::default()
        }
    }

    fn random(shape: [usize; 3], device: &Device) -> Tensor<3> {
        Tensor::random(shape, Distribution::Normal(0.0, 1.0), device)
    }

    fn values(t: Tensor<3>) -> Vec<f32> {
        t.into_data().try_to_vec().unwrap()
    }

    #[test]
    fn any_length_in_and_out_for_both_architectures() {
        let device = Device::flex();
        for a in [
            MotionArchitecture::SequenceSingle,
            MotionArchitecture::SequenceDual,
        ] {
            let model = config(a, 3).init(&device).unwrap();
            assert!(model.past_motion.is_none() && model.partner_motion.is_none());
            let w = MOTION_DIM * a.persons();
            for frames in [5, 23] {
                let dual = a == MotionArchitecture::SequenceDual;
                let conditions = SequenceConditions {
                    speech: random([2, frames, SPEECH_DIM], &device),
                    partner_speech: dual.then(|| random([2, frames, SPEECH_DIM], &device)),
                    partner_masked: None,
                    offsets: vec![0, 100],
                };
                let t = Tensor::<1, Int>::zeros([2], &device);
                let out = model
                    .forward_sequence(random([2, frames, w], &device), t, &conditions)
                    .unwrap();
                assert_eq!(out.dims(), [2, frames, w]);
            }
        }
    }

    #[test]
    fn wrong_inputs_are_refused_by_name() {
        let device = Device::flex();
        let single = config(MotionArchitecture::SequenceSingle, 3)
            .init(&device)
            .unwrap();
        let conditions = SequenceConditions {
            speech: random([1, 4, SPEECH_DIM], &device),
            partner_speech: Some(random([1, 4, SPEECH_DIM], &device)),
            partner_masked: None,
            offsets: vec![],
        };
        let t = Tensor::<1, Int>::zeros([1], &device);
        let err = single
            .forward_sequence(random([1, 4, MOTION_DIM], &device), t.clone(), &conditions)
            .unwrap_err()
            .to_string();
        assert!(err.contains("partner_speech"), "{err}");
        let err = single
            .forward_sequence(random([1, 4, 2 * MOTION_DIM], &device), t, &conditions)
            .unwrap_err()
            .to_string();
        assert!(err.contains("x_t"), "{err}");
        let bad = MotionDenoiserConfig {
            trajectory: true,
            ..config(MotionArchitecture::SequenceSingle, 3)
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(
            err.contains("`trajectory`") && err.contains("sequence_single"),
            "{err}"
        );
    }

    #[test]
    fn a_frame_sees_only_its_neighbourhood() {
        // One layer, radius 2: the output at frame 0 cannot depend on inputs 3 or more frames
        // away; with two layers the reach is 4 frames.
        let device = Device::flex();
        for (layers, reach) in [(1usize, 2usize), (2, 4)] {
            let mut c = config(MotionArchitecture::SequenceSingle, 2);
            c.transformer.n_layers = layers;
            let model = c.init(&device).unwrap();
            let frames = 12;
            let x = random([1, frames, MOTION_DIM], &device);
            let speech = random([1, frames, SPEECH_DIM], &device);
            let run = |x: Tensor<3>, speech: Tensor<3>| {
                let conditions = SequenceConditions {
                    speech,
                    partner_speech: None,
                    partner_masked: None,
                    offsets: vec![],
                };
                let t = Tensor::<1, Int>::zeros([1], &device);
                values(
                    model
                        .forward_sequence(x, t, &conditions)
                        .unwrap()
                        .narrow(1, 0, 1),
                )
            };
            let base = run(x.clone(), speech.clone());
            // Change every frame from reach + 1 on: frame 0 is unchanged.
            let far = frames - reach - 1;
            let changed = |t: &Tensor<3>| {
                let w = t.dims()[2];
                Tensor::cat(
                    vec![
                        t.clone().narrow(1, 0, reach + 1),
                        random([1, far, w], &device),
                    ],
                    1,
                )
            };
            let out = run(changed(&x), changed(&speech));
            let diff = base
                .iter()
                .zip(&out)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(diff < 1e-5, "layers {layers}: {diff}");
            // Changing a frame inside the reach changes frame 0.
            let near = Tensor::cat(
                vec![
                    x.clone().narrow(1, 0, reach),
                    random([1, frames - reach, MOTION_DIM], &device),
                ],
                1,
            );
            let out = run(near, speech);
            assert!(base.iter().zip(&out).any(|(a, b)| (a - b).abs() > 1e-4));
        }
    }

    #[test]
    fn the_mask_lets_the_step_token_see_only_itself() {
        let device = Device::flex();
        let mask: Vec<bool> = local_attention_mask(2, 3, 1, &device)
            .into_data()
            .try_to_vec()
            .unwrap();
        let n = 7;
        assert_eq!(&mask[..n], &[false, true, true, true, true, true, true]);
        // Row of group 0, frame 0 (token 1): frames 0 and 1 of both groups, and the step.
        assert_eq!(
            &mask[n..2 * n],
            &[false, false, false, true, false, false, true]
        );
    }

    /// `MotionDenoiser::past_motion` became an `Option` for the sequence architectures; a
    /// checkpoint written while it was a plain group must still load (an `Option` adds no
    /// segment to the parameter paths).
    #[test]
    fn a_group_saved_plain_loads_into_its_optional_field() {
        use crate::tokens::TokenGroup;
        use burn::module::Module;
        #[derive(Module, Debug)]
        struct Plain {
            past_motion: TokenGroup,
        }
        #[derive(Module, Debug)]
        struct Optional {
            past_motion: Option<TokenGroup>,
        }
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.bpk");
        let plain = Plain {
            past_motion: TokenGroup::new(5, 4, &device),
        };
        let want: Vec<f32> = plain
            .past_motion
            .projection
            .weight
            .val()
            .into_data()
            .try_to_vec()
            .unwrap();
        plain.save_file(&path).unwrap();
        let loaded = Optional {
            past_motion: Some(TokenGroup::new(5, 4, &device)),
        }
        .try_load_file(&path)
        .unwrap();
        let got: Vec<f32> = loaded
            .past_motion
            .unwrap()
            .projection
            .weight
            .val()
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(got, want);
    }

    #[test]
    fn window_forward_is_refused_for_sequence_models() {
        let device = Device::flex();
        let model = config(MotionArchitecture::SequenceSingle, 3)
            .init(&device)
            .unwrap();
        let conditions = crate::MotionConditions {
            past_motion: Tensor::zeros([1, 1, MOTION_DIM], &device),
            trajectory: Tensor::zeros([1, 8, 8], &device),
            speech: Tensor::zeros([1, 8, SPEECH_DIM], &device),
            partner_motion: Tensor::zeros([1, 1, MOTION_DIM], &device),
            partner_speech: Tensor::zeros([1, 8, SPEECH_DIM], &device),
            partner_masked: None,
            speech_masked: None,
        };
        let err = model
            .forward(
                Tensor::zeros([1, 8, MOTION_DIM], &device),
                Tensor::zeros([1], &device),
                &conditions,
            )
            .unwrap_err()
            .to_string();
        assert!(err.contains("sequence-level"), "{err}");
    }
}
