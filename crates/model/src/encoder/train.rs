//! The encoder's training path ([`super`]): the layer's arithmetic as Burn's, so autodiff runs
//! through it, with its four dropouts (attention weights, attention output, feed-forward
//! inner activation, feed-forward output) on [`crate::dropout`]'s parallel mask instead of
//! Burn's sequential draw (issue 11: about 17 % of a paper-size training step), and on Flex
//! the element-wise and row-wise parts as fused autodiff ops ([`crate::train_ops`], issue 25):
//! the scaled, masked softmax with its dropout, the GELU with its dropout, and each
//! residual's dropout, sum and LayerNorm, one pass each way instead of Burn's decompositions.
//!
//! In: tokens `[batch, n, d_model]`, optionally the condition mask `[n, n]`. Out: encoder
//! states `[batch, n, d_model]`. Each layer is Burn's step for step: the shared projections
//! ([`attention::project`]), the training attention core ([`attention::attend_train`]: scores
//! `q k^T / sqrt(d_k)`, masked scores filled with `min_float`, softmax or quiet softmax,
//! dropout, `weights v`, heads merged, output projection), then the shared second half
//! ([`layer::finish`] with [`FeedForward::Train`]). With every dropout off it equals
//! [`Backbone::encode_burn`] to float rounding, values and gradients (`tests`); with dropout on
//! only the random masks differ.

use burn::tensor::{Bool, Device, Tensor};

use super::layer::{self, FeedForward};
use super::{Kernels, attention};
use crate::backbone::Backbone;

impl Backbone {
    /// The encoder over the tokens in training (see the module docs); `mask` from
    /// [`crate::backbone::condition_mask`].
    ///
    /// # Shapes
    /// - tokens: `[batch, n, d_model]`
    /// - mask: `[n, n]` (true = masked)
    /// - output: `[batch, n, d_model]`
    pub fn encode_train(&self, tokens: Tensor<3>, mask: Option<Tensor<2, Bool>>) -> Tensor<3> {
        assert!(
            !self.encoder.norm_first,
            "the backbone builds a post-norm encoder (Backbone::new)"
        );
        // The fused softmax of Flex reads the mask's values; other backends its tensor.
        let kernels = if tokens.device().without_autodiff() == Device::flex() {
            Kernels::Dyad
        } else {
            Kernels::Burn
        };
        let mask = mask.map(|m| attention::Mask::new(m, kernels));
        let mut x = tokens;
        for layer in &self.encoder.layers {
            let (query, keys, values) = attention::project(&layer.mha, &x, None);
            let attention = attention::attend_train(&layer.mha, query, keys, values, mask.as_ref());
            x = layer::finish(layer, x, attention, FeedForward::Train);
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::{TransformerConfig, condition_mask};
    use crate::noise;
    use crate::train_ops::test_util::{self, values};
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Within 1e-5 of `want`'s largest magnitude ([`test_util::assert_close`]).
    fn assert_close(want: &[f32], got: &[f32], what: &str) {
        test_util::assert_close(want, got, 1e-5, what);
    }

    fn config(dropout: f64) -> TransformerConfig {
        TransformerConfig {
            d_model: 32,
            n_heads: 4,
            n_layers: 2,
            d_ff: 48,
            dropout,
        }
    }

    #[test]
    fn without_dropout_it_is_burns_encoder_in_values_and_gradients() {
        let device = Device::flex().autodiff();
        device.seed(4);
        let backbone = Backbone::new(&config(0.0), 7, 20, &device);
        let tokens = noise::gaussian(&mut ChaCha8Rng::seed_from_u64(1), [3, 15, 32], &device);
        for mask in [None, Some(condition_mask(9, 5, &device))] {
            let what = if mask.is_some() { "masked" } else { "unmasked" };
            let run = |ours: bool| {
                let x = tokens.clone().require_grad();
                let y = if ours {
                    backbone.encode_train(x.clone(), mask.clone())
                } else {
                    backbone.encode_burn(x.clone(), mask.clone())
                };
                // A non-uniform readout, so every output element has its own gradient.
                let weights =
                    noise::gaussian(&mut ChaCha8Rng::seed_from_u64(2), [3, 15, 32], &device);
                let grads = (y.clone() * weights).sum().backward();
                let (first, last) = (&backbone.encoder.layers[0], &backbone.encoder.layers[1]);
                let beta = |n: &burn::nn::LayerNorm| n.beta.as_ref().unwrap().val();
                // Every fused op's parameters and inputs: the norms' gamma and beta, the
                // linear layers around the GELU and the projections before the softmax.
                let weights = [
                    first.mha.query.weight.val(),
                    last.mha.key.weight.val(),
                    first.pwff.linear_inner.weight.val(),
                    last.pwff.linear_outer.weight.val(),
                ];
                let vectors = [
                    first.norm_1.gamma.val(),
                    last.norm_2.gamma.val(),
                    beta(&first.norm_2),
                    beta(&last.norm_1),
                ];
                let mut out = vec![values(y), values(x.grad(&grads).unwrap())];
                out.extend(weights.iter().map(|p| values(p.grad(&grads).unwrap())));
                out.extend(vectors.iter().map(|p| values(p.grad(&grads).unwrap())));
                out
            };
            let (burn, ours) = (run(false), run(true));
            let names = [
                "output",
                "input gradient",
                "query weight gradient",
                "key weight gradient",
                "inner weight gradient",
                "outer weight gradient",
                "norm_1 gamma gradient",
                "norm_2 gamma gradient",
                "norm_2 beta gradient",
                "norm_1 beta gradient",
            ];
            assert_eq!(burn.len(), names.len());
            for ((want, got), name) in burn.iter().zip(&ours).zip(names) {
                assert_close(want, got, &format!("{what} {name}"));
            }
        }
    }

    #[test]
    fn the_backbone_norms_use_the_fused_norms_epsilon() {
        // Rows of variance about 1e-6, where the epsilon (1e-5) moves the output by about 5 %.
        let device = Device::flex().autodiff();
        let backbone = Backbone::new(&config(0.0), 7, 20, &device);
        let x = noise::gaussian(&mut ChaCha8Rng::seed_from_u64(6), [2, 5, 32], &device) * 1e-3;
        let zeros = Tensor::zeros([2, 5, 32], &device);
        let layer = &backbone.encoder.layers[1];
        let fused = |eps: f64| {
            values(crate::train_ops::residual_norm(
                x.clone().require_grad(),
                zeros.clone(),
                &layer.dropout,
                &layer.norm_2,
                eps,
            ))
        };
        let want = values(layer.norm_2.forward(x.clone()));
        assert_close(&want, &fused(super::layer::LAYER_NORM_EPS), "the epsilon");
        let other = fused(2.0 * super::layer::LAYER_NORM_EPS);
        let diff = want
            .iter()
            .zip(&other)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(diff > 1e-2, "another epsilon shows: {diff}");
    }

    #[test]
    fn with_dropout_it_draws_masks_in_training_only() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let backbone = Backbone::new(&config(0.3), 7, 20, &device);
        let tokens = noise::gaussian(&mut ChaCha8Rng::seed_from_u64(3), [4, 15, 32], &device);
        let (a, b) = (
            values(backbone.encode_train(tokens.clone(), None)),
            values(backbone.encode_train(tokens.clone(), None)),
        );
        assert_ne!(a, b, "every forward draws new masks");
        let frozen = burn::module::Module::freeze(backbone.clone());
        assert_close(
            &values(frozen.encode_burn(tokens.clone(), None)),
            &values(frozen.encode_train(tokens, None)),
            "frozen",
        );
        // Off in inference: the same layers on the non-autodiff device equal Burn's encoder.
        let plain = Device::flex();
        let frozen = Backbone::new(&config(0.3), 7, 20, &plain);
        let x = noise::gaussian(&mut ChaCha8Rng::seed_from_u64(3), [4, 15, 32], &plain);
        assert_close(
            &values(frozen.encode_burn(x.clone(), None)),
            &values(frozen.encode_train(x, None)),
            "inference",
        );
    }
}
