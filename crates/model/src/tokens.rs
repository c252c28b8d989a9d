//! Condition tokenizers: one per condition group, and the diffusion-step token.
//!
//! In: a group's per-frame features `[batch, frames, d_input]` (or step indices `[batch]`).
//! Out: tokens `[batch, frames, d_model]` = own Linear projection + the group's learned
//! embedding (CAMDM's separate condition tokens, Chen et al. 2024, "Taming Diffusion
//! Probabilistic Models for Character Control", sec. 4). Frame-time positions are added by the
//! caller, which knows where each group sits in time. A [`NullableTokenGroup`] can replace its
//! projection per sample by a learned null token (classifier-free guidance, Ho & Salimans 2022).
//!
//! The float type the models compute in is their parameters' ([`in_dtype`]): f32, or bf16/f16
//! in the compute copy of a mixed-precision training step (`dyad_train::precision`). Inputs
//! are cast to it where they enter (the group projections), as are the constants made on the
//! way (step sinusoids, frame positions, masks); the backbone casts its prediction back to
//! the input's type. The projections run as [`train_ops::linear`] (in training on Flex one
//! fused autodiff op; elsewhere Burn's linear).

use burn::module::{Initializer, Module, Param};
use burn::nn::{Embedding, EmbeddingConfig, Linear, LinearConfig};
use burn::tensor::activation::silu;
use burn::tensor::{DType, Device, FloatDType, Int, Tensor};

use crate::sinusoid::sinusoid;
use crate::train_ops;

/// Initialisation of learned embeddings and null tokens: N(0, 0.02), as BERT/GPT-2 embeddings.
const EMBEDDING_INIT: Initializer = Initializer::Normal {
    mean: 0.0,
    std: 0.02,
};

/// One condition group: its own projection plus its learned group embedding.
#[derive(Module, Debug)]
pub struct TokenGroup {
    /// Per-frame projection `d_input -> d_model` (without the token column, if any).
    pub projection: Linear,
    /// The group embedding `[d_model]`, added to every token of the group.
    pub embedding: Param<Tensor<1>>,
    /// For speech groups: the last input column is a semantic token index (SPEC 3.2), looked
    /// up in this table of `vocab + 1` rows (row 0: no token, for negative indices) instead of
    /// being fed to the projection as a number — an index has no meaningful magnitude.
    pub tokens: Option<Embedding>,
}

impl TokenGroup {
    /// A group for `d_input` features per frame.
    pub fn new(d_input: usize, d_model: usize, device: &Device) -> Self {
        Self {
            projection: LinearConfig::new(d_input, d_model).init(device),
            embedding: EMBEDDING_INIT.init([d_model], device),
            tokens: None,
        }
    }

    /// A group whose last of `d_input` columns is a token index in `0..vocab`.
    pub fn with_tokens(d_input: usize, vocab: usize, d_model: usize, device: &Device) -> Self {
        Self {
            projection: LinearConfig::new(d_input - 1, d_model).init(device),
            embedding: EMBEDDING_INIT.init([d_model], device),
            tokens: Some(
                EmbeddingConfig::new(vocab + 1, d_model)
                    .with_initializer(EMBEDDING_INIT)
                    .init(device),
            ),
        }
    }

    /// Projects the group's features without the group embedding (in the projection's float
    /// type, [`in_dtype`]).
    pub(crate) fn project(&self, x: Tensor<3>) -> Tensor<3> {
        let dtype = self.projection.weight.val().dtype();
        match &self.tokens {
            None => train_ops::linear(&self.projection, in_dtype(x, dtype)),
            Some(table) => {
                let columns = x.dims()[2];
                let rows = table.weight.shape().dims::<2>()[0];
                let continuous = in_dtype(x.clone().narrow(2, 0, columns - 1), dtype);
                // The index is read from the input as given (f32): bf16 holds integers
                // exactly only up to 256.
                // Token t -> row t + 1; negative (missing) -> row 0; too large -> last row.
                let index = x
                    .narrow(2, columns - 1, 1)
                    .squeeze_dim::<2>(2)
                    .add_scalar(1.0)
                    .clamp(0.0, (rows - 1) as f32)
                    .int();
                train_ops::linear(&self.projection, continuous) + table.forward(index)
            }
        }
    }

    /// `[1, 1, d_model]` view of the group embedding, for broadcasting.
    pub(crate) fn embedding(&self) -> Tensor<3> {
        self.embedding.val().unsqueeze_dims(&[0, 1])
    }

    /// Tokenizes the group.
    ///
    /// # Shapes
    /// - x: `[batch, frames, d_input]`
    /// - output: `[batch, frames, d_model]`
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.project(x) + self.embedding()
    }
}

/// A condition group that can be replaced by a learned null token per sample.
#[derive(Module, Debug)]
pub struct NullableTokenGroup {
    /// Projection and group embedding.
    pub group: TokenGroup,
    /// The null token `[d_model]` that replaces the projection of masked samples.
    pub null: Param<Tensor<1>>,
}

impl NullableTokenGroup {
    /// A maskable group for `d_input` features per frame.
    pub fn new(d_input: usize, d_model: usize, device: &Device) -> Self {
        Self::wrap(TokenGroup::new(d_input, d_model, device), d_model, device)
    }

    /// A maskable group whose last column is a token index (see [`TokenGroup::with_tokens`]).
    pub fn with_tokens(d_input: usize, vocab: usize, d_model: usize, device: &Device) -> Self {
        Self::wrap(
            TokenGroup::with_tokens(d_input, vocab, d_model, device),
            d_model,
            device,
        )
    }

    fn wrap(group: TokenGroup, d_model: usize, device: &Device) -> Self {
        Self {
            group,
            null: null_token(d_model, device),
        }
    }

    /// Tokenizes the group; samples whose `null_mask` is 1 get the null token on every frame
    /// (their features do not reach the output at all: `x * 0` is exactly 0).
    ///
    /// # Shapes
    /// - x: `[batch, frames, d_input]`
    /// - null_mask: `[batch, 1, 1]`, 1.0 = replaced by the null token, 0.0 = kept
    /// - output: `[batch, frames, d_model]`
    pub fn forward(&self, x: Tensor<3>, null_mask: Option<&Tensor<3>>) -> Tensor<3> {
        let projected = self.group.project(x);
        let content = match null_mask {
            None => projected,
            Some(mask) => with_null(projected, &self.null, mask),
        };
        content + self.group.embedding()
    }
}

/// A new learned null token `[d_model]` (N(0, 0.02), as the groups' embeddings).
pub fn null_token(d_model: usize, device: &Device) -> Param<Tensor<1>> {
    EMBEDDING_INIT.init([d_model], device)
}

/// `projected` with the samples whose `mask` is 1 replaced by `null` on every frame (their
/// features do not reach the output at all: `x * 0` is exactly 0).
///
/// # Shapes
/// - projected: `[batch, frames, d_model]`; mask: `[batch, 1, 1]`; output as `projected`
pub fn with_null(projected: Tensor<3>, null: &Param<Tensor<1>>, mask: &Tensor<3>) -> Tensor<3> {
    let mask = in_dtype(mask.clone(), projected.dtype());
    let keep = mask.clone().neg().add_scalar(1.0);
    let null = null.val().unsqueeze_dims::<3>(&[0, 1]);
    projected * keep + null * mask
}

/// `x` in the float type `dtype`, unchanged when it already is (the models' compute type, see
/// the module docs; the cast is recorded by autodiff, its gradient cast back).
pub(crate) fn in_dtype<const D: usize>(x: Tensor<D>, dtype: DType) -> Tensor<D> {
    if x.dtype() == dtype {
        x
    } else {
        x.cast(FloatDType::from(dtype))
    }
}

/// The diffusion-step token: sinusoid -> Linear -> SiLU -> Linear (MDM's `TimestepEmbedder`,
/// Tevet et al. 2023, as printed in the paper's supplementary "Model Architecture").
#[derive(Module, Debug)]
pub struct TimestepEmbedder {
    /// First layer `d_model -> d_model`.
    pub linear1: Linear,
    /// Second layer `d_model -> d_model`.
    pub linear2: Linear,
    /// Token width.
    pub d_model: usize,
}

impl TimestepEmbedder {
    /// A step embedder producing `d_model`-wide tokens.
    pub fn new(d_model: usize, device: &Device) -> Self {
        Self {
            linear1: LinearConfig::new(d_model, d_model).init(device),
            linear2: LinearConfig::new(d_model, d_model).init(device),
            d_model,
        }
    }

    /// Embeds the step indices as one token per sample.
    ///
    /// # Shapes
    /// - t: `[batch]` (step index in `0..steps`)
    /// - output: `[batch, 1, d_model]`
    pub fn forward(&self, t: Tensor<1, Int>) -> Tensor<3> {
        let steps = in_dtype(sinusoid(t, self.d_model), self.linear1.weight.val().dtype());
        let h = self.linear1.forward(steps);
        self.linear2.forward(silu(h)).unsqueeze_dim(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    #[test]
    fn shapes() {
        let device = Device::flex();
        let group = TokenGroup::new(7, 16, &device);
        assert_eq!(
            group.forward(Tensor::zeros([2, 5, 7], &device)).dims(),
            [2, 5, 16]
        );
        let nullable = NullableTokenGroup::new(7, 16, &device);
        let mask = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.0], [2, 1, 1]), &device);
        let x = Tensor::ones([2, 5, 7], &device);
        assert_eq!(nullable.forward(x, Some(&mask)).dims(), [2, 5, 16]);
        let step = TimestepEmbedder::new(16, &device);
        let t = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 7], [2]), &device);
        assert_eq!(step.forward(t).dims(), [2, 1, 16]);
    }

    #[test]
    fn the_token_column_is_an_index_into_a_learned_table() {
        let device = Device::flex();
        let group = TokenGroup::with_tokens(3, 8, 4, &device);
        let out = |token: f32| -> Vec<f32> {
            let x = Tensor::<3>::from_data(
                TensorData::new(vec![0.5f32, -1.0, token], [1, 1, 3]),
                &device,
            );
            group.forward(x).into_data().try_to_vec().unwrap()
        };
        assert_ne!(out(3.0), out(4.0), "different tokens, different rows");
        assert_eq!(out(3.0), out(3.0 + 1e-3), "an index, not a magnitude");
        assert_eq!(
            out(-1.0),
            out(-7.0),
            "missing tokens share the no-token row"
        );
        assert_ne!(out(-1.0), out(0.0));
        assert_eq!(
            out(7.0),
            out(500.0),
            "out-of-vocabulary indices clamp to the last row"
        );
        let nullable = NullableTokenGroup::with_tokens(3, 8, 4, &device);
        assert_eq!(
            nullable
                .forward(Tensor::zeros([2, 5, 3], &device), None)
                .dims(),
            [2, 5, 4]
        );
    }

    #[test]
    fn masked_samples_get_null_plus_embedding_and_others_are_untouched() {
        let device = Device::flex();
        let nullable = NullableTokenGroup::new(3, 8, &device);
        let x = Tensor::<3>::random([2, 4, 3], burn::tensor::Distribution::Default, &device);
        let mask = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.0], [2, 1, 1]), &device);
        let masked: Vec<f32> = nullable
            .forward(x.clone(), Some(&mask))
            .into_data()
            .try_to_vec()
            .unwrap();
        let plain: Vec<f32> = nullable.forward(x, None).into_data().try_to_vec().unwrap();
        let null: Vec<f32> = (nullable.null.val() + nullable.group.embedding.val())
            .into_data()
            .try_to_vec()
            .unwrap();
        for frame in 0..4 {
            for k in 0..8 {
                assert_eq!(masked[frame * 8 + k], null[k]);
                let other = 32 + frame * 8 + k;
                assert_eq!(masked[other], plain[other]);
            }
        }
    }
}
