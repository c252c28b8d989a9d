//! One trained model with its EMA copy and optimiser, and its data-parallel training step.
//!
//! In: the model on the first device, the devices, a batch split into contiguous shards (one
//! per device), an objective closure, the learning rate. Out: the updated model and EMA, and a
//! [`StepStats`] (loss terms, gradient norm, per-sample errors).
//!
//! Data parallel through Burn's own multi-device support (SPEC 5): each device gets a `fork`
//! of the model and its shard; its loss is weighted by `shard / batch` so that the gradients,
//! summed by [`MultiGradientsParams`] inside [`ModuleOptimizer::step_multi`], are the gradient
//! of the whole batch's mean loss. With one device this is the plain `step`. Shards run one
//! after another in this thread: GPU backends queue work asynchronously, and on the CPU a
//! device already uses every core. With `train.precision` bf16/f16 each shard's objective runs
//! on a compute copy of the weights in that type ([`crate::precision`]); the gradients, the
//! clipping, AdamW and the EMA stay f32.

use std::ops::Range;

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer, MultiGradientsParams};
use burn::tensor::{Device, Tensor};

use crate::config::TrainConfig;
use crate::ema;
use crate::error::TrainError;
use crate::grads;
use crate::objective::Objective;
use crate::precision;
use crate::seeding::with_backend_seed;

/// Builds AdamW with every default set explicitly (Burn's defaults differ from PyTorch's:
/// epsilon 1e-5 and weight decay 1e-4 there; BURN_NOTES).
pub fn adamw(config: &TrainConfig) -> ModuleOptimizer {
    AdamWConfig::new()
        .with_beta_1(config.beta1 as f32)
        .with_beta_2(config.beta2 as f32)
        .with_epsilon(config.epsilon as f32)
        .with_weight_decay(config.weight_decay as f32)
        .init()
}

/// What one step of one model measured (all on the CPU already).
#[derive(Debug, Clone, Default)]
pub struct StepStats {
    /// Weighted total loss over the batch.
    pub total: f64,
    /// Named terms over the batch.
    pub terms: Vec<(&'static str, f64)>,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    /// Per-sample prediction MSE, in batch order.
    pub per_sample: Vec<f32>,
}

/// A model, its EMA and its optimiser.
pub struct Trained<M: Module> {
    /// The trained weights (autodiff device).
    pub model: M,
    /// The EMA weights (no autodiff), used for sampling and the best checkpoint.
    pub ema: M,
    /// AdamW state.
    pub optim: ModuleOptimizer,
}

/// Splits `batch` samples into `devices` contiguous, nearly equal ranges.
pub fn shards(batch: usize, devices: usize) -> Vec<Range<usize>> {
    let base = batch / devices;
    let extra = batch % devices;
    let mut start = 0;
    (0..devices)
        .map(|i| {
            let len = base + usize::from(i < extra);
            let r = start..start + len;
            start += len;
            r
        })
        .filter(|r| !r.is_empty())
        .collect()
}

fn scalar(t: Tensor<1>) -> f64 {
    f64::from(t.into_scalar::<f32>())
}

impl<M: Module + Clone> Trained<M> {
    /// A fresh state: the EMA starts at the weights.
    pub fn new(model: M, config: &TrainConfig) -> Self {
        let ema = model.valid();
        Trained {
            model,
            ema,
            optim: adamw(config),
        }
    }

    /// One optimiser step over `batch` samples split across `devices`.
    ///
    /// `objective(model, range, device)` computes the loss of `range` on `device`;
    /// `dropout_seed(shard)` seeds the backend RNG for that shard's forward.
    /// Returns an error (and leaves the state untouched) when the loss or the gradient norm is
    /// not finite; `what` names the model in that message.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        step: u64,
        batch: usize,
        devices: &[Device],
        lr: f64,
        config: &TrainConfig,
        what: &str,
        dropout_seed: impl Fn(usize) -> u64,
        mut objective: impl FnMut(&M, Range<usize>, &Device) -> Result<Objective, TrainError>,
    ) -> Result<StepStats, TrainError> {
        let ranges = shards(batch, devices.len());
        let mut shard_grads = Vec::with_capacity(ranges.len());
        let mut stats = StepStats::default();
        for (i, range) in ranges.iter().enumerate() {
            let device = &devices[i];
            // With several devices every shard gets a fork: `step_multi` leaves each parameter on
            // the device that accumulated its gradient.
            let model = if devices.len() == 1 {
                self.model.clone()
            } else {
                self.model.clone().fork(device)
            };
            let weight = range.len() as f64 / batch as f64;
            // The objective runs on the compute copy (f32: the model itself; bf16/f16: its
            // weights cast, the gradients flowing back to `model`'s f32 leaves).
            let compute = precision::compute_copy(&model, config.precision);
            let (objective, grads) =
                with_backend_seed(device, dropout_seed(i), || -> Result<_, TrainError> {
                    let o = objective(&compute, range.clone(), device)?;
                    let g = o.total.clone().mul_scalar(weight).backward();
                    Ok((o, g))
                })?;
            let total = scalar(objective.total.clone()) * weight;
            stats.total += total;
            for (k, (name, value)) in objective.terms.iter().enumerate() {
                let v = scalar(value.clone()) * weight;
                match stats.terms.get_mut(k) {
                    Some((_, acc)) => *acc += v,
                    None => stats.terms.push((name, v)),
                }
            }
            stats
                .per_sample
                .extend(objective.per_sample.into_data().iter::<f32>());
            shard_grads.push(GradientsParams::from_grads(grads, &model));
        }
        if !stats.total.is_finite() {
            let bad = stats
                .terms
                .iter()
                .find(|(_, v)| !v.is_finite())
                .map_or(("total", stats.total), |&(n, v)| (n, v));
            return Err(non_finite(
                step,
                &format!("{what} loss term `{}`", bad.0),
                bad.1,
            ));
        }
        stats.grad_norm = grads::global_norm(&self.model, &shard_grads);
        if !stats.grad_norm.is_finite() {
            return Err(non_finite(
                step,
                &format!("{what} gradient norm"),
                stats.grad_norm,
            ));
        }
        let factor = grads::clip_factor(stats.grad_norm, config.grad_clip);
        if factor < 1.0 {
            grads::scale(&self.model, &mut shard_grads, factor);
        }
        let model = self.model.clone();
        self.model = if shard_grads.len() == 1 {
            self.optim
                .step(lr, model, shard_grads.pop().expect("one shard"))
        } else {
            let grads = shard_grads
                .into_iter()
                .zip(devices.iter().cloned())
                .collect();
            self.optim
                .step_multi(lr, model, MultiGradientsParams { grads })
        };
        let decay = ema_decay_at(step, config.ema_decay);
        self.ema = ema::update(self.ema.clone(), &self.model, decay);
        Ok(stats)
    }
}

/// The EMA decay at `step`: `min(decay, (1 + step) / (10 + step))` (TensorFlow's
/// `ExponentialMovingAverage` with `num_updates`), so the EMA follows the weights closely
/// early in training instead of averaging in the random initialisation for thousands of
/// steps. A decay of 0 turns the EMA off (it equals the weights).
pub fn ema_decay_at(step: u64, decay: f64) -> f64 {
    decay.min((1.0 + step as f64) / (10.0 + step as f64))
}

fn non_finite(step: u64, what: &str, value: f64) -> TrainError {
    TrainError::NonFinite {
        step,
        what: what.to_string(),
        value,
        last_good: String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_batch_in_order() {
        assert_eq!(shards(10, 1), vec![0..10]);
        assert_eq!(shards(10, 3), vec![0..4, 4..7, 7..10]);
        assert_eq!(shards(2, 4), vec![0..1, 1..2]);
    }

    #[test]
    fn ema_decay_warms_up() {
        assert!((ema_decay_at(0, 0.999) - 0.1).abs() < 1e-12);
        assert!((ema_decay_at(90, 0.999) - 0.91).abs() < 1e-12);
        assert_eq!(ema_decay_at(1_000_000, 0.999), 0.999);
        assert_eq!(ema_decay_at(5, 0.0), 0.0);
    }
}
