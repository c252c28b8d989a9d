//! Timing whole training steps of the motion denoiser on synthetic windows (`dyad bench
//! --train`, `benches/train_step.rs`).
//!
//! In: an experiment config (its model, diffusion, loss and train sections), a batch size and
//! a [`BenchLoss`]. Out: one [`TrainStepBench`] whose [`TrainStepBench::step`] runs a full
//! optimiser step exactly as `dyad train` does (draws from the run's keyed streams, forward
//! with dropout, loss, backward, global-norm clipping, AdamW, EMA) on random windows made once
//! ([`synthetic_items`]): the number is the model's cost, not the data loader's.
//!
//! [`BenchLoss::Anchor`] swaps dyad's objective (L_samp plus the FK terms) for the one of
//! `shared/bench/torch_train_step.py`, so that a side-by-side run compares like for like:
//! x0 prediction, `MSE(x0_hat, x0) + 0.5 MSE(diff(x0_hat), diff(x0))` over frame-to-frame
//! differences ([`anchor_objective`]), with the partner groups masked for 15 % of the samples
//! (dyad masks with its null tokens where the anchor zeroes the inputs: the same FLOPs).

use std::ops::Range;

use burn::tensor::{Device, Int, Tensor, TensorData};
use dyad_data::dataset::{Normalisation, WindowItem};
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use dyad_model::{Diffusion, ModelError, MotionConditions, MotionDenoiser, MotionLoss};
use rand::{RngExt, SeedableRng};

use crate::batch::MotionBatch;
use crate::config::ExperimentConfig;
use crate::error::TrainError;
use crate::objective::{Draws, Objective, motion_objective};
use crate::optimizer_step::{StepStats, Trained};
use crate::seeding::{Stream, backend_seed, init_seeded, stream_rng};

/// Which loss a benchmark step trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchLoss {
    /// dyad's own objective (`motion_objective`: L_samp and the FK terms of `loss`).
    Dyad,
    /// The PyTorch anchor's objective ([`anchor_objective`]).
    Anchor,
}

/// `n` windows of uniform random features in [-1, 1) (seeded), with the speech token column
/// set to valid token ids and every sample a two-person window.
///
/// # Shapes
/// - each item: future `[f, 395]`, past `[p, 395]`, speech `[f, 29]`, trajectory `[f, 8]`
pub fn synthetic_items(n: usize, p: usize, f: usize, seed: u64) -> Vec<WindowItem> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v = |len: usize| {
        (0..len)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect::<Vec<f32>>()
    };
    // The last speech column is the semantic token id (small ids fit any vocabulary).
    let with_token = |mut s: Vec<f32>, token: f32| {
        for row in s.chunks_exact_mut(SPEECH_DIM) {
            row[SPEECH_DIM - 1] = token;
        }
        s
    };
    (0..n)
        .map(|_| WindowItem {
            future: v(f * MOTION_DIM),
            past: v(p * MOTION_DIM),
            continues_from: v(MOTION_DIM),
            partner_past: v(p * MOTION_DIM),
            partner_future: v(f * MOTION_DIM),
            speech: with_token(v(f * SPEECH_DIM), 3.0),
            partner_speech: with_token(v(f * SPEECH_DIM), 5.0),
            trajectory: v(f * TRAJ_DIM),
            pair_trajectory_past: v(p * 2 * TRAJ_DIM),
            pair_trajectory_future: v(f * 2 * TRAJ_DIM),
            contacts: vec![1.0; f * 2],
            activity: 1.0,
            pair_anchor: v(2 * TRAJ_DIM),
            source: 0,
            has_partner: true,
            clip: 0,
            start: 0,
            normalisation: Normalisation::IDENTITY,
        })
        .collect()
}

/// Mean of the squared differences, `[1]`.
fn mse(a: Tensor<3>, b: Tensor<3>) -> Tensor<1> {
    (a - b).square().mean()
}

/// Frame-to-frame differences `x[:, 1:] - x[:, :-1]`.
///
/// # Shapes
/// - x: `[batch, frames, features]`, output `[batch, frames - 1, features]`
fn frame_differences(x: Tensor<3>) -> Tensor<3> {
    let frames = x.dims()[1];
    x.clone().narrow(1, 1, frames - 1) - x.narrow(1, 0, frames - 1)
}

/// The PyTorch anchor's objective on `items[range]`: x0 noised to x_t at the drawn steps
/// with the drawn noise, x0 predicted with the partner masked where drawn, and
/// `MSE(x0_hat, x0) + 0.5 MSE(diff(x0_hat), diff(x0))` (terms `mse` and `diff`).
///
/// # Shapes
/// - the items' future `[F, 395]` (F >= 2), past `[P, 395]`; the draws for the whole batch
pub fn anchor_objective(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    items: &[WindowItem],
    draws: &Draws,
    range: Range<usize>,
    device: &Device,
) -> Result<Objective, ModelError> {
    let batch = MotionBatch::new(&items[range.clone()], device);
    let b = batch.len();
    let x0 = batch.future;
    let [_, f, w] = x0.dims();
    let per = f * w;
    let noise = Tensor::<3>::from_data(
        TensorData::new(
            draws.noise[range.start * per..range.end * per].to_vec(),
            [b, f, w],
        ),
        device,
    );
    let steps = draws.steps[range.clone()].to_vec();
    let t = Tensor::<1, Int>::from_data(TensorData::new(steps, [b]), device);
    let x_t = diffusion.q_sample(x0.clone(), t.clone(), noise);
    let masked = draws.masked[range].to_vec();
    let conditions = MotionConditions {
        past_motion: batch.past,
        trajectory: batch.trajectory,
        speech: batch.speech,
        partner_motion: batch.partner_past,
        partner_speech: batch.partner_speech,
        partner_masked: Some(Tensor::from_data(TensorData::new(masked, [b]), device)),
        speech_masked: None,
    };
    let output = model.forward(x_t.clone(), t.clone(), &conditions)?;
    let x0_hat = diffusion.x0_from_output(x_t, output, t);
    let per_sample = (x0_hat.clone().detach() - x0.clone())
        .square()
        .reshape([b as i32, -1])
        .mean_dim(1)
        .reshape([b]);
    let sample = mse(x0_hat.clone(), x0.clone());
    let diff = mse(frame_differences(x0_hat), frame_differences(x0));
    Ok(Objective {
        total: sample.clone() + diff.clone().mul_scalar(0.5),
        terms: vec![("mse", sample), ("diff", diff)],
        per_sample,
    })
}

/// A motion denoiser, its EMA and AdamW, and the synthetic batch it trains on.
pub struct TrainStepBench {
    trained: Trained<MotionDenoiser>,
    config: ExperimentConfig,
    diffusion: Diffusion,
    loss: MotionLoss,
    kind: BenchLoss,
    items: Vec<WindowItem>,
    devices: Vec<Device>,
    step: u64,
}

impl TrainStepBench {
    /// The model of `config` (seeded from `experiment.seed`) on `device` (an autodiff device),
    /// with `batch` synthetic windows of the config's window size.
    pub fn new(
        config: &ExperimentConfig,
        batch: usize,
        kind: BenchLoss,
        device: &Device,
    ) -> Result<Self, TrainError> {
        let seed = config.experiment.seed;
        let model = init_seeded(device, backend_seed(seed, Stream::Init, 0), || {
            config.motion().init(device)
        })?;
        let loss = MotionLoss::from_skeleton(config.loss.clone(), &Skeleton::mixamo())?;
        let (p, f) = (config.data.window.past, config.data.window.future);
        Ok(TrainStepBench {
            trained: Trained::new(model, &config.train),
            config: config.clone(),
            diffusion: config.diffusion.init()?,
            loss,
            kind,
            items: synthetic_items(batch, p, f, seed),
            devices: vec![device.clone()],
            step: 0,
        })
    }

    /// The model being trained.
    pub fn model(&self) -> &MotionDenoiser {
        &self.trained.model
    }

    /// One optimiser step over the whole batch at the config's peak learning rate.
    pub fn step(&mut self) -> Result<StepStats, TrainError> {
        let (config, step) = (&self.config, self.step);
        let seed = config.experiment.seed;
        let batch = self.items.len();
        let draws = Draws::draw(
            batch,
            Draws::motion_values(config.data.window.future),
            1,
            config.diffusion.steps,
            config.train.partner_mask_probability,
            &mut stream_rng(seed, Stream::Noise, step),
            &mut stream_rng(seed, Stream::Mask, step),
        );
        let (diffusion, loss, items, kind) = (&self.diffusion, &self.loss, &self.items, self.kind);
        let stats = self.trained.step(
            step,
            batch,
            &self.devices,
            config.train.lr,
            &config.train,
            "motion",
            |shard| backend_seed(seed, Stream::Dropout, step * 64 + shard as u64),
            |model, range, device| {
                Ok(match kind {
                    BenchLoss::Dyad => {
                        motion_objective(model, diffusion, loss, items, &draws, range, device)?
                    }
                    BenchLoss::Anchor => {
                        anchor_objective(model, diffusion, items, &draws, range, device)?
                    }
                })
            },
        )?;
        self.step += 1;
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_model::TransformerConfig;

    fn tiny() -> ExperimentConfig {
        let mut cfg = ExperimentConfig::default();
        cfg.model.transformer = TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        };
        cfg.model.token_vocab = 8;
        (cfg.data.window.past, cfg.data.window.future) = (2, 3);
        cfg
    }

    #[test]
    fn the_anchor_loss_is_the_hand_computed_sum_of_its_two_terms() {
        // x = [[0, 1, 3]], y = [[0, 0, 0]] (one feature): MSE = (0 + 1 + 9) / 3, the
        // differences (1, 2) against (0, 0): (1 + 4) / 2; total 10/3 + 0.5 * 5/2.
        let device = Device::flex();
        let x = Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 1.0, 3.0], [1, 3, 1]), &device);
        let y = Tensor::<3>::zeros([1, 3, 1], &device);
        let sample: f32 = mse(x.clone(), y.clone()).into_scalar();
        let diff: f32 = mse(frame_differences(x), frame_differences(y)).into_scalar();
        assert!((sample - 10.0 / 3.0).abs() < 1e-6, "{sample}");
        assert!((diff - 2.5).abs() < 1e-6, "{diff}");
    }

    #[test]
    fn both_losses_train_and_the_anchor_terms_are_its_total() {
        let device = Device::flex().autodiff();
        for kind in [BenchLoss::Dyad, BenchLoss::Anchor] {
            let mut bench = TrainStepBench::new(&tiny(), 4, kind, &device).unwrap();
            let first = bench.step().unwrap();
            let second = bench.step().unwrap();
            assert!(first.total.is_finite() && second.total.is_finite());
            assert_eq!(first.per_sample.len(), 4);
            let names: Vec<&str> = first.terms.iter().map(|(n, _)| *n).collect();
            match kind {
                BenchLoss::Anchor => {
                    assert_eq!(names, ["mse", "diff"]);
                    let sum = first.terms[0].1 + 0.5 * first.terms[1].1;
                    assert!((first.total - sum).abs() < 1e-5 * sum, "{first:?}");
                }
                BenchLoss::Dyad => assert!(names.contains(&"pos"), "{names:?}"),
            }
        }
    }
}
