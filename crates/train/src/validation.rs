//! The validation loss: every held-out window of every source, with fixed diffusion steps and
//! noise, on a `valid()` model (no autodiff graph is kept, dropout off; BURN_NOTES).
//!
//! In: a model, the [`ValidationSet`]s, the batch size, the run seed and an objective closure.
//! Out: a [`ValidationReport`]: per source the weighted total and every term, the mean over
//! all windows, and the per-diffusion-step prediction MSE. Window `i` of a source is always
//! evaluated at step `i % N` with the same noise (stream `Validation`, keyed by source and
//! chunk), so successive validations differ only by the weights.
//!
//! [`Validator`] applies this to a run's EMA weights: the motion denoiser on every validation
//! window, the trajectory model on those with a real second person; out come the values the
//! run logs (`motion/...`, `trajectory/...`, `total`) and the score that picks `best/`.

use burn::tensor::Device;
use dyad_data::dataset::WindowItem;
use dyad_model::{Diffusion, ModelError, MotionLoss};
use rand_chacha::ChaCha8Rng;

use crate::config::ExperimentConfig;
use crate::error::TrainError;
use crate::log_values::validation_values;
use crate::objective::{Draws, Objective, trajectory_objective};
use crate::run_models::Models;
use crate::seeding::{Stream, stream_rng};
use crate::sequence_objective::{denoiser_objective, denoiser_values};
use crate::training_data::{TrainingData, ValidationSet, paired};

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

/// The validation of a run's models (their EMA weights) on the run's held-out windows.
pub(crate) struct Validator<'a> {
    config: &'a ExperimentConfig,
    /// Every validation window, per source (the motion denoiser's).
    sets: &'a [ValidationSet],
    /// The validation windows with a real second person (the trajectory model's).
    pairs: Vec<ValidationSet>,
    diffusion: &'a Diffusion,
    loss: &'a MotionLoss,
    device: Device,
}

impl<'a> Validator<'a> {
    /// Validation of `data`'s held-out windows on `device` without autodiff.
    pub fn new(
        config: &'a ExperimentConfig,
        data: &'a TrainingData,
        diffusion: &'a Diffusion,
        loss: &'a MotionLoss,
        device: &Device,
    ) -> Self {
        let pairs = data
            .validation
            .iter()
            .map(|v| ValidationSet {
                name: v.name.clone(),
                items: paired(&v.items),
            })
            .filter(|v| !v.items.is_empty())
            .collect();
        Validator {
            config,
            sets: &data.validation,
            pairs,
            diffusion,
            loss,
            device: validation_device(device),
        }
    }

    /// Validation of the EMA weights of every trained model: the values to log and the score
    /// (sum of the models' totals) for the best checkpoint.
    pub fn run(&self, models: &Models) -> Result<(Vec<(String, f64)>, f64), TrainError> {
        let future = self.config.data.window.future;
        let mut values = Vec::new();
        let mut score = 0.0;
        if let Some(m) = &models.motion {
            let values_per_sample = denoiser_values(&m.ema.config, future);
            let r = self.one(
                &m.ema,
                self.sets,
                0,
                values_per_sample,
                1,
                |m, items, draws| {
                    let all = 0..items.len();
                    // Sequence baselines validate at position offset 0, as they generate.
                    denoiser_objective(
                        m,
                        self.diffusion,
                        self.loss,
                        items,
                        draws,
                        &[],
                        all,
                        &self.device,
                    )
                },
            )?;
            score += r.total;
            values.extend(validation_values("motion", &r));
        }
        if let Some(t) = &models.trajectory {
            let values_per_sample = Draws::trajectory_values(future);
            let r = self.one(
                &t.ema,
                &self.pairs,
                1,
                values_per_sample,
                2,
                |m, items, draws| {
                    let all = 0..items.len();
                    trajectory_objective(m, self.diffusion, items, draws, all, &self.device)
                },
            )?;
            score += r.total;
            values.extend(validation_values("trajectory", &r));
        }
        values.push(("total".into(), score));
        Ok((values, score))
    }

    /// One model (`salt` 0 motion, 1 trajectory) on `sets`, with fixed draws of `values`
    /// noise values and `masks` (unmasked) mask flags per sample.
    fn one<M>(
        &self,
        model: &M,
        sets: &[ValidationSet],
        salt: u64,
        values: usize,
        masks: usize,
        objective: impl Fn(&M, &[WindowItem], &Draws) -> Result<Objective, ModelError>,
    ) -> Result<ValidationReport, TrainError> {
        let c = self.config;
        let (batch, seed, steps) = (c.train.batch_size, c.experiment.seed, c.diffusion.steps);
        validate(
            model,
            sets,
            batch,
            seed,
            steps,
            salt,
            |model, items, offset, rng| {
                let draws = Draws::validation(items.len(), values, masks, steps, offset, rng);
                Ok(objective(model, items, &draws)?)
            },
        )
    }
}
