//! The validation loss: every held-out window of every source, with fixed diffusion steps and
//! noise, on a `valid()` model (no autodiff graph is kept, dropout off; BURN_NOTES).
//!
//! In: a model, the [`ValidationSet`]s, the batch size, the run seed and an objective closure.
//! Out: a [`ValidationReport`]: per source the weighted total and every term, the mean over
//! all windows, and the per-diffusion-step prediction MSE. Window `i` of a source is always
//! evaluated at step `i % N` with the same noise (stream `Validation`, keyed by source and
//! chunk), so successive validations differ only by the weights.

use burn::tensor::Device;
use dyad_data::dataset::WindowItem;
use rand_chacha::ChaCha8Rng;

use crate::data::ValidationSet;
use crate::error::TrainError;
use crate::objective::Objective;
use crate::seeding::{Stream, stream_rng};

/// One source's validation loss.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceLoss {
    pub name: String,
    pub windows: usize,
    pub total: f64,
    pub terms: Vec<(&'static str, f64)>,
}

/// A whole validation pass.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationReport {
    pub sources: Vec<SourceLoss>,
    /// Mean of the weighted total over every window of every source.
    pub total: f64,
    /// Prediction MSE per diffusion step (index = step).
    pub per_step: Vec<f64>,
}

/// Runs the objective over every validation window.
///
/// `objective(model, items, offset, rng)` gets a chunk of at most `batch` windows, the index
/// of its first window in the set (for the fixed step `(offset + i) % steps`), and the chunk's
/// noise stream.
pub fn validate<M>(
    model: &M,
    sets: &[ValidationSet],
    batch: usize,
    seed: u64,
    steps: usize,
    salt: u64,
    mut objective: impl FnMut(
        &M,
        &[WindowItem],
        usize,
        &mut ChaCha8Rng,
    ) -> Result<Objective, TrainError>,
) -> Result<ValidationReport, TrainError> {
    let mut sources = Vec::with_capacity(sets.len());
    let (mut step_sum, mut step_count) = (vec![0.0; steps], vec![0usize; steps]);
    let (mut all_sum, mut all_count) = (0.0, 0usize);
    for (s, set) in sets.iter().enumerate() {
        let mut total = 0.0;
        let mut terms: Vec<(&'static str, f64)> = Vec::new();
        for (c, chunk) in set.items.chunks(batch.max(1)).enumerate() {
            let offset = c * batch;
            let mut rng = stream_rng(
                seed,
                Stream::Validation,
                (salt << 48) | ((s as u64) << 32) | c as u64,
            );
            let o = objective(model, chunk, offset, &mut rng)?;
            let n = chunk.len() as f64;
            total += f64::from(o.total.into_scalar::<f32>()) * n;
            for (k, (name, value)) in o.terms.into_iter().enumerate() {
                let v = f64::from(value.into_scalar::<f32>()) * n;
                match terms.get_mut(k) {
                    Some((_, acc)) => *acc += v,
                    None => terms.push((name, v)),
                }
            }
            for (i, e) in o.per_sample.into_data().iter::<f32>().enumerate() {
                let t = (offset + i) % steps;
                step_sum[t] += f64::from(e);
                step_count[t] += 1;
            }
        }
        let n = set.items.len().max(1) as f64;
        all_sum += total;
        all_count += set.items.len();
        sources.push(SourceLoss {
            name: set.name.clone(),
            windows: set.items.len(),
            total: total / n,
            terms: terms.into_iter().map(|(k, v)| (k, v / n)).collect(),
        });
    }
    let per_step = step_sum
        .iter()
        .zip(&step_count)
        .map(|(s, &c)| if c == 0 { f64::NAN } else { s / c as f64 })
        .collect();
    Ok(ValidationReport {
        sources,
        total: all_sum / all_count.max(1) as f64,
        per_step,
    })
}

/// The device models are validated on: the training device without autodiff.
pub fn validation_device(device: &Device) -> Device {
    device.clone().inner()
}
