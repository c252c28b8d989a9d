//! Collation: window items (CPU, `dyad-data`) -> the models' input tensors on a device.
//!
//! In: `&[WindowItem]` (one batch or one device's shard of it). Out: [`MotionBatch`] (the
//! denoiser's target and conditions, SPEC 4.1) and [`TrajectoryBatch`] (G_traj's target and
//! conditions, SPEC 4.4), every tensor `[batch, frames, features]`. Masks are not drawn here:
//! the training step draws them from the run's seeded streams.

use burn::tensor::{Device, Tensor, TensorData};
use dyad_data::dataset::WindowItem;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM, TRAJ_POS};

/// Stacks one field of every item into `[batch, rows, width]`.
pub(crate) fn stack(
    items: &[WindowItem],
    rows: usize,
    width: usize,
    field: impl Fn(&WindowItem) -> &[f32],
    device: &Device,
) -> Tensor<3> {
    let mut data = Vec::with_capacity(items.len() * rows * width);
    for item in items {
        let values = field(item);
        assert_eq!(
            values.len(),
            rows * width,
            "window items of one batch share P and F (the window config)"
        );
        data.extend_from_slice(values);
    }
    Tensor::from_data(TensorData::new(data, [items.len(), rows, width]), device)
}

/// The motion denoiser's batch.
#[derive(Debug, Clone)]
pub struct MotionBatch {
    /// Self's future motion x0 `[batch, F, 395]`.
    pub future: Tensor<3>,
    /// Self's past motion `[batch, P, 395]`.
    pub past: Tensor<3>,
    /// The row the first future frame continues from `[batch, 1, 395]` (`[batch, 0, 395]`
    /// when P = 0): the smoothness loss's reference (`WindowItem::continues_from`).
    pub continues_from: Tensor<3>,
    /// Self's future trajectory `[batch, F, 8]`.
    pub trajectory: Tensor<3>,
    /// Self's future speech `[batch, F, 29]`.
    pub speech: Tensor<3>,
    /// Partner past motion `[batch, P, 395]`.
    pub partner_past: Tensor<3>,
    /// Partner future speech `[batch, F, 29]`.
    pub partner_speech: Tensor<3>,
}

impl MotionBatch {
    /// Stacks `items` (P and F from the items themselves).
    pub fn new(items: &[WindowItem], device: &Device) -> MotionBatch {
        let f = items[0].future.len() / MOTION_DIM;
        let p = items[0].past.len() / MOTION_DIM;
        MotionBatch {
            future: stack(items, f, MOTION_DIM, |i| &i.future, device),
            past: stack(items, p, MOTION_DIM, |i| &i.past, device),
            continues_from: stack(items, p.min(1), MOTION_DIM, |i| &i.continues_from, device),
            trajectory: stack(items, f, TRAJ_DIM, |i| &i.trajectory, device),
            speech: stack(items, f, SPEECH_DIM, |i| &i.speech, device),
            partner_past: stack(items, p, MOTION_DIM, |i| &i.partner_past, device),
            partner_speech: stack(items, f, SPEECH_DIM, |i| &i.partner_speech, device),
        }
    }

    /// Samples in the batch.
    pub fn len(&self) -> usize {
        self.future.dims()[0]
    }
}

/// The trajectory model's batch: both persons (self = A, partner = B).
#[derive(Debug, Clone)]
pub struct TrajectoryBatch {
    /// Both future trajectories x0 `[batch, F, 16]`.
    pub future: Tensor<3>,
    /// Past trajectories of A and B, each `[batch, P, 8]`.
    pub past: [Tensor<3>; 2],
    /// Future speech of A and B, each `[batch, F, 29]`.
    pub speech: [Tensor<3>; 2],
    /// Activity level `[batch]`.
    pub activity: Tensor<1>,
    /// Target planar positions: the last future frame of each person `[batch, 2, 2]`.
    pub target: Tensor<3>,
    /// Anchors of A and B (their clip's first path rows, window frame), each `[batch, 1, 8]`.
    pub anchor: [Tensor<3>; 2],
}

impl TrajectoryBatch {
    /// Stacks `items`.
    pub fn new(items: &[WindowItem], device: &Device) -> TrajectoryBatch {
        let f = items[0].pair_trajectory_future.len() / (2 * TRAJ_DIM);
        let p = items[0].pair_trajectory_past.len() / (2 * TRAJ_DIM);
        let past = stack(items, p, 2 * TRAJ_DIM, |i| &i.pair_trajectory_past, device);
        let b = items.len();
        let mut target = Vec::with_capacity(b * 4);
        for item in items {
            let last = &item.pair_trajectory_future[(f - 1) * 2 * TRAJ_DIM..];
            for person in 0..2 {
                target.extend_from_slice(
                    &last[person * TRAJ_DIM + TRAJ_POS.start..person * TRAJ_DIM + TRAJ_POS.end],
                );
            }
        }
        let activity: Vec<f32> = items.iter().map(|i| i.activity).collect();
        let anchor = stack(items, 1, 2 * TRAJ_DIM, |i| &i.pair_anchor, device);
        TrajectoryBatch {
            anchor: [
                anchor.clone().narrow(2, 0, TRAJ_DIM),
                anchor.narrow(2, TRAJ_DIM, TRAJ_DIM),
            ],
            future: stack(
                items,
                f,
                2 * TRAJ_DIM,
                |i| &i.pair_trajectory_future,
                device,
            ),
            past: [
                past.clone().narrow(2, 0, TRAJ_DIM),
                past.narrow(2, TRAJ_DIM, TRAJ_DIM),
            ],
            speech: [
                stack(items, f, SPEECH_DIM, |i| &i.speech, device),
                stack(items, f, SPEECH_DIM, |i| &i.partner_speech, device),
            ],
            activity: Tensor::from_data(TensorData::new(activity, [b]), device),
            target: Tensor::from_data(TensorData::new(target, [b, 2, 2]), device),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use dyad_data::dataset::{Normalisation, WindowItem};

    pub(crate) fn item(p: usize, f: usize, tag: f32) -> WindowItem {
        let mut pair_future = vec![0.0; f * 2 * TRAJ_DIM];
        for (k, v) in pair_future.iter_mut().enumerate() {
            *v = tag + k as f32;
        }
        WindowItem {
            future: vec![tag; f * MOTION_DIM],
            past: vec![tag + 1.0; p * MOTION_DIM],
            continues_from: vec![tag + 1.0; p.min(1) * MOTION_DIM],
            partner_past: vec![tag + 2.0; p * MOTION_DIM],
            partner_future: vec![tag + 6.0; f * MOTION_DIM],
            speech: vec![tag + 3.0; f * SPEECH_DIM],
            partner_speech: vec![tag + 4.0; f * SPEECH_DIM],
            trajectory: vec![tag + 5.0; f * TRAJ_DIM],
            pair_trajectory_past: (0..p * 2 * TRAJ_DIM).map(|k| (k % 16) as f32).collect(),
            pair_trajectory_future: pair_future,
            contacts: vec![0.0; f * 2],
            activity: tag,
            pair_anchor: (0..2 * TRAJ_DIM).map(|k| tag + 100.0 + k as f32).collect(),
            source: 0,
            has_partner: true,
            clip: 0,
            start: 0,
            normalisation: Normalisation::IDENTITY,
        }
    }

    #[test]
    fn motion_batch_stacks_fields_in_item_order() {
        let device = Device::flex();
        let b = MotionBatch::new(&[item(2, 3, 0.0), item(2, 3, 10.0)], &device);
        assert_eq!(b.future.dims(), [2, 3, MOTION_DIM]);
        assert_eq!(b.past.dims(), [2, 2, MOTION_DIM]);
        let speech: Vec<f32> = b.partner_speech.into_data().iter::<f32>().collect();
        assert_eq!((speech[0], speech[3 * SPEECH_DIM]), (4.0, 14.0));
    }

    #[test]
    fn trajectory_batch_splits_persons_and_takes_the_last_position_as_target() {
        let device = Device::flex();
        let b = TrajectoryBatch::new(&[item(2, 3, 0.0)], &device);
        let past_b: Vec<f32> = b.past[1].clone().into_data().iter::<f32>().collect();
        assert_eq!(&past_b[..3], &[8.0, 9.0, 10.0]);
        // Last future row starts at 2 * 16 = 32: A's x, z = 32, 33; B's x, z = 40, 41.
        let target: Vec<f32> = b.target.into_data().iter::<f32>().collect();
        assert_eq!(target, vec![32.0, 33.0, 40.0, 41.0]);
        let anchor_b: Vec<f32> = b.anchor[1].clone().into_data().iter::<f32>().collect();
        assert_eq!(b.anchor[0].dims(), [1, 1, TRAJ_DIM]);
        assert_eq!(anchor_b[0], 108.0);
    }
}
