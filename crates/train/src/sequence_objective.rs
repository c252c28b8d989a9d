//! The sequence-level baselines' diffusion loss (LDA-single, LDA-dual; `dyad_model::sequence`).
//!
//! In: window items (only their F future frames and speech are read: a sequence model has no
//! past), the step's [`Draws`] (steps, noise of `F x 395 x persons` values per sample, one
//! partner mask per sample that LDA-dual applies to B's speech), the random position offsets
//! of the batch ([`draw_offsets`], from the run's `Position` stream), and a range of the batch.
//! Out: an [`Objective`] with the same named terms as the motion denoiser's: LDA-dual's
//! prediction `[b, F, 790]` is split into its two persons `[2b, F, 395]` for the loss, so every
//! term (FK positions, velocities, foot contacts) is computed per person and averaged.

use std::ops::Range;

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use dyad_data::dataset::WindowItem;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM};
use dyad_model::{
    Diffusion, ModelError, MotionDenoiser, MotionDenoiserConfig, MotionLoss, SequenceConditions,
};
use rand::{Rng, RngExt};

use crate::batch::stack;
use crate::objective::{Draws, Objective, motion_objective};

/// Noise values per sample of the motion model of `config` over `future` frames: the window
/// model's `F x 395`, a sequence model's `F x 395 x persons`.
pub fn denoiser_values(config: &MotionDenoiserConfig, future: usize) -> usize {
    if config.architecture.is_sequence() {
        sequence_values(future, config.architecture.persons())
    } else {
        Draws::motion_values(future)
    }
}

/// The motion model's objective for its architecture: [`motion_objective`] for the
/// auto-regressive window model, [`sequence_objective`] for the LDA baselines (`offsets` per
/// sample of the whole batch; empty = all 0, as in validation and generation).
#[allow(clippy::too_many_arguments)]
pub fn denoiser_objective(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    loss: &MotionLoss,
    items: &[WindowItem],
    draws: &Draws,
    offsets: &[usize],
    range: Range<usize>,
    device: &Device,
) -> Result<Objective, ModelError> {
    if !model.config.architecture.is_sequence() {
        return motion_objective(model, diffusion, loss, items, draws, range, device);
    }
    let zeros = vec![0; items.len()];
    let offsets = if offsets.is_empty() { &zeros } else { offsets };
    sequence_objective(
        model,
        diffusion,
        loss,
        items,
        (draws, offsets),
        range,
        device,
    )
}

/// Noise values per sample of a sequence model over `frames` frames of `persons` persons.
pub fn sequence_values(frames: usize, persons: usize) -> usize {
    frames * MOTION_DIM * persons
}

/// Random first-frame positions in `0..max_offset`, one per sample.
pub fn draw_offsets(batch: usize, max_offset: usize, rng: &mut impl Rng) -> Vec<usize> {
    (0..batch)
        .map(|_| rng.random_range(0..max_offset.max(1)))
        .collect()
}

fn tensor(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// A two-person sequence `[b, F, 790]` as its persons `[2b, F, 395]` (sample k's A at row 2k,
/// its B at 2k + 1).
///
/// # Shapes
/// - x: `[batch, frames, 2 * 395]`; output `[2 * batch, frames, 395]`
pub fn split_persons(x: Tensor<3>) -> Tensor<3> {
    let [b, f, _] = x.dims();
    x.reshape([b, f, 2, MOTION_DIM])
        .swap_dims(1, 2)
        .reshape([2 * b, f, MOTION_DIM])
}

/// The sequence model's loss on `items[range]`: noise the target sequence to x_t at the drawn
/// steps, predict x0 from the speech (LDA-dual: B's speech masked where drawn), and weigh the
/// named terms per person.
///
/// # Shapes
/// - the items' future `[F, 395]` (LDA-dual also partner_future), speech `[F, 29]`
pub fn sequence_objective(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    loss: &MotionLoss,
    items: &[WindowItem],
    (draws, offsets): (&Draws, &[usize]),
    range: Range<usize>,
    device: &Device,
) -> Result<Objective, ModelError> {
    let persons = model.config.architecture.persons();
    let shard = &items[range.clone()];
    let b = shard.len();
    let f = shard[0].future.len() / MOTION_DIM;
    let p = shard[0].past.len() / MOTION_DIM;
    let future = stack(shard, f, MOTION_DIM, |i| &i.future, device);
    let past = stack(shard, p, MOTION_DIM, |i| &i.past, device);
    let speech = stack(shard, f, SPEECH_DIM, |i| &i.speech, device);
    let (x0, past, partner_speech) = if persons == 2 {
        assert!(
            shard.iter().all(|i| i.has_partner),
            "LDA-dual is given two-person windows only (the config requires clips = \"pairs\")"
        );
        let partner_future = stack(shard, f, MOTION_DIM, |i| &i.partner_future, device);
        let partner_past = stack(shard, p, MOTION_DIM, |i| &i.partner_past, device);
        (
            Tensor::cat(vec![future, partner_future], 2),
            Tensor::stack::<4>(vec![past, partner_past], 1).reshape([2 * b, p, MOTION_DIM]),
            Some(stack(shard, f, SPEECH_DIM, |i| &i.partner_speech, device)),
        )
    } else {
        (future, past, None)
    };
    let width = MOTION_DIM * persons;
    let per = f * width;
    let noise = tensor(
        draws.noise[range.start * per..range.end * per].to_vec(),
        [b, f, width],
        device,
    );
    let t = Tensor::<1, Int>::from_data(
        TensorData::new(draws.steps[range.clone()].to_vec(), [b]),
        device,
    );
    let x_t = diffusion.q_sample(x0.clone(), t.clone(), noise);
    let masked = Tensor::<1, Bool>::from_data(
        TensorData::new(draws.masked[range.clone()].to_vec(), [b]),
        device,
    );
    let conditions = SequenceConditions {
        speech,
        partner_masked: partner_speech.as_ref().map(|_| masked),
        partner_speech,
        offsets: offsets[range].to_vec(),
    };
    let output = model.forward_sequence(x_t.clone(), t.clone(), &conditions)?;
    let prediction = diffusion.x0_from_output(x_t, output, t);
    let per_sample = (prediction.clone().detach() - x0.clone())
        .square()
        .reshape([b as i32, -1])
        .mean_dim(1)
        .reshape([b]);
    let (prediction, target) = if persons == 2 {
        (split_persons(prediction), split_persons(x0))
    } else {
        (prediction, x0)
    };
    let terms = loss.forward(prediction, target, past)?;
    Ok(Objective::from_loss(terms, per_sample))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn persons_split_sample_by_sample() {
        let device = Device::flex();
        // Sample k, frame j, person q, feature c holds 1000 k + 100 j + 10 q + (c % 10).
        let (b, f) = (2, 3);
        let values: Vec<f32> = (0..b)
            .flat_map(|k| {
                (0..f).flat_map(move |j| {
                    (0..2).flat_map(move |q| {
                        (0..MOTION_DIM).map(move |c| (1000 * k + 100 * j + 10 * q + c % 10) as f32)
                    })
                })
            })
            .collect();
        let split: Vec<f32> = split_persons(tensor(values, [b, f, 2 * MOTION_DIM], &device))
            .into_data()
            .try_to_vec()
            .unwrap();
        let at = |row: usize, j: usize, c: usize| split[(row * f + j) * MOTION_DIM + c];
        assert_eq!(at(0, 0, 0), 0.0);
        assert_eq!(at(1, 0, 3), 13.0, "row 1 = sample 0, person B");
        assert_eq!(at(2, 2, 0), 1200.0, "row 2 = sample 1, person A");
        assert_eq!(at(3, 1, 9), 1119.0);
    }

    #[test]
    fn offsets_stay_in_range() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let o = draw_offsets(500, 40, &mut rng);
        assert!(o.iter().all(|&x| x < 40));
        assert!(o.iter().any(|&x| x > 30) && o.iter().any(|&x| x < 10));
        assert_eq!(draw_offsets(3, 1, &mut rng), vec![0, 0, 0]);
    }
}
