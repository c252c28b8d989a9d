//! The backbone's encoder at inference (no autodiff device): Burn's post-norm
//! `TransformerEncoderLayer` arithmetic written out on the same parameters, with Burn's fused
//! attention kernel (`burn::tensor::module::attention`: on Flex one pass of scores, softmax and
//! weighted sum per head, no materialised score tensor between ops) in place of
//! `MultiHeadAttention`'s chain of matmul, scale, mask fill, softmax and matmul.
//!
//! In: tokens `[batch, n, d_model]` and optionally the condition mask `[n, n]`. Out: encoder
//! states `[batch, n, d_model]`, equal to [`Backbone::encode_burn`] up to float rounding (the
//! masked scores are -inf here, -1e4 there; both weigh 0 after the softmax). Training keeps
//! Burn's encoder: the fused kernel has no attention dropout and no backward.
//!
//! Each layer: `a = attention(q, k, v)` with `q, k, v` the query/key/value projections split
//! into heads, then `x = norm_1(x + dropout(output(a)))`, `x = norm_2(x + dropout(pwff(x)))`.
//! The cached path ([`crate::cached`]) runs the same layer with cached condition keys/values.

use burn::nn::attention::MultiHeadAttention;
use burn::nn::transformer::TransformerEncoderLayer;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Tensor};

use crate::backbone::Backbone;

/// `[batch, n, d]` -> `[batch, heads, n, d / heads]` (Burn's head layout).
pub(crate) fn split_heads(x: Tensor<3>, heads: usize) -> Tensor<4> {
    let [batch, n, d] = x.dims();
    x.reshape([batch, n, heads, d / heads]).swap_dims(1, 2)
}

/// Query, key and value projections of `x`, split into heads: each `[batch, heads, n, d_k]`.
pub(crate) fn project(
    mha: &MultiHeadAttention,
    x: &Tensor<3>,
) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
    let heads = mha.n_heads;
    (
        split_heads(mha.query.forward(x.clone()), heads),
        split_heads(mha.key.forward(x.clone()), heads),
        split_heads(mha.value.forward(x.clone()), heads),
    )
}

/// Multi-head attention of `query` rows over `keys`/`values` (projected, split into heads),
/// merged back and through the output projection. `mask` (true = masked) is `[n_q, n_k]`.
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - output: `[batch, n_q, d_model]`
pub(crate) fn attend(
    mha: &MultiHeadAttention,
    query: Tensor<4>,
    keys: Tensor<4>,
    values: Tensor<4>,
    mask: Option<Tensor<2, Bool>>,
) -> Tensor<3> {
    let [batch, heads, n, d_k] = query.dims();
    // The default scale is Burn's MultiHeadAttention's 1 / sqrt(d_k).
    let mask = mask.map(|m| m.unsqueeze_dims::<4>(&[0, 1]));
    let context = attention(
        query,
        keys,
        values,
        mask,
        None,
        AttentionModuleOptions::default(),
    );
    let context = context.swap_dims(1, 2).reshape([batch, n, heads * d_k]);
    mha.output.forward(context)
}

/// The rest of a post-norm layer after attention: residual, norm, feed-forward, residual, norm.
///
/// # Shapes
/// - x, attention: `[batch, n, d_model]`
/// - output: `[batch, n, d_model]`
pub(crate) fn finish(
    layer: &TransformerEncoderLayer,
    x: Tensor<3>,
    attention: Tensor<3>,
) -> Tensor<3> {
    let x = layer.norm_1.forward(x + layer.dropout.forward(attention));
    let ff = layer.dropout.forward(layer.pwff.forward(x.clone()));
    layer.norm_2.forward(x + ff)
}

impl Backbone {
    /// The encoder over the tokens at inference (see the module docs).
    ///
    /// # Shapes
    /// - tokens: `[batch, n, d_model]`
    /// - mask: `[n, n]` (true = masked)
    /// - output: `[batch, n, d_model]`
    pub fn encode_inference(&self, tokens: Tensor<3>, mask: Option<Tensor<2, Bool>>) -> Tensor<3> {
        assert!(
            !self.encoder.norm_first,
            "the backbone builds a post-norm encoder (Backbone::new)"
        );
        let mut x = tokens;
        for layer in &self.encoder.layers {
            let (query, keys, values) = project(&layer.mha, &x);
            let attention = attend(&layer.mha, query, keys, values, mask.clone());
            x = finish(layer, x, attention);
        }
        x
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
            let got: Vec<f32> = backbone
                .encode_inference(tokens.clone(), mask.clone())
                .into_data()
                .try_to_vec()
                .unwrap();
            let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            let diff = want.iter().zip(&got).map(|(a, b)| (a - b).abs());
            let diff = diff.fold(0.0f32, f32::max);
            assert!(diff <= 1e-5 * scale, "mask {}: {diff}", mask.is_some());
        }
    }
}
