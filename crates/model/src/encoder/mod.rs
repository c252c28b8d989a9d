//! The backbone's transformer encoder: one layer, defined once, and the paths that run it.
//!
//! **The layer** is Burn's post-norm `TransformerEncoderLayer`; its parameters are Burn's
//! modules inside [`Backbone::encoder`] (a `TransformerEncoder`, so every checkpoint and
//! bundle loads into every path unchanged). Per layer, on `x` `[batch, n, d_model]`:
//!
//! ```text
//! q, k, v = x W_q, x W_k, x W_v, split into heads        (attention::project)
//! a       = softmax(q k^T / sqrt(d_k), mask) v            (the attention core, per path)
//! x       = norm_1(x + dropout(merge_heads(a) W_o))       (attention::attend, layer::finish)
//! x       = norm_2(x + dropout(W_2 dropout(gelu(x W_1 + b_1)) + b_2))   (layer::finish)
//! ```
//!
//! **The pieces every path shares**: [`attention`] (the projections, the head split and
//! merge, the output projection, the attention cores, the condition mask in both forms) and
//! [`layer`] (the second half of a layer: residuals, norms, dropouts and the feed-forward on
//! Burn's ops, dyad's GELU kernel or the packed bf16x3 matrices).
//!
//! **The paths**, side by side, each in its own file, all on those pieces:
//! - [`train`] ([`Backbone::encode_train`]): on an autodiff device; Burn's ops throughout,
//!   so autodiff runs through them, with the four dropouts of a layer on the parallel masks of
//!   [`crate::dropout`];
//! - [`inference`] ([`Backbone::encode_inference`]): the whole sequence without autodiff, on
//!   dyad's attention and GELU kernels ([`crate::fast_ops`]) and, on Flex where the CPU has AMX,
//!   the packed bf16x3 matmuls ([`crate::packed`]); [`Kernels::Burn`] swaps in Burn's fused
//!   attention, GELU and linear layers (the benchmark's baseline, and what GPU backends run:
//!   [`Kernels::for_device`]);
//! - [`cached`] ([`Backbone::cache_conditions`], [`Backbone::forward_cached`]): with
//!   cacheable conditions, the condition tokens once per window and then only the step and
//!   `x_t` rows per diffusion step, attending to the cached keys and values;
//! - Burn's own `TransformerEncoder::forward` ([`Backbone::encode_burn`], below): the
//!   reference every path is tested against, and what the sequence-level baselines
//!   ([`crate::sequence`]) train on (their runs keep Burn's dropout draws).
//!
//! [`Backbone::encode`] picks the path: [`train`] on an autodiff device, [`inference`]
//! otherwise. The exactness tests stay with the paths: the training encoder equals Burn's
//! without dropout in values and gradients (`train`), the inference encoder equals Burn's with
//! and without the mask (`inference`), the cached forward equals the masked full forward
//! (`cached`; within 1e-5 of the output's scale on f32 matmuls, 1e-4 on bf16x3), and the
//! packed linears equal Burn's (`crate::packed`).

pub mod attention;
pub mod cached;
pub mod inference;
pub mod layer;
pub mod train;

pub use cached::ConditionCache;

use burn::nn::transformer::TransformerEncoderInput;
use burn::tensor::{Bool, Device, Tensor};

use crate::backbone::Backbone;

/// Which implementation runs the attention core, the feed-forward activation and the linear
/// layers of the inference paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernels {
    /// Burn's fused attention kernel (`burn::tensor::module::attention`), Burn's GELU and
    /// Burn's linear layers: the implementation before dyad's kernels, the benchmark's
    /// baseline, and what runs on GPU backends.
    Burn,
    /// dyad's kernels ([`crate::fast_ops`]) and the packed matmuls: the default of every
    /// inference path on Flex.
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

impl Backbone {
    /// Burn's `TransformerEncoder` over the tokens (the reference the training and inference
    /// encoders are tested against); `mask` from [`crate::backbone::condition_mask`].
    ///
    /// # Shapes
    /// - tokens: `[batch, n, d_model]`
    /// - mask: `[n, n]`
    /// - output: `[batch, n, d_model]`
    pub fn encode_burn(&self, tokens: Tensor<3>, mask: Option<Tensor<2, Bool>>) -> Tensor<3> {
        let [batch, n, _] = tokens.dims();
        let mut input = TransformerEncoderInput::new(tokens);
        if let Some(mask) = mask {
            input = input.mask_attn(mask.unsqueeze_dim::<3>(0).expand([batch, n, n]));
        }
        self.encoder.forward(input)
    }
}
