//! One training step of every model a run trains.
//!
//! In: the batch's items of step `s` (0-based), the learning rate, the [`Models`]. Out: the
//! models updated and a [`StepOutcome`] (each model's [`StepStats`], and per sample its
//! diffusion step and source, for the logged means). The motion denoiser trains on every item,
//! the trajectory model on the two-person ones ([`paired`]); model `i` (0 motion, 1
//! trajectory) draws its diffusion steps and noise from stream `Noise` and its masks from
//! stream `Mask`, both keyed by `(seed, 2s + i)`, and seeds dropout per device shard `d` with
//! `(seed, Dropout, (2s + i) * 64 + d)` ([`crate::seeding`]).

use std::ops::Range;

use burn::module::Module;
use burn::tensor::Device;
use dyad_data::dataset::WindowItem;
use dyad_model::{Diffusion, ModelError, MotionLoss};

use crate::config::ExperimentConfig;
use crate::error::TrainError;
use crate::objective::{Draws, Objective, trajectory_objective};
use crate::optimizer_step::{StepStats, Trained};
use crate::run_models::Models;
use crate::seeding::{Stream, backend_seed, stream_rng};
use crate::sequence_objective::{denoiser_objective, denoiser_values, draw_offsets};
use crate::training_data::paired;

/// What a step reads besides the items: the config, the devices, the objectives' parts.
pub(crate) struct Stepper<'a> {
    pub config: &'a ExperimentConfig,
    pub devices: &'a [Device],
    pub diffusion: &'a Diffusion,
    pub loss: &'a MotionLoss,
}

/// One step's results per model, as the report and the accumulator want them.
#[derive(Default)]
pub(crate) struct StepOutcome {
    pub models: Vec<(&'static str, StepStats)>,
    /// Diffusion step per sample.
    pub t_of: Vec<(&'static str, Vec<i64>)>,
    /// Source index per sample.
    pub source_of: Vec<(&'static str, Vec<usize>)>,
}

/// How one trained model takes part in a step.
struct ModelPart<'i> {
    name: &'static str,
    /// 0 motion, 1 trajectory: the draws of step `s` are keyed by `2s + index`.
    index: u64,
    /// Noise values per sample.
    values: usize,
    /// Mask flags per sample (the partner; the two targets).
    masks: usize,
    mask_probability: f64,
    /// Probability of masking both speech groups (the own-speech null token; motion only).
    speech_mask_probability: f64,
    /// Std of the noise on the own past motion, model space (motion only; 0 = none).
    past_noise: f64,
    /// Past rows per sample the noise covers (`[P, 395]`).
    past_values: usize,
    items: &'i [WindowItem],
}

impl<'i> ModelPart<'i> {
    /// The motion denoiser: every item, the partner masked with `partner_mask_probability`.
    fn motion(config: &ExperimentConfig, items: &'i [WindowItem]) -> Self {
        ModelPart {
            name: "motion",
            index: 0,
            values: denoiser_values(&config.motion(), config.data.window.future),
            masks: 1,
            mask_probability: config.train.partner_mask_probability,
            speech_mask_probability: config.train.speech_mask_probability,
            past_noise: config.train.past_noise,
            past_values: config.data.window.past * dyad_data::layout::MOTION_DIM,
            items,
        }
    }

    /// The trajectory model: the two-person items, each target masked with
    /// `target_mask_probability`.
    fn trajectory(config: &ExperimentConfig, pairs: &'i [WindowItem]) -> Self {
        ModelPart {
            name: "trajectory",
            index: 1,
            values: Draws::trajectory_values(config.data.window.future),
            masks: 2,
            mask_probability: config.trajectory.target_mask_probability,
            speech_mask_probability: 0.0,
            past_noise: 0.0,
            past_values: 0,
            items: pairs,
        }
    }
}

impl Stepper<'_> {
    /// The motion denoiser on every item, the trajectory model on the two-person ones.
    pub fn run(
        &self,
        models: &mut Models,
        step: u64,
        lr: f64,
        items: &[WindowItem],
    ) -> Result<StepOutcome, TrainError> {
        let config = self.config;
        let (diffusion, loss) = (self.diffusion, self.loss);
        let mut out = StepOutcome::default();
        let at = (step, lr);
        if let Some(m) = models.motion.as_mut() {
            let part = ModelPart::motion(config, items);
            // The sequence baselines' random position offsets (empty for the window model).
            let motion = &m.model.config;
            let offsets = if motion.architecture.is_sequence() {
                let rng = &mut stream_rng(config.experiment.seed, Stream::Position, 2 * step);
                draw_offsets(items.len(), motion.position_offsets, rng)
            } else {
                Vec::new()
            };
            self.step_model(m, &part, at, &mut out, |m, items, draws, range, dev| {
                denoiser_objective(m, diffusion, loss, items, draws, &offsets, range, dev)
            })?;
        }
        let pairs = paired(items);
        if let Some(t) = models.trajectory.as_mut().filter(|_| !pairs.is_empty()) {
            let part = ModelPart::trajectory(config, &pairs);
            self.step_model(t, &part, at, &mut out, |m, items, draws, range, dev| {
                trajectory_objective(m, diffusion, items, draws, range, dev)
            })?;
        }
        Ok(out)
    }

    /// One model's part of step `step` at learning rate `lr`: its draws, its data-parallel
    /// optimiser step, and what the report and the accumulator keep of it.
    fn step_model<M: Module + Clone>(
        &self,
        trained: &mut Trained<M>,
        part: &ModelPart<'_>,
        (step, lr): (u64, f64),
        out: &mut StepOutcome,
        objective: impl Fn(
            &M,
            &[WindowItem],
            &Draws,
            Range<usize>,
            &Device,
        ) -> Result<Objective, ModelError>,
    ) -> Result<(), TrainError> {
        let config = self.config;
        let seed = config.experiment.seed;
        let k = 2 * step + part.index;
        let batch = part.items.len();
        let mut mask_rng = stream_rng(seed, Stream::Mask, k);
        let draws = Draws::draw(
            batch,
            part.values,
            part.masks,
            config.diffusion.steps,
            part.mask_probability,
            &mut stream_rng(seed, Stream::Noise, k),
            &mut mask_rng,
        )
        .with_speech_masks(part.speech_mask_probability, &mut mask_rng)
        .with_past_noise(
            part.past_noise,
            part.past_values,
            &mut stream_rng(seed, Stream::PastNoise, k),
        );
        let stats = trained.step(
            step,
            batch,
            self.devices,
            lr,
            &config.train,
            part.name,
            |shard| backend_seed(seed, Stream::Dropout, k * 64 + shard as u64),
            |model, range, dev| Ok(objective(model, part.items, &draws, range, dev)?),
        )?;
        out.t_of.push((part.name, draws.steps));
        let sources = part.items.iter().map(|i| i.source).collect();
        out.source_of.push((part.name, sources));
        out.models.push((part.name, stats));
        Ok(())
    }
}
