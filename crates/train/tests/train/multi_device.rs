//! Data parallel over two Flex devices (Burn's `MultiGradientsParams` / `step_multi`) gives the
//! weights of one device with the same global batch, within float tolerance. Dropout is off
//! (two shards draw other masks than one whole batch), L_foot is off (it is a ratio of sums,
//! which each device takes over its own shard, as PyTorch's DDP does), and AdamW's epsilon is
//! large so that an update is proportional to its gradient: with a small epsilon, parameters
//! whose gradient is ~0 get updates of +-lr from float noise alone.

use dyad_model::MotionDenoiser;
use dyad_train::checkpoint;
use dyad_train::{Silent, TrainOptions, train};

use dyad_train::seeding::{Stream, init_seeded};

use crate::common::{max_diff, tiny, weights};

#[test]
fn two_flex_devices_match_one_with_the_same_global_batch() {
    let common = [
        "train.max_steps=5",
        "train.validate_every=5",
        "model.transformer.dropout=0.0",
        "trajectory.transformer.dropout=0.0",
        "train.batch_size=12",
        "loss.foot=0",
        "train.epsilon=1",
        "train.lr=0.05",
        "train.warmup_steps=0",
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut finals = Vec::new();
    for devices in [1, 2] {
        let mut extra = common.to_vec();
        let d = format!("train.devices={devices}");
        extra.push(&d);
        let (cfg, source) = tiny(&extra);
        let run = dir.path().join(format!("d{devices}"));
        train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap();
        let ck = checkpoint::latest(&run).0.unwrap();
        let device = burn::tensor::Device::flex();
        let m = init_seeded(&device, 0, || cfg.motion().init(&device)).unwrap();
        let m: MotionDenoiser = ck.module("motion", m).unwrap();
        finals.push(weights(&m));
    }
    let diff = max_diff(&finals[0], &finals[1]);
    let (cfg, _) = tiny(&[]);
    let device = burn::tensor::Device::flex();
    let init = weights(
        &init_seeded(
            &device,
            dyad_train::seeding::backend_seed(cfg.experiment.seed, Stream::Init, 0),
            || cfg.motion().init(&device),
        )
        .unwrap(),
    );
    let moved = max_diff(&finals[0], &init);
    // Only the summation order differs between the two runs.
    assert!(moved > 1e-3, "training moved the weights ({moved})");
    assert!(
        diff < 1e-3 * moved,
        "one vs two devices: max weight difference {diff} (training moved them by {moved})"
    );
}
