//! The backbone's encoder at inference (no autodiff device): Burn's post-norm
//! `TransformerEncoderLayer` arithmetic written out on the same parameters, with the attention
//! core and the feed-forward's GELU on dyad's vectorised kernels ([`crate::fast_ops`],
//! [`Kernels::Dyad`]) in place of `MultiHeadAttention`'s chain of matmul, scale, mask fill,
//! softmax and matmul and of Flex's scalar `erf` GELU.
//!
//! In: tokens `[batch, n, d_model]` and optionally the condition mask `[n, n]`. Out: encoder
//! states `[batch, n, d_model]`, equal to [`Backbone::encode_burn`] up to float rounding (the
//! masked scores weigh exactly 0 here, `exp(-1e4)` there). Training keeps Burn's encoder:
//! these kernels have no attention dropout and no backward.
//!
//! Each layer: `a = attention(q, k, v)` with `q, k, v` the query/key/value projections of all
//! `batch * n` rows (one matmul each) split into heads as strided views (no copy), then
//! `x = norm_1(x + dropout(output(a)))`, `x = norm_2(x + dropout(W2 gelu(W1 x + b1) + b2))`.
//! On Flex, where the CPU has AMX, the linear layers (`q, k, v` fused into one matmul, the
//! output projection, both feed-forward matrices with bias and GELU fused) run on the
//! backbone's packed weights in bf16x3 ([`crate::packed`], [`dyad_kernels::matmul_packed`]:
//! about 16 mantissa bits) instead of Flex's f32 `gemm`; elsewhere, and with
//! `DYAD_MATMUL=f32`, on Flex's gemm. The cached path ([`crate::cached`]) runs the same layer
//! with cached condition keys/values.
//! [`Kernels::Burn`] keeps the previous implementation (Burn's fused attention kernel, Burn's
//! GELU and Burn's linear layers) for the benchmark's before/after comparison in one process.

use burn::nn::activation::Activation;
use burn::nn::attention::MultiHeadAttention;
use burn::nn::transformer::TransformerEncoderLayer;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Device, Tensor};

use crate::backbone::Backbone;
use crate::batch_split::{cat_batch, split_batch};
use crate::fast_ops;
use crate::packed::PackedLayer;

/// Which implementation runs the attention core and the feed-forward activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernels {
    /// Burn's fused attention kernel (`burn::tensor::module::attention`), Burn's GELU and
    /// Burn's linear layers: the implementation before dyad's kernels, the benchmark's
    /// baseline, and what runs on GPU backends.
    Burn,
    /// dyad's kernels ([`crate::fast_ops`]): the default of every inference path on Flex.
    Dyad,
}

impl Kernels {
    /// The kernels of the inference paths on `device`: dyad's on Flex, Burn's on every other
    /// backend (dyad's kernels run on the CPU over the tensor's host buffer: on a GPU each op
    /// would be a round trip through host memory).
    pub fn for_device(device: &Device) -> Self {
        if *device == Device::flex() {
            Kernels::Dyad
        } else {
            Kernels::Burn
        }
    }
}

/// The condition mask in the two forms the kernels read (true = masked).
#[derive(Debug, Clone)]
pub(crate) struct Mask {
    /// `[n_q, n_k]`, for Burn's attention kernel.
    tensor: Tensor<2, Bool>,
    /// The same, row-major, for dyad's softmax (read from the device only for
    /// [`Kernels::Dyad`]; empty for Burn's).
    values: Vec<bool>,
}

impl Mask {
    pub(crate) fn new(tensor: Tensor<2, Bool>, kernels: Kernels) -> Self {
        let values = match kernels {
            Kernels::Dyad => fast_ops::mask_values(&tensor),
            Kernels::Burn => Vec::new(),
        };
        Self { tensor, values }
    }
}

/// `[batch, n, d]` -> `[batch, heads, n, d / heads]` (Burn's head layout; a strided view).
pub(crate) fn split_heads(x: Tensor<3>, heads: usize) -> Tensor<4> {
    let [batch, n, d] = x.dims();
    x.reshape([batch, n, heads, d / heads]).swap_dims(1, 2)
}

/// Query, key and value projections of `x`, split into heads: each `[batch, heads, n, d_k]`.
/// With `packed`, one matmul on the fused `[d, 3d]` matrix.
pub(crate) fn project(
    mha: &MultiHeadAttention,
    x: &Tensor<3>,
    packed: Option<&PackedLayer>,
) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
    let heads = mha.n_heads;
    match packed {
        Some(p) => {
            let mut qkv = p
                .qkv
                .forward_parts::<3>(x.clone(), false)
                .into_iter()
                .map(|part| split_heads(part, heads));
            let mut next = || qkv.next().expect("three parts");
            (next(), next(), next())
        }
        None => (
            split_heads(mha.query.forward(x.clone()), heads),
            split_heads(mha.key.forward(x.clone()), heads),
            split_heads(mha.value.forward(x.clone()), heads),
        ),
    }
}

/// The attention output projection of the merged heads `[batch, n, d_model]`.
fn output_projection(
    mha: &MultiHeadAttention,
    context: Tensor<3>,
    packed: Option<&PackedLayer>,
) -> Tensor<3> {
    match packed {
        Some(p) => p.output.forward(context, false),
        None => mha.output.forward(context),
    }
}

/// Multi-head attention of `query` rows over `keys`/`values` (projected, split into heads),
/// merged back and through the output projection. `mask` is `[n_q, n_k]`; `packed` is the
/// layer's packed weights (the output projection on them).
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - output: `[batch, n_q, d_model]`
pub(crate) fn attend(
    mha: &MultiHeadAttention,
    query: Tensor<4>,
    keys: Tensor<4>,
    values: Tensor<4>,
    mask: Option<&Mask>,
    kernels: Kernels,
    packed: Option<&PackedLayer>,
) -> Tensor<3> {
    let [batch, heads, n, d_k] = query.dims();
    assert!(
        !mha.quiet_softmax,
        "the inference encoder implements the plain softmax (Burn's default)"
    );
    let context = match kernels {
        Kernels::Dyad => {
            fast_ops::attention(query, keys, values, mask.map(|m| m.values.as_slice()))
        }
        // The default scale is Burn's MultiHeadAttention's 1 / sqrt(d_k).
        Kernels::Burn => attention(
            query,
            keys,
            values,
            mask.map(|m| m.tensor.clone().unsqueeze_dims::<4>(&[0, 1])),
            None,
            AttentionModuleOptions::default(),
        ),
    };
    let context = context.swap_dims(1, 2).reshape([batch, n, heads * d_k]);
    output_projection(mha, context, packed)
}

/// [`attend`] of the step rows over `[cached | own]` keys and values without concatenating
/// them (dyad's kernels; [`fast_ops::attention_with_cache`]).
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - cached keys, values: `[batch, heads, n_c, d_k]`
/// - output: `[batch, n_q, d_model]`
pub(crate) fn attend_with_cache(
    mha: &MultiHeadAttention,
    query: Tensor<4>,
    cached: (&Tensor<4>, &Tensor<4>),
    keys: Tensor<4>,
    values: Tensor<4>,
    packed: Option<&PackedLayer>,
) -> Tensor<3> {
    let [batch, heads, n, d_k] = query.dims();
    assert!(
        !mha.quiet_softmax,
        "the inference encoder implements the plain softmax (Burn's default)"
    );
    let context = fast_ops::attention_with_cache(query, cached, keys, values);
    let context = context.swap_dims(1, 2).reshape([batch, n, heads * d_k]);
    output_projection(mha, context, packed)
}

/// The rest of a post-norm layer after attention: residual, norm, feed-forward, residual, norm
/// (the feed-forward on `packed`'s matrices when given).
///
/// # Shapes
/// - x, attention: `[batch, n, d_model]`
/// - output: `[batch, n, d_model]`
pub(crate) fn finish(
    layer: &TransformerEncoderLayer,
    x: Tensor<3>,
    attention: Tensor<3>,
    kernels: Kernels,
    packed: Option<&PackedLayer>,
) -> Tensor<3> {
    let x = layer.norm_1.forward(x + layer.dropout.forward(attention));
    let pwff = &layer.pwff;
    let ff = match (&pwff.activation, kernels, packed) {
        (Activation::Gelu(_), Kernels::Dyad, Some(p)) => {
            p.outer.forward(p.inner.forward(x.clone(), true), false)
        }
        (Activation::Gelu(_), Kernels::Dyad, None) => {
            let inner = pwff
                .dropout
                .forward(fast_ops::linear_gelu(&pwff.linear_inner, x.clone()));
            pwff.linear_outer.forward(inner)
        }
        _ => pwff.forward(x.clone()),
    };
    layer.norm_2.forward(x + layer.dropout.forward(ff))
}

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
                let (query, keys, values) = project(&layer.mha, &x, p);
                let attention = attend(&layer.mha, query, keys, values, mask.as_ref(), kernels, p);
                x = finish(layer, x, attention, kernels, p);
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
