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
mod frame_gate;
mod losses;
mod overfit;
mod reads_speech;
mod speech_guidance;
mod standardise;
mod trajectory;

use burn::tensor::{Bool, Device, Tensor, TensorData};
use dyad_model::{
    MotionConditions, MotionDenoiserConfig, TrajectoryConditions, TransformerConfig, noise,
};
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

/// Standard normal trajectory-model conditions at the real frame counts (10 past, 45
/// future), one sample per `activity` value; `target_masked` is `[batch, 2]` row-major.
pub fn trajectory_window_conditions(
    rng: &mut impl Rng,
    activity: &[f32],
    target_masked: &[bool],
    device: &Device,
) -> TrajectoryConditions {
    let batch = activity.len();
    assert_eq!(
        target_masked.len(),
        2 * batch,
        "one target flag per person and sample"
    );
    TrajectoryConditions {
        past: [
            noise::gaussian(rng, [batch, 10, 8], device),
            noise::gaussian(rng, [batch, 10, 8], device),
        ],
        speech: [
            noise::gaussian(rng, [batch, 45, 29], device),
            noise::gaussian(rng, [batch, 45, 29], device),
        ],
        activity: Tensor::from_data(TensorData::new(activity.to_vec(), [batch]), device),
        target: noise::gaussian(rng, [batch, 2, 2], device),
        target_masked: Some(Tensor::from_data(
            TensorData::new(target_masked.to_vec(), [batch, 2]),
            device,
        )),
        anchor: Some([
            noise::gaussian(rng, [batch, 1, 8], device),
            noise::gaussian(rng, [batch, 1, 8], device),
        ]),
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
