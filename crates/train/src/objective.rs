//! The two training objectives: the motion denoiser's diffusion loss (SPEC 4.2, 4.3, 4.5) and
//! the trajectory model's (SPEC 4.4).
//!
//! In: window items, the random draws of one step for the whole batch ([`Draws`], from the
//! run's keyed streams), and a range of the batch (one
//! device's shard). Out: an [`Objective`]: the weighted total, every named term, and the
//! per-sample L_samp (for per-source and per-diffusion-step logging). Draws are made for the
//! whole batch and sliced, so splitting a batch over devices changes nothing but float
//! summation order.

use std::ops::Range;

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use dyad_data::dataset::WindowItem;
use dyad_data::layout::{MOTION_DIM, TRAJ_DIM};
use dyad_model::{
    Diffusion, ModelError, MotionConditions, MotionDenoiser, MotionLoss, TrajectoryConditions,
    TrajectoryModel, noise, trajectory_loss,
};
use rand::{Rng, RngExt};

use crate::batch::{MotionBatch, TrajectoryBatch};

/// One shard's loss.
#[derive(Debug, Clone)]
pub struct Objective {
    /// The weighted total `[1]`.
    pub total: Tensor<1>,
    /// Named unweighted terms `[1]` each (zero-weight terms absent).
    pub terms: Vec<(&'static str, Tensor<1>)>,
    /// Per-sample MSE of the prediction `[shard]` (detached).
    pub per_sample: Tensor<1>,
}

impl Objective {
    /// The weighted total and the computed (non-zero-weight) terms of a motion loss.
    pub(crate) fn from_loss(terms: dyad_model::LossTerms, per_sample: Tensor<1>) -> Objective {
        Objective {
            total: terms.total,
            terms: terms
                .terms
                .into_iter()
                .filter_map(|term| term.value.map(|v| (term.name, v)))
                .collect(),
            per_sample,
        }
    }
}

/// The random draws of one step for a whole batch: diffusion steps, noise, and masks (the
/// partner per sample for the motion model, the two targets per sample for G_traj).
#[derive(Debug, Clone)]
pub struct Draws {
    /// Diffusion step per sample.
    pub steps: Vec<i64>,
    /// Standard normal noise, `values` per sample, flattened.
    pub noise: Vec<f32>,
    /// `masks` per sample: true = replaced by the null token.
    pub masked: Vec<bool>,
    /// Motion model only, one per sample: true = both speech groups replaced by their null
    /// tokens (audio off). Empty when speech masking is off (no draws are made, so the other
    /// draws are those of a run without it).
    pub speech_masked: Vec<bool>,
    /// Motion model only: the noise added to the own past motion (model space, already
    /// scaled by `train.past_noise`), `[P, 395]` per sample, flattened. Empty when the past
    /// noise is off (nothing drawn).
    pub past_noise: Vec<f32>,
}

impl Draws {
    /// Steps and noise from `noise_rng`, masks (probability `p_mask` each) from `mask_rng`.
    pub fn draw(
        batch: usize,
        values: usize,
        masks: usize,
        steps: usize,
        p_mask: f64,
        noise_rng: &mut impl Rng,
        mask_rng: &mut impl Rng,
    ) -> Draws {
        let t = (0..batch)
            .map(|_| noise_rng.random_range(0..steps as i64))
            .collect();
        let noise = noise::standard_normal(noise_rng, batch * values);
        let masked = (0..batch * masks)
            .map(|_| mask_rng.random_bool(p_mask))
            .collect();
        Draws {
            steps: t,
            noise,
            masked,
            speech_masked: Vec::new(),
            past_noise: Vec::new(),
        }
    }

    /// Adds the speech masks (probability `p_speech` per sample, from `mask_rng` after the
    /// other masks); nothing is drawn when `p_speech` is 0.
    pub fn with_speech_masks(mut self, p_speech: f64, mask_rng: &mut impl Rng) -> Draws {
        if p_speech > 0.0 {
            let batch = self.steps.len();
            self.speech_masked = (0..batch).map(|_| mask_rng.random_bool(p_speech)).collect();
        }
        self
    }

    /// Adds the past-motion noise: `values` standard normals per sample from `rng`, times
    /// `std`; nothing is drawn when `std` is 0.
    pub fn with_past_noise(mut self, std: f64, values: usize, rng: &mut impl Rng) -> Draws {
        if std > 0.0 {
            let batch = self.steps.len();
            self.past_noise = noise::standard_normal(rng, batch * values)
                .into_iter()
                .map(|z| z * std as f32)
                .collect();
        }
        self
    }

    /// Fixed draws for validation: step `(offset + i) % steps` for sample i, seeded noise,
    /// nothing masked.
    pub fn validation(
        batch: usize,
        values: usize,
        masks: usize,
        steps: usize,
        offset: usize,
        rng: &mut impl Rng,
    ) -> Draws {
        Draws {
            steps: (0..batch).map(|i| ((offset + i) % steps) as i64).collect(),
            noise: noise::standard_normal(rng, batch * values),
            masked: vec![false; batch * masks],
            speech_masked: Vec::new(),
            past_noise: Vec::new(),
        }
    }

    /// Noise values per sample of the motion model (`[F, 395]`).
    pub fn motion_values(future: usize) -> usize {
        future * MOTION_DIM
    }

    /// Noise values per sample of the trajectory model (`[F, 16]`).
    pub fn trajectory_values(future: usize) -> usize {
        future * 2 * TRAJ_DIM
    }
}

fn int1(v: &[i64], device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
}

fn bool_tensor<const D: usize>(v: &[bool], shape: [usize; D], device: &Device) -> Tensor<D, Bool> {
    Tensor::from_data(TensorData::new(v.to_vec(), shape), device)
}

/// `x0[range]` noised to `x_t` at the drawn steps with the drawn noise of `range`.
///
/// # Shapes
/// - x0: `[shard, frames, features]`; output `x_t` the same, steps `[shard]`
fn noised(
    diffusion: &Diffusion,
    x0: Tensor<3>,
    draws: &Draws,
    range: Range<usize>,
    device: &Device,
) -> (Tensor<3>, Tensor<1, Int>) {
    let [b, f, w] = x0.dims();
    let per = f * w;
    let noise = Tensor::from_data(
        TensorData::new(
            draws.noise[range.start * per..range.end * per].to_vec(),
            [b, f, w],
        ),
        device,
    );
    let t = int1(&draws.steps[range], device);
    (diffusion.q_sample(x0, t.clone(), noise), t)
}

/// Per-sample mean squared error `[batch]`, detached.
fn per_sample_mse(pred: Tensor<3>, target: Tensor<3>) -> Tensor<1> {
    let b = target.dims()[0];
    (pred.detach() - target)
        .square()
        .reshape([b as i32, -1])
        .mean_dim(1)
        .reshape([b])
}

/// The motion denoiser's loss on `items[range]`: map x0 into the model's space, noise it to
/// x_t at the drawn steps, predict x0 with the partner (and the speech) masked where drawn,
/// and weigh the named terms (L_samp in the model's space, the FK terms on raw features).
///
/// # Shapes
/// - the items' future `[F, 395]`, past `[P, 395]`; the draws for the whole batch
pub fn motion_objective(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    loss: &MotionLoss,
    items: &[WindowItem],
    draws: &Draws,
    range: Range<usize>,
    device: &Device,
) -> Result<Objective, ModelError> {
    let batch = MotionBatch::new(&items[range.clone()], device);
    let b = batch.len();
    // The diffusion runs in the model's space (standardised features of a standardised model).
    let target = model.to_model_space(batch.future.clone());
    let (x_t, t) = noised(diffusion, target.clone(), draws, range.clone(), device);
    let speech_masked = (!draws.speech_masked.is_empty())
        .then(|| bool_tensor(&draws.speech_masked[range.clone()], [b], device));
    let conditions = MotionConditions {
        past_motion: noisy_past(model, batch.past.clone(), draws, range.clone(), device),
        trajectory: batch.trajectory,
        speech: batch.speech,
        partner_motion: batch.partner_past,
        partner_speech: batch.partner_speech,
        partner_masked: Some(bool_tensor(&draws.masked[range], [b], device)),
        speech_masked,
    };
    // The network's output read as x0 as the sampler reads it (preconditioning, band limit).
    let output = model.forward(x_t.clone(), t.clone(), &conditions)?;
    let x0 = diffusion.x0_from_output(x_t, output, t);
    let per_sample = per_sample_mse(x0.clone(), target.clone());
    let raw = model.from_model_space(x0.clone());
    // L_smo compares the first frame with the row it continues from: the last past row, or the
    // real one behind a rest start's T-pose.
    let terms = loss.forward_in_space(x0, target, raw, batch.future, batch.continues_from)?;
    Ok(Objective::from_loss(terms, per_sample))
}

/// The own past motion with the drawn noise added in the model's space (`train.past_noise`:
/// the past a trained model gets at run time is its own output, not the data's); the past
/// itself when no noise was drawn.
///
/// # Shapes
/// - past, output: `[batch, P, 395]`
fn noisy_past(
    model: &MotionDenoiser,
    past: Tensor<3>,
    draws: &Draws,
    range: Range<usize>,
    device: &Device,
) -> Tensor<3> {
    if draws.past_noise.is_empty() {
        return past;
    }
    let [b, p, w] = past.dims();
    let per = p * w;
    let noise = Tensor::<3>::from_data(
        TensorData::new(
            draws.past_noise[range.start * per..range.end * per].to_vec(),
            [b, p, w],
        ),
        device,
    );
    model.from_model_space(model.to_model_space(past) + noise)
}

/// The trajectory model's loss on `items[range]` (both persons, MSE each).
///
/// # Panics
/// If an item has no real partner: the trainer hands this only two-person windows
/// ([`crate::training_data::paired`]); a single-person window would teach G_traj pairs that stand on one
/// spot with identical speech.
///
/// # Shapes
/// - the items' pair trajectories `[P, 16]` and `[F, 16]`; the draws for the whole batch
pub fn trajectory_objective(
    model: &TrajectoryModel,
    diffusion: &Diffusion,
    items: &[WindowItem],
    draws: &Draws,
    range: Range<usize>,
    device: &Device,
) -> Result<Objective, ModelError> {
    assert!(
        items[range.clone()].iter().all(|i| i.has_partner),
        "the trajectory objective is given two-person windows only (training_data::paired)"
    );
    let batch = TrajectoryBatch::new(&items[range.clone()], device);
    let b = batch.future.dims()[0];
    // The diffusion runs in the model's space (standardised paths of a standardised model).
    let target = model.to_model_space(batch.future);
    let (x_t, t) = noised(diffusion, target.clone(), draws, range.clone(), device);
    let conditions = TrajectoryConditions {
        past: batch.past,
        speech: batch.speech,
        activity: batch.activity,
        target: batch.target,
        target_masked: Some(bool_tensor(
            &draws.masked[2 * range.start..2 * range.end],
            [b, 2],
            device,
        )),
        anchor: model.has_anchor().then_some(batch.anchor),
    };
    let output = model.forward(x_t.clone(), t.clone(), &conditions)?;
    let x0 = diffusion.x0_from_output(x_t, output, t);
    let per_sample = per_sample_mse(x0.clone(), target.clone());
    let l = trajectory_loss(x0, target)?;
    Ok(Objective {
        total: l.total,
        terms: vec![("traj_a", l.person_a), ("traj_b", l.person_b)],
        per_sample,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    #[should_panic(expected = "two-person windows only")]
    fn single_person_windows_never_reach_the_trajectory_model() {
        let device = Device::flex();
        let config = dyad_model::TrajectoryModelConfig {
            transformer: dyad_model::TransformerConfig {
                d_model: 16,
                n_heads: 2,
                n_layers: 1,
                d_ff: 32,
                dropout: 0.0,
            },
            past_frames: 2,
            future_frames: 3,
            token_vocab: 8,
            ..Default::default()
        };
        let model = config.init(&device).unwrap();
        let diffusion = dyad_model::DiffusionConfig::default().init().unwrap();
        let mut single = crate::batch::tests::item(2, 3, 0.0);
        single.has_partner = false;
        let items = vec![crate::batch::tests::item(2, 3, 1.0), single];
        // What the trainer does: only the pairs go through.
        let pairs = crate::training_data::paired(&items);
        assert_eq!(pairs.len(), 1);
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(2));
        let draws = Draws::draw(2, Draws::trajectory_values(3), 2, 8, 0.5, &mut a, &mut b);
        trajectory_objective(&model, &diffusion, &pairs, &draws, 0..1, &device).unwrap();
        // The unfiltered batch is refused.
        let _ = trajectory_objective(&model, &diffusion, &items, &draws, 0..2, &device);
    }

    /// A tiny motion denoiser (P = 2, F = 3), its diffusion and dyad's loss.
    fn tiny_motion(device: &Device) -> (MotionDenoiser, Diffusion, MotionLoss) {
        let mut cfg = crate::ExperimentConfig::default();
        cfg.model.transformer = dyad_model::TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        };
        cfg.model.token_vocab = 8;
        (cfg.data.window.past, cfg.data.window.future) = (2, 3);
        let loss =
            MotionLoss::from_skeleton(cfg.loss.clone(), &dyad_data::skeleton::Skeleton::mixamo())
                .unwrap();
        (
            cfg.motion().init(device).unwrap(),
            cfg.diffusion.init().unwrap(),
            loss,
        )
    }

    #[test]
    fn the_smoothness_term_continues_from_the_items_continues_from_row() {
        let device = Device::flex();
        let (model, diffusion, loss) = tiny_motion(&device);
        let rest = dyad_data::dataset::rest_start::rest_row(1.0, 0.0, 0.0, 0.0);
        let mut item = crate::batch::tests::item(2, 3, 0.0);
        (item.future, item.past, item.partner_past) =
            (rest.repeat(3), rest.repeat(2), rest.repeat(2));
        item.continues_from = rest.clone();
        let mut moved = item.clone();
        // The row behind a rest start: somewhere else than the (T-pose) past, far enough that
        // the first predicted frame is nearer the original row whatever the model's random
        // initial weights predict (with 0.5 m a prediction more than 0.25 m along the shift
        // made the term smaller: 8 of 20 runs of this test alone failed).
        moved.continues_from[dyad_data::layout::ROOT.start] += 100.0;
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(2));
        let draws = Draws::draw(1, Draws::motion_values(3), 1, 8, 0.0, &mut a, &mut b);
        let terms = |it: &WindowItem| -> Vec<(&'static str, f32)> {
            motion_objective(
                &model,
                &diffusion,
                &loss,
                std::slice::from_ref(it),
                &draws,
                0..1,
                &device,
            )
            .unwrap()
            .terms
            .into_iter()
            .map(|(n, v)| (n, v.into_scalar()))
            .collect()
        };
        let (x, y) = (terms(&item), terms(&moved));
        for ((name, u), (_, v)) in x.iter().zip(&y) {
            if *name == "smo" {
                assert!(v > u, "smo reads continues_from: {u} -> {v}");
            } else {
                assert_eq!(u, v, "{name} does not read it");
            }
        }
        assert!(x.iter().any(|(n, _)| *n == "smo"));
    }

    #[test]
    fn the_past_noise_reaches_the_past_and_only_the_past() {
        let device = Device::flex();
        let (model, diffusion, loss) = tiny_motion(&device);
        let items = vec![crate::batch::tests::item(2, 3, 0.0)];
        let draws = |std: f64| {
            let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(2));
            Draws::draw(1, Draws::motion_values(3), 1, 8, 0.0, &mut a, &mut b).with_past_noise(
                std,
                2 * MOTION_DIM,
                &mut ChaCha8Rng::seed_from_u64(3),
            )
        };
        let (clean, noisy) = (draws(0.0), draws(0.5));
        assert!(clean.past_noise.is_empty(), "nothing drawn at 0");
        assert_eq!(noisy.past_noise.len(), 2 * MOTION_DIM);
        // The same diffusion draws either way: only the past differs.
        assert_eq!((&clean.steps, &clean.noise), (&noisy.steps, &noisy.noise));
        let rms = (noisy.past_noise.iter().map(|v| v * v).sum::<f32>()
            / noisy.past_noise.len() as f32)
            .sqrt();
        assert!((rms - 0.5).abs() < 0.05, "{rms}");
        let total = |d: &Draws| {
            motion_objective(&model, &diffusion, &loss, &items, d, 0..1, &device)
                .unwrap()
                .total
                .into_scalar::<f32>()
        };
        assert_ne!(
            total(&clean),
            total(&noisy),
            "the past noise reached the model"
        );
    }

    #[test]
    fn draws_have_the_batch_shape_and_mask_rate() {
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(2));
        let d = Draws::draw(2000, Draws::motion_values(3), 1, 8, 0.15, &mut a, &mut b);
        assert_eq!(d.noise.len(), 2000 * 3 * MOTION_DIM);
        assert!(d.steps.iter().all(|&t| (0..8).contains(&t)));
        let rate = d.masked.iter().filter(|&&m| m).count() as f64 / 2000.0;
        // Binomial(2000, 0.15): sd 0.008.
        assert!((rate - 0.15).abs() < 0.03, "{rate}");
        let v = Draws::validation(10, Draws::trajectory_values(3), 2, 8, 4, &mut a);
        assert_eq!(v.steps[..5], [4, 5, 6, 7, 0]);
        assert_eq!((v.noise.len(), v.masked.len()), (10 * 3 * 16, 20));
        assert!(v.masked.iter().all(|&m| !m));
    }
}
