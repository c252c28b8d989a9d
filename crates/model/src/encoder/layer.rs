//! The second half of the encoder layer, shared by every path ([`super`]): after attention,
//! `x = norm_1(x + dropout(attention))`, then `x = norm_2(x + dropout(ff(x)))` with the
//! feed-forward `ff(x) = W_2 dropout(act(W_1 x + b_1)) + b_2`.
//!
//! The dropouts are [`crate::dropout`]'s (Burn's semantics: active only on an autodiff device
//! while the layer trains, so at inference they return their input, as Burn's do). The
//! feed-forward runs as [`FeedForward`] says: on Burn's ops (training, and the benchmark's
//! baseline), with the GELU on dyad's kernel, or on the layer's packed bf16x3 matrices with
//! the bias and GELU fused into the matmul; in training ([`FeedForward::Train`]) the GELU
//! with its dropout and each residual's dropout, sum and norm are fused autodiff ops
//! ([`crate::train_ops`]).

use burn::nn::activation::Activation;
use burn::nn::transformer::{PositionWiseFeedForward, TransformerEncoderLayer};
use burn::tensor::Tensor;

use super::Kernels;
use crate::dropout::dropout;
use crate::fast_ops;
use crate::packed::PackedLayer;
use crate::train_ops;

/// The epsilon of the encoder's LayerNorms: Burn's `TransformerEncoderConfig` default, which
/// [`crate::backbone::Backbone::new`] keeps (Burn's `LayerNorm` does not expose its own; the
/// fused norms of training need it, and a test pins that the backbone's norms use it).
pub(crate) const LAYER_NORM_EPS: f64 = 1e-5;

/// How the feed-forward's matmuls and activation run.
#[derive(Debug, Clone, Copy)]
pub(crate) enum FeedForward<'a> {
    /// Burn's linear layers and activation (autodiff runs through them).
    Burn,
    /// Training: on Flex under autodiff the linear layers, the GELU with its dropout and
    /// each residual's dropout, sum and norm as the fused autodiff ops of [`train_ops`]
    /// (elsewhere, and for another activation, [`FeedForward::Burn`]'s ops).
    Train,
    /// Burn's linear layers, the GELU (with the first bias) on dyad's kernel.
    DyadGelu,
    /// The layer's packed matrices, the bias and GELU applied as the products are copied out.
    Packed(&'a PackedLayer),
}

impl<'a> FeedForward<'a> {
    /// What the inference paths run for `kernels` and the layer's packed weights: dyad's
    /// kernels only for the GELU (other activations on Burn's ops).
    pub(crate) fn inference(
        pwff: &PositionWiseFeedForward,
        kernels: Kernels,
        packed: Option<&'a PackedLayer>,
    ) -> Self {
        match (&pwff.activation, kernels, packed) {
            (Activation::Gelu(_), Kernels::Dyad, Some(p)) => Self::Packed(p),
            (Activation::Gelu(_), Kernels::Dyad, None) => Self::DyadGelu,
            _ => Self::Burn,
        }
    }
}

/// The feed-forward `W_2 dropout(act(W_1 x + b_1)) + b_2`.
///
/// # Shapes
/// - x: `[batch, n, d_model]`
/// - output: `[batch, n, d_model]`
fn feed_forward(pwff: &PositionWiseFeedForward, x: Tensor<3>, how: FeedForward) -> Tensor<3> {
    match how {
        FeedForward::Burn => {
            let inner = pwff.activation.forward(pwff.linear_inner.forward(x));
            pwff.linear_outer.forward(dropout(&pwff.dropout, inner))
        }
        FeedForward::Train => {
            let inner = train_ops::linear(&pwff.linear_inner, x);
            let inner = train_ops::gelu_dropout(inner, &pwff.activation, &pwff.dropout);
            train_ops::linear(&pwff.linear_outer, inner)
        }
        FeedForward::DyadGelu => {
            let inner = fast_ops::linear_gelu(&pwff.linear_inner, x);
            pwff.linear_outer.forward(dropout(&pwff.dropout, inner))
        }
        FeedForward::Packed(p) => p.outer.forward(p.inner.forward(x, true), false),
    }
}

/// The rest of a post-norm layer after attention: residual, norm, feed-forward, residual,
/// norm.
///
/// # Shapes
/// - x, attention: `[batch, n, d_model]`
/// - output: `[batch, n, d_model]`
pub(crate) fn finish(
    layer: &TransformerEncoderLayer,
    x: Tensor<3>,
    attention: Tensor<3>,
    how: FeedForward,
) -> Tensor<3> {
    if let FeedForward::Train = how {
        let norm =
            |x, s, norm| train_ops::residual_norm(x, s, &layer.dropout, norm, LAYER_NORM_EPS);
        let x = norm(x, attention, &layer.norm_1);
        let ff = feed_forward(&layer.pwff, x.clone(), how);
        return norm(x, ff, &layer.norm_2);
    }
    let x = layer.norm_1.forward(x + dropout(&layer.dropout, attention));
    let ff = feed_forward(&layer.pwff, x.clone(), how);
    layer.norm_2.forward(x + dropout(&layer.dropout, ff))
}
