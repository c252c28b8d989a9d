//! The encoder's full inference path ([`super`]; no autodiff device): the whole sequence
//! through every layer, on dyad's attention and GELU kernels ([`crate::fast_ops`],
//! [`Kernels::Dyad`]) in place of `MultiHeadAttention`'s chain of matmul, scale, mask fill,
//! softmax and matmul and of Flex's scalar `erf` GELU. (Training runs the same layer on Burn's
//! ops with its dropouts: [`super::train`].)
//!
//! In: tokens `[batch, n, d_model]` and optionally the condition mask `[n, n]`. Out: encoder
//! states `[batch, n, d_model]`, equal to [`Backbone::encode_burn`] up to float rounding (the
//! masked scores weigh exactly 0 here, `exp(-1e4)` there; `tests`). These kernels have no
//! attention dropout and no backward, which inference does not need.
//!
//! Each layer: `q, k, v`, the projections of all `batch * n` rows, split into heads as strided
//! views (no copy; [`attention::project`]), the attention core ([`attention::attend`]), then
//! the shared second half ([`layer::finish`]). On Flex, where the CPU has AMX, the linear
//! layers (`q, k, v` fused into one matmul, the output projection, both feed-forward matrices
//! with bias and GELU fused) run on the backbone's packed weights in bf16x3 ([`crate::packed`],
//! [`dyad_kernels::matmul_packed`]: about 16 mantissa bits) instead of Flex's f32 `gemm`;
//! elsewhere, and with `DYAD_MATMUL=f32`, on Flex's gemm. The batch is cut into one chunk per
//! rayon thread, each chunk's layers serially on its own core ([`crate::batch_split`]).
//! [`Kernels::Burn`] keeps the previous implementation (Burn's fused attention kernel, Burn's
//! GELU and Burn's linear layers) for the benchmark's before/after comparison in one process.

use burn::tensor::{Bool, Tensor};

use super::Kernels;
use super::attention::{self, Mask};
use super::layer::{self, FeedForward};
use crate::backbone::Backbone;
use crate::batch_split::{cat_batch, split_batch};

impl Backbone {
    /// The encoder over the tokens at inference (see the module docs), on dyad's kernels on
    /// Flex and Burn's elsewhere ([`Kernels::for_device`]).
    ///
    /// # Shapes
    /// - tokens: `[batch, n, d_model]`
    /// - mask: `[n, n]` (true = masked)
    /// - output: `[batch, n, d_model]`
    pub fn encode_inference(&self, tokens: Tensor<3>, mask: Option<Tensor<2, Bool>>) -> Tensor<3> {
        let kernels = Kernels::for_device(&tokens.device());
        self.encode_inference_with(tokens, mask, kernels)
    }

    /// [`Backbone::encode_inference`] on a chosen implementation of the attention core and
    /// the activation (the benchmark compares both in one process).
    ///
    /// # Shapes
    /// - tokens: `[batch, n, d_model]`
    /// - mask: `[n, n]` (true = masked)
    /// - output: `[batch, n, d_model]`
    pub fn encode_inference_with(
        &self,
        tokens: Tensor<3>,
        mask: Option<Tensor<2, Bool>>,
        kernels: Kernels,
    ) -> Tensor<3> {
        assert!(
            !self.encoder.norm_first,
            "the backbone builds a post-norm encoder (Backbone::new)"
        );
        let mask = mask.map(|m| Mask::new(m, kernels));
        let batch = tokens.dims()[0];
        let packed = self.packed_for(&tokens.device(), kernels);
        // One chunk of the batch per thread, each serially on its own core (crate::batch_split).
        let chunks = split_batch(&tokens.device(), batch, |start, len| {
            let mut x = tokens.clone().narrow(0, start, len);
            for (i, layer) in self.encoder.layers.iter().enumerate() {
                let p = packed.as_ref().map(|p| &p.layers[i]);
                let (query, keys, values) = attention::project(&layer.mha, &x, p);
                let attention =
                    attention::attend(&layer.mha, query, keys, values, mask.as_ref(), kernels, p);
                let ff = FeedForward::inference(&layer.pwff, kernels, p);
                x = layer::finish(layer, x, attention, ff);
            }
            x
        });
        cat_batch(chunks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::{TransformerConfig, condition_mask};
    use crate::noise;
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn inference_encoder_equals_burns_encoder_with_and_without_the_mask() {
        let device = Device::flex();
        device.seed(3);
        let config = TransformerConfig {
            d_model: 32,
            n_heads: 4,
            n_layers: 2,
            d_ff: 48,
            dropout: 0.2,
        };
        let backbone = Backbone::new(&config, 7, 20, &device);
        let tokens = noise::gaussian(&mut ChaCha8Rng::seed_from_u64(2), [3, 15, 32], &device);
        for mask in [None, Some(condition_mask(9, 5, &device))] {
            let want: Vec<f32> = backbone
                .encode_burn(tokens.clone(), mask.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            for kernels in [Kernels::Dyad, Kernels::Burn] {
                let got: Vec<f32> = backbone
                    .encode_inference_with(tokens.clone(), mask.clone(), kernels)
                    .into_data()
                    .try_to_vec()
                    .unwrap();
                let diff = want.iter().zip(&got).map(|(a, b)| (a - b).abs());
                let diff = diff.fold(0.0f32, f32::max);
                assert!(
                    diff <= 1e-5 * scale,
                    "mask {}, {kernels:?}: {diff}",
                    mask.is_some()
                );
            }
        }
    }
}
