//! Integration tests of dyad-model on Flex (one test binary; each module guards one claim of
//! issue 5: shapes and ablations, partner masking and guidance, gradients and losses, the
//! overfitting run, the trajectory model, and tensor FK against the CPU FK of dyad-data; and one
//! of issue 11: the cached inference path of cacheable conditions; and issue 12: standardised
//! models and the own-speech null token).

mod batch_split;
mod cached;
mod config;
mod denoiser;
mod fk_cpu;
mod losses;
mod overfit;
mod standardise;
mod trajectory;

use burn::tensor::{Bool, Device, Tensor, TensorData};
use dyad_model::{MotionConditions, MotionDenoiserConfig, TransformerConfig, noise};
use rand::Rng;

/// A denoiser small enough for tests that take well under a second.
pub fn tiny_config() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 32,
            n_heads: 2,
            n_layers: 1,
            d_ff: 64,
            dropout: 0.0,
        },
        past_frames: 3,
        future_frames: 4,
        ..Default::default()
    }
}

/// Standard normal conditions for `config`'s frame counts.
pub fn random_conditions(
    rng: &mut impl Rng,
    config: &MotionDenoiserConfig,
    batch: usize,
    device: &Device,
) -> MotionConditions {
    let (p, f) = (config.past_frames, config.future_frames);
    MotionConditions {
        past_motion: noise::gaussian(rng, [batch, p, 395], device),
        trajectory: noise::gaussian(rng, [batch, f, 8], device),
        speech: noise::gaussian(rng, [batch, f, 29], device),
        partner_motion: noise::gaussian(rng, [batch, p, 395], device),
        partner_speech: noise::gaussian(rng, [batch, f, 29], device),
        partner_masked: None,
        speech_masked: None,
    }
}

/// A `[n]` bool tensor.
pub fn bools(values: &[bool], device: &Device) -> Tensor<1, Bool> {
    Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), device)
}

/// The values of a tensor.
pub fn values<const D: usize>(x: Tensor<D>) -> Vec<f32> {
    x.into_data().try_to_vec().expect("f32 tensor")
}

/// Largest absolute difference.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}
