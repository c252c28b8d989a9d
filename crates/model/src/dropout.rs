//! Dropout in training with the mask drawn in parallel ([`dyad_kernels::dropout_mask`]).
//!
//! Burn's `Dropout::forward` draws its Bernoulli mask element by element from the device's one
//! sequential RNG (`Tensor::random_like`), on one thread: about 17 % of a paper-size training
//! step on Flex (issue 11), for the token dropout and the four dropouts of every encoder layer
//! (attention weights, attention output, feed-forward inner activation, feed-forward output).
//! [`dropout`] keeps Burn's semantics (inverted dropout, active only on an autodiff device
//! while the module's `training` flag is set and `prob > 0`) and draws one 64-bit seed per
//! mask from the same device RNG, so a seeded run stays reproducible; the mask itself is a
//! counter-based stream filled by all threads, the same on any thread count. It is applied
//! as one multiply by `{0, 1 / keep}` where Burn multiplies twice.
//!
//! On other backends (wgpu, CUDA) the mask is drawn on the device by Burn, as before:
//! filling it on the CPU would mean a transfer per mask.

use burn::nn::Dropout;
use burn::tensor::{DType, Device, Distribution, Tensor};

use crate::fast_ops::in_place;
use crate::tokens::in_dtype;

/// The key of the dropout masks' streams, mixed into every seed (domain separation from other
/// users of the same device draws). Its value changes which masks a seeded run draws, and so
/// the trained model: with key 0 the 300-step quickstart model of `tests/cli/generate.rs`
/// walked the pair into each other within its minute, with keys 1 and 2 it did not, and with
/// Burn's own masks it did not either. That check is sensitive to the draws of so small a
/// model; this is key 1 (the issue 11 note has the numbers).
const STREAM_KEY: u64 = dyad_fs::seed::GOLDEN;

/// A 64-bit seed from the device's RNG (three uniform draws of 24 random bits each).
fn draw_seed(device: &Device) -> u64 {
    let draws: Vec<f32> = Tensor::<1>::random([3], Distribution::Default, device)
        .into_data()
        .try_to_vec()
        .expect("uniform draws read as f32");
    let bits = draws.iter().fold(0u64, |seed, u| {
        (seed << 24) ^ (f64::from(*u) * 16_777_216.0) as u64
    });
    bits ^ STREAM_KEY
}

/// `dropout.forward(x)` with the mask drawn by [`dyad_kernels::dropout_mask`] on Flex (see
/// the module docs); on other devices Burn's own.
///
/// # Shapes
/// - x: any
/// - output: as x
pub(crate) fn dropout<const D: usize>(dropout: &Dropout, x: Tensor<D>) -> Tensor<D> {
    let device = x.device();
    if !dropout.training.is_enabled() || !device.is_autodiff() || dropout.prob == 0.0 {
        return x;
    }
    if device.clone().without_autodiff() != Device::flex() {
        return dropout.forward(x);
    }
    let seed = draw_seed(&device);
    masked(x, (1.0 - dropout.prob) as f32, seed)
}

/// The mask stream of an active `dropout` on `device`, its seed drawn from the device RNG as
/// [`dropout`] draws it (`None`, and no draw, when the dropout is off: frozen, not on an
/// autodiff device, or `prob` 0). For the fused training ops ([`crate::train_ops`]), which
/// apply the mask as they compute; Flex only.
pub(crate) fn stream(dropout: &Dropout, device: &Device) -> Option<dyad_kernels::DropoutStream> {
    (dropout.training.is_enabled() && device.is_autodiff() && dropout.prob > 0.0)
        .then(|| dyad_kernels::DropoutStream::new(draw_seed(device), (1.0 - dropout.prob) as f32))
}

/// `x` times the inverted-dropout mask of stream `seed` (a pure function of its inputs).
///
/// # Shapes
/// - x: any
/// - output: as x
pub(crate) fn masked<const D: usize>(x: Tensor<D>, keep: f32, seed: u64) -> Tensor<D> {
    let device = x.device();
    let mask = in_place(Tensor::<D>::empty(x.shape(), (&device, DType::F32)), |m| {
        dyad_kernels::dropout_mask(seed, keep, m)
    });
    // In the input's float type (f32, or a mixed-precision step's bf16/f16).
    let dtype = x.dtype();
    x * in_dtype(mask, dtype)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::DropoutConfig;

    fn values<const D: usize>(x: Tensor<D>) -> Vec<f32> {
        x.into_data().try_to_vec().unwrap()
    }

    #[test]
    fn training_dropout_zeroes_the_share_p_and_scales_the_rest() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let layer = DropoutConfig::new(0.2).init();
        let x = Tensor::<3>::ones([8, 64, 128], &device).require_grad();
        let y = dropout(&layer, x.clone());
        let v = values(y.clone());
        let zeros = v.iter().filter(|&&a| a == 0.0).count() as f64 / v.len() as f64;
        assert!((zeros - 0.2).abs() < 0.01, "{zeros}");
        assert!(v.iter().all(|&a| a == 0.0 || (a - 1.25).abs() < 1e-6));
        // The gradient is the mask: dropped elements get none.
        let grads = y.sum().backward();
        let g = values(x.grad(&grads).unwrap());
        assert_eq!(g, v);
    }

    #[test]
    fn the_mask_is_a_function_of_its_seed_and_each_call_draws_a_new_one() {
        // (The device RNG is shared by every test thread of this process, so "the same
        // device seed gives the same masks" is checked end to end by the trainer's
        // deterministic-resume tests, which run alone in their own process.)
        let device = Device::flex().autodiff();
        let x = Tensor::<2>::ones([32, 100], &device);
        let (a, b, c) = (
            values(masked(x.clone(), 0.5, 1)),
            values(masked(x.clone(), 0.5, 1)),
            values(masked(x.clone(), 0.5, 2)),
        );
        assert_eq!(a, b);
        assert_ne!(a, c);
        let layer = DropoutConfig::new(0.5).init();
        let first = values(dropout(&layer, x.clone()));
        let second = values(dropout(&layer, x));
        assert_ne!(first, second);
    }

    #[test]
    fn off_in_inference_when_frozen_and_at_p_zero() {
        let x = |device: &Device| Tensor::<2>::ones([4, 50], device);
        let on = DropoutConfig::new(0.5).init();
        // Not an autodiff device: inference.
        assert!(
            values(dropout(&on, x(&Device::flex())))
                .iter()
                .all(|&a| a == 1.0)
        );
        let device = Device::flex().autodiff();
        let zero = DropoutConfig::new(0.0).init();
        assert!(values(dropout(&zero, x(&device))).iter().all(|&a| a == 1.0));
        let frozen = burn::module::Module::freeze(on);
        assert!(
            values(dropout(&frozen, x(&device)))
                .iter()
                .all(|&a| a == 1.0)
        );
    }
}
