//! The run's random streams: one root seed, named sub-streams keyed by the step.
//!
//! In: the root seed, a [`Stream`] and a step (or item) index. Out: a fresh ChaCha8 generator.
//! Nothing random carries state from one step to the next, so a run resumed at step k draws
//! exactly what an uninterrupted run draws at step k: the "RNG state" of a checkpoint is its
//! step and the root seed. Data items have their own streams keyed by (seed, epoch, index)
//! (`dyad_data::dataset::item_rng`).
//!
//! Burn's backend RNG (used by dropout and parameter initialisation) is process-global on
//! Flex. [`with_backend_seed`] seeds it under a process-wide lock for the duration of a closure,
//! so concurrent runs in one process (tests) cannot interleave their draws; [`init_seeded`]
//! also forces Burn's lazy parameter initialisation to happen inside that lock.

use std::sync::Mutex;

use burn::tensor::Device;
use dyad_data::dataset::window::item_rng;
use rand_chacha::ChaCha8Rng;

/// The named sub-streams of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Diffusion steps and noise of training batches.
    Noise,
    /// Partner and target masks of training batches.
    Mask,
    /// Burn's backend RNG (dropout) per step.
    Dropout,
    /// Parameter initialisation.
    Init,
    /// The fixed steps and noise of the validation set (the same at every validation).
    Validation,
    /// The training data order.
    Data,
    /// Random frame-position offsets of sequence-level models' training windows.
    Position,
    /// The noise on the own past motion of training windows (`train.past_noise`).
    PastNoise,
}

impl Stream {
    fn key(self) -> u64 {
        // Distinct constants far from small epoch numbers used by the data streams.
        0xD1AD_0000_0000 + self as u64
    }
}

/// The generator of `stream` at `index` (usually the step).
pub fn stream_rng(seed: u64, stream: Stream, index: u64) -> ChaCha8Rng {
    item_rng(seed, stream.key(), index)
}

/// A `u64` seed for Burn's backend RNG derived from `(seed, stream, index)`.
pub fn backend_seed(seed: u64, stream: Stream, index: u64) -> u64 {
    use rand::Rng;
    stream_rng(seed, stream, index).next_u64()
}

static BACKEND_RNG: Mutex<()> = Mutex::new(());

/// Seeds the device's backend RNG and runs `f` while no other thread of this process can
/// reseed or draw through this function.
pub fn with_backend_seed<T>(device: &Device, seed: u64, f: impl FnOnce() -> T) -> T {
    let _guard = BACKEND_RNG
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    f()
}

/// Touches every float parameter so that lazy initialisation happens now.
struct Materialize;

impl burn::module::ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(
        &mut self,
        param: &burn::module::Param<burn::tensor::Tensor<D>>,
    ) {
        let _ = param.val();
    }
}

/// Builds a module with the backend RNG seeded, and initialises every parameter before the
/// lock is released: Burn's parameters are lazy (drawn at first use), so without this the
/// draws would happen later, from whatever state another thread left the global RNG in.
pub fn init_seeded<M: burn::module::Module, E>(
    device: &Device,
    seed: u64,
    build: impl FnOnce() -> Result<M, E>,
) -> Result<M, E> {
    with_backend_seed(device, seed, || {
        let module = build()?;
        module.visit(&mut Materialize);
        Ok(module)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_keyed_and_independent() {
        let a = stream_rng(1, Stream::Noise, 5).next_u64();
        assert_eq!(a, stream_rng(1, Stream::Noise, 5).next_u64());
        assert_ne!(a, stream_rng(1, Stream::Noise, 6).next_u64());
        assert_ne!(a, stream_rng(1, Stream::Mask, 5).next_u64());
        assert_ne!(a, stream_rng(2, Stream::Noise, 5).next_u64());
    }
}
