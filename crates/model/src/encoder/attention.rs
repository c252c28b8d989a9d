//! The attention half of the encoder layer, shared by every path ([`super`]): the query, key
//! and value projections split into heads, the attention core, the heads merged again and
//! the output projection.
//!
//! The core comes in the forms the paths need, all `softmax(q k^T / sqrt(d_k), mask) v`:
//! - [`attend_train`] (training): Burn's `MultiHeadAttention` step for step (matmul, scale,
//!   `mask_fill` with the layer's `min_float`, softmax or quiet softmax, the attention
//!   dropout), autodiff running through it; on Flex the scale, mask, softmax and dropout are
//!   one fused autodiff op ([`train_ops::softmax_dropout`]);
//! - [`attend`] (inference): dyad's kernels ([`fast_ops::attention`]: masked scores weigh
//!   exactly 0, `exp(-1e4)` in Burn's) or, for [`Kernels::Burn`], Burn's fused attention;
//!   no dropout (there is none at inference);
//! - [`attend_with_cache`] (the cached path): dyad's kernels over `[cached | own]` keys and
//!   values, scored against each part in place (the cache is never copied).
//!
//! With a layer's packed weights ([`PackedLayer`]) the projections are one bf16x3 matmul on
//! the fused `[d, 3d]` matrix and the output projection runs on its packed matrix; without,
//! Burn's linear layers.

use burn::nn::attention::MultiHeadAttention;
use burn::tensor::module::attention;
use burn::tensor::ops::AttentionModuleOptions;
use burn::tensor::{Bool, Tensor};

use super::Kernels;
use crate::fast_ops;
use crate::packed::PackedLayer;
use crate::train_ops;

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

    /// `[n_q, n_k]`.
    pub(crate) fn tensor(&self) -> &Tensor<2, Bool> {
        &self.tensor
    }

    /// `[n_q, n_k]`, row-major.
    pub(crate) fn values(&self) -> &[bool] {
        &self.values
    }
}

/// `[batch, n, d]` -> `[batch, heads, n, d / heads]` (Burn's head layout; a strided view).
pub(crate) fn split_heads(x: Tensor<3>, heads: usize) -> Tensor<4> {
    let [batch, n, d] = x.dims();
    x.reshape([batch, n, heads, d / heads]).swap_dims(1, 2)
}

/// `[batch, heads, n, d_k]` -> `[batch, n, heads * d_k]`: the heads side by side again.
fn merge_heads(x: Tensor<4>) -> Tensor<3> {
    let [batch, heads, n, d_k] = x.dims();
    x.swap_dims(1, 2).reshape([batch, n, heads * d_k])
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
            split_heads(train_ops::linear(&mha.query, x.clone()), heads),
            split_heads(train_ops::linear(&mha.key, x.clone()), heads),
            split_heads(train_ops::linear(&mha.value, x.clone()), heads),
        ),
    }
}

/// The merged heads through the attention output projection (on `packed`'s matrix when
/// given).
///
/// # Shapes
/// - context: `[batch, heads, n, d_k]`
/// - output: `[batch, n, d_model]`
fn output_projection(
    mha: &MultiHeadAttention,
    context: Tensor<4>,
    packed: Option<&PackedLayer>,
) -> Tensor<3> {
    let context = merge_heads(context);
    match packed {
        Some(p) => p.output.forward(context, false),
        None => train_ops::linear(&mha.output, context),
    }
}

/// The training core: Burn's `MultiHeadAttention` arithmetic, its scaled, masked softmax and
/// attention dropout as one autodiff op on Flex ([`train_ops::softmax_dropout`]; Burn's ops,
/// with the dropout on [`crate::dropout`]'s parallel mask, elsewhere), then `weights v` and
/// the output projection.
///
/// # Shapes
/// - query: `[batch, heads, n_q, d_k]`; keys, values: `[batch, heads, n_k, d_k]`
/// - mask: `[n_q, n_k]`, the same for every sample and head
/// - output: `[batch, n_q, d_model]`
pub(crate) fn attend_train(
    mha: &MultiHeadAttention,
    query: Tensor<4>,
    keys: Tensor<4>,
    values: Tensor<4>,
    mask: Option<&Mask>,
) -> Tensor<3> {
    let weights = train_ops::softmax_dropout(query.matmul(keys.transpose()), mha, mask);
    output_projection(mha, weights.matmul(values), None)
}

/// Multi-head attention of `query` rows over `keys`/`values` (projected, split into heads) at
/// inference, merged back and through the output projection. `mask` is `[n_q, n_k]`; `packed`
/// is the layer's packed weights (the output projection on them).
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
    assert!(
        !mha.quiet_softmax,
        "the inference encoder implements the plain softmax (Burn's default)"
    );
    let context = fast_ops::attention_with_cache(query, cached, keys, values);
    output_projection(mha, context, packed)
}
