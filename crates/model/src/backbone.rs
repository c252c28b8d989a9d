//! The denoising transformer shared by the motion denoiser and the trajectory model.
//!
//! In: the noisy sample `x_t` `[batch, frames, d_x]`, step indices `[batch]`, and the already
//! tokenized condition groups `[batch, n_i, d_model]`. The sequence is
//! `[step token | condition tokens ... | x_t tokens]`; after the encoder only the `x_t`
//! positions are read out (CAMDM's layout) and projected back to `d_x`: the x0 prediction.
//! Out: `[batch, frames, d_x]`.
//!
//! With *cacheable conditions* (SPEC 4.1 "Option", `cacheable_conditions` in the model
//! configs) the encoder gets an attention mask: condition tokens attend only to condition
//! tokens, never to the step token or the `x_t` tokens, so their encoder states do not depend
//! on the diffusion step and can be computed once per window ([`crate::encoder::cached`]). The step and
//! `x_t` tokens still attend to every token. The mask changes no parameter: a checkpoint of
//! either kind loads into the other, only the numbers differ.
//!
//! Layer choices follow the paper's printout (supplementary "Model Architecture"), which is
//! PyTorch's `nn.TransformerEncoderLayer` defaults plus MDM's GELU: post-norm, GELU,
//! LayerNorm eps 1e-5, dropout on the positional encoding and inside every layer.

use burn::module::Module;
use burn::nn::transformer::{TransformerEncoder, TransformerEncoderConfig};
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig};
use burn::tensor::{Bool, DType, Device, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::dropout::dropout;
use crate::error::{ModelError, ensure};
use crate::packed::PackCell;
use crate::sinusoid::sinusoid_table;
use crate::tokens::{TimestepEmbedder, TokenGroup, in_dtype};

/// Size of the transformer encoder.
///
/// Defaults are the paper's printout (d_model 512, 4 heads, feed-forward 1024, 4 layers,
/// dropout 0.2); the main text also quotes 256 / 2048, which is just another config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransformerConfig {
    /// Token width.
    pub d_model: usize,
    /// Attention heads; must divide `d_model`.
    pub n_heads: usize,
    /// Encoder layers.
    pub n_layers: usize,
    /// Width of the position-wise feed-forward layer.
    pub d_ff: usize,
    /// Dropout probability (positional encoding and every encoder layer).
    pub dropout: f64,
}

impl Default for TransformerConfig {
    fn default() -> Self {
        Self {
            d_model: 512,
            n_heads: 4,
            n_layers: 4,
            d_ff: 1024,
            dropout: 0.2,
        }
    }
}

impl TransformerConfig {
    /// Checks every field; `prefix`-free keys are reported as `transformer.<field>`.
    pub fn validate(&self) -> Result<(), ModelError> {
        let d = self.d_model;
        ensure(
            d > 0 && d.is_multiple_of(2),
            "transformer.d_model",
            d,
            "must be even and > 0",
        )?;
        ensure(
            self.n_heads > 0,
            "transformer.n_heads",
            self.n_heads,
            "must be > 0",
        )?;
        ensure(
            d.is_multiple_of(self.n_heads),
            "transformer.n_heads",
            self.n_heads,
            &format!("must divide d_model = {d}"),
        )?;
        ensure(
            self.n_layers > 0,
            "transformer.n_layers",
            self.n_layers,
            "must be > 0",
        )?;
        ensure(self.d_ff > 0, "transformer.d_ff", self.d_ff, "must be > 0")?;
        ensure(
            (0.0..1.0).contains(&self.dropout),
            "transformer.dropout",
            self.dropout,
            "must be in [0, 1)",
        )
    }

    /// Multiply-add FLOPs (2 per MAC) of the step token, the encoder over `tokens` tokens and
    /// the readout of `out_frames x d_out`, for one sample. Softmax, norms and activations are
    /// not counted (they are O(tokens * d_model)).
    pub fn flops_per_sample(&self, tokens: usize, out_frames: usize, d_out: usize) -> f64 {
        let (n, d, ff) = (tokens as f64, self.d_model as f64, self.d_ff as f64);
        let step_mlp = 2.0 * 2.0 * d * d;
        // Q, K, V, output projections; scores QK^T and the weighted sum AV; feed-forward.
        let layer = 2.0 * 4.0 * n * d * d + 2.0 * 2.0 * n * n * d + 2.0 * 2.0 * n * d * ff;
        let readout = 2.0 * out_frames as f64 * d * d_out as f64;
        step_mlp + self.n_layers as f64 * layer + readout
    }
}

/// Step token, `x_t` tokenizer, transformer encoder and x0 readout.
#[derive(Module, Debug)]
pub struct Backbone {
    /// The diffusion-step token.
    pub timestep: TimestepEmbedder,
    /// Tokenizer of the noisy sample (own projection and group embedding).
    pub noisy: TokenGroup,
    /// The transformer encoder's parameters (Burn's layers; run by the paths of
    /// [`crate::encoder`]).
    pub encoder: TransformerEncoder,
    /// Dropout on the assembled token sequence (MDM's positional-encoding dropout).
    pub dropout: Dropout,
    /// Readout `d_model -> d_x` of the `x_t` positions.
    pub output: Linear,
    /// Sinusoidal frame-time positions `[frames, d_model]` (a constant, not trained).
    pub frame_positions: Tensor<2>,
    /// The encoder's weights packed for the inference matmuls, filled on first use and
    /// dropped whenever the weights change ([`crate::packed`]).
    pub(crate) packed: PackCell,
}

impl Backbone {
    /// A backbone for samples of `d_x` features with `frames` frame-time positions available.
    pub fn new(config: &TransformerConfig, d_x: usize, frames: usize, device: &Device) -> Self {
        let d = config.d_model;
        let encoder =
            TransformerEncoderConfig::new(d, config.d_ff, config.n_heads, config.n_layers)
                .with_dropout(config.dropout)
                .with_norm_first(false)
                .init(device);
        Self {
            timestep: TimestepEmbedder::new(d, device),
            noisy: TokenGroup::new(d_x, d, device),
            encoder,
            dropout: DropoutConfig::new(config.dropout).init(),
            output: LinearConfig::new(d, d_x).init(device),
            frame_positions: sinusoid_table(frames, d, device),
            packed: PackCell::default(),
        }
    }

    /// Frame-time positions `start..start + len` as `[1, len, d_model]`, for broadcasting.
    pub fn positions(&self, start: usize, len: usize) -> Tensor<3> {
        let positions = self.frame_positions.clone().narrow(0, start, len);
        in_dtype(positions, self.dtype()).unsqueeze_dim(0)
    }

    /// The float type the backbone computes in: its parameters' (f32, or the compute type of
    /// a mixed-precision training step; [`crate::tokens`]).
    pub fn dtype(&self) -> DType {
        self.output.weight.val().dtype()
    }

    /// The readout of the `x_t` rows (the last `frames` of `encoded`), in `dtype` (the input's
    /// float type).
    ///
    /// # Shapes
    /// - encoded: `[batch, n, d_model]`
    /// - output: `[batch, frames, d_x]`
    pub(crate) fn readout(&self, encoded: Tensor<3>, frames: usize, dtype: DType) -> Tensor<3> {
        let n = encoded.dims()[1];
        in_dtype(
            crate::train_ops::linear(&self.output, encoded.narrow(1, n - frames, frames)),
            dtype,
        )
    }

    /// Predicts x0 from `x_t`, the step and the condition tokens.
    ///
    /// `x_start` is the frame-time index of the first `x_t` frame (the number of past frames);
    /// `cacheable_conditions` switches on the condition mask (see the module docs);
    /// `frame_offset` is added to the `x_t` tokens (the motion model's aligned speech).
    ///
    /// # Shapes
    /// - x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - conditions: each `[batch, n_i, d_model]` (positions already added)
    /// - frame_offset: `[batch, frames, d_model]`
    /// - output: `[batch, frames, d_x]`
    pub fn forward(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: Vec<Tensor<3>>,
        x_start: usize,
        cacheable_conditions: bool,
        frame_offset: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let [_, frames, _] = x_t.dims();
        let dtype = x_t.dtype();
        let encoded = self.encode(
            x_t,
            t,
            conditions,
            x_start,
            cacheable_conditions,
            frame_offset,
        );
        self.readout(encoded, frames, dtype)
    }

    /// The encoder states of the whole sequence `[step | conditions | x_t]` (what
    /// [`Backbone::forward`] reads its `x_t` rows from).
    ///
    /// # Shapes
    /// - x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - conditions: each `[batch, n_i, d_model]`
    /// - frame_offset: `[batch, frames, d_model]`
    /// - output: `[batch, 1 + sum n_i + frames, d_model]`
    pub fn encode(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: Vec<Tensor<3>>,
        x_start: usize,
        cacheable_conditions: bool,
        frame_offset: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let [_, frames, _] = x_t.dims();
        let device = x_t.device();
        let n_conditions: usize = conditions.iter().map(|c| c.dims()[1]).sum();
        let tokens = self.tokens(x_t, t, conditions, x_start, frame_offset);
        let mask = cacheable_conditions.then(|| condition_mask(n_conditions, frames, &device));
        if device.is_autodiff() {
            // Training: Burn's ops with dropout masks drawn in parallel (crate::encoder::train).
            self.encode_train(tokens, mask)
        } else {
            // Inference: the same layers on dyad's kernels (crate::encoder::inference).
            self.encode_inference(tokens, mask)
        }
    }

    /// The assembled token sequence `[step | conditions | x_t]` (dropout applied), the input
    /// of [`Backbone::encode_burn`] and [`Backbone::encode_inference`].
    ///
    /// # Shapes
    /// - x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - conditions: each `[batch, n_i, d_model]`
    /// - frame_offset: `[batch, frames, d_model]`, added to the `x_t` tokens
    /// - output: `[batch, 1 + sum n_i + frames, d_model]`
    pub fn tokens(
        &self,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
        conditions: Vec<Tensor<3>>,
        x_start: usize,
        frame_offset: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let [_, frames, _] = x_t.dims();
        let noisy = self.noisy.forward(x_t) + self.positions(x_start, frames);
        let noisy = match frame_offset {
            Some(offset) => noisy + offset,
            None => noisy,
        };
        let mut sequence = Vec::with_capacity(conditions.len() + 2);
        sequence.push(self.timestep.forward(t));
        sequence.extend(conditions);
        sequence.push(noisy);
        dropout(&self.dropout, Tensor::cat(sequence, 1))
    }
}

/// The skip gate of a model's x0 prediction (`trajectory.skip_gate`, `model.skip_gate`;
/// issue 24): a zero-initialised `Linear(d_model -> d_x)` of the step token. See
/// [`Backbone::gated`].
pub fn skip_gate(d_model: usize, d_x: usize, device: &Device) -> Linear {
    LinearConfig::new(d_model, d_x)
        .with_initializer(burn::nn::Initializer::Zeros)
        .init(device)
}

impl Backbone {
    /// `out + g(t) * x_t` with `g = gate(step token)` `[batch, 1, d_x]`: a learned, per-step and
    /// per-column share of the noisy input added to the readout (an in-model form of Karras et
    /// al.'s skip connection; `docs/training.md`). Unchanged without a gate; a new gate is zero,
    /// so a new model starts as the plain readout.
    ///
    /// # Shapes
    /// - out, x_t: `[batch, frames, d_x]`
    /// - t: `[batch]`
    /// - output: `[batch, frames, d_x]`
    pub fn gated(
        &self,
        gate: Option<&Linear>,
        out: Tensor<3>,
        x_t: Tensor<3>,
        t: Tensor<1, Int>,
    ) -> Tensor<3> {
        match gate {
            None => out,
            Some(gate) => {
                let g = in_dtype(gate.forward(self.timestep.forward(t)), out.dtype());
                out + g * x_t
            }
        }
    }
}

/// The cacheable-conditions attention mask for the sequence `[step | conditions | x_t]`:
/// true (masked) where a condition row would attend to the step column or an `x_t` column.
///
/// # Shapes
/// - output: `[n, n]` with `n = 1 + n_conditions + frames`
pub fn condition_mask(n_conditions: usize, frames: usize, device: &Device) -> Tensor<2, Bool> {
    let n = 1 + n_conditions + frames;
    let is_condition = |i: usize| (1..=n_conditions).contains(&i);
    let mask: Vec<bool> = (0..n * n)
        .map(|k| is_condition(k / n) && !is_condition(k % n))
        .collect();
    Tensor::<2, Bool>::from_data(TensorData::new(mask, [n, n]), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_printout_and_validate() {
        let c = TransformerConfig::default();
        assert_eq!(
            (c.d_model, c.n_heads, c.n_layers, c.d_ff),
            (512, 4, 4, 1024)
        );
        assert_eq!(c.dropout, 0.2);
        c.validate().unwrap();
        let bad = TransformerConfig { n_heads: 3, ..c };
        let err = bad.validate().unwrap_err().to_string();
        assert!(
            err.contains("transformer.n_heads") && err.contains("512"),
            "{err}"
        );
    }

    #[test]
    fn flops_match_the_issue_figure_for_the_paper_network() {
        // 201 tokens, batch 4, 8 steps: about 120 GFLOP per window (issue 5). The input
        // projections are not part of this count and add about 1%.
        let c = TransformerConfig::default();
        let window = 4.0 * 8.0 * c.flops_per_sample(201, 45, 395);
        assert!((115e9..125e9).contains(&window), "{window}");
    }

    #[test]
    fn forward_reads_out_only_the_noisy_frames() {
        let device = Device::flex();
        let config = TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        };
        let backbone = Backbone::new(&config, 5, 12, &device);
        let x_t = Tensor::<3>::zeros([3, 4, 5], &device);
        let t = Tensor::<1, Int>::zeros([3], &device);
        let conditions = vec![Tensor::<3>::zeros([3, 6, 16], &device)];
        assert_eq!(
            backbone
                .forward(x_t.clone(), t.clone(), conditions.clone(), 6, false, None)
                .dims(),
            [3, 4, 5]
        );
        assert_eq!(
            backbone.forward(x_t, t, conditions, 6, true, None).dims(),
            [3, 4, 5]
        );
    }

    #[test]
    fn the_mask_hides_step_and_noisy_columns_from_condition_rows_only() {
        let device = Device::flex();
        let mask: Vec<bool> = condition_mask(2, 1, &device)
            .into_data()
            .try_to_vec()
            .unwrap();
        // Rows and columns: step, c0, c1, x0.
        #[rustfmt::skip]
        let want = [
            false, false, false, false,
            true, false, false, true,
            true, false, false, true,
            false, false, false, false,
        ];
        assert_eq!(mask, want);
    }
}
