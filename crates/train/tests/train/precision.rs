//! `train.precision` (mixed precision, f32 master weights) on Flex, which computes in f16 and
//! bf16 too, so the GPU training path's numerics are tested without a GPU: from the same
//! initial weights and draws, each precision's first training loss differs from f32's only by
//! its rounding, training moves the weights as f32 does, and the weights written to the
//! checkpoint are f32 values (a bf16 master could only hold numbers whose low 16 bits are 0).

use dyad_model::MotionDenoiser;
use dyad_train::checkpoint;
use dyad_train::logging::read_jsonl;
use dyad_train::seeding::{Stream, backend_seed, init_seeded};
use dyad_train::{Silent, TrainOptions, train};

use crate::common::{max_diff, tiny, weights};

/// Trains 3 steps at `precision`: the logged motion losses per step and the final weights.
fn run(dir: &std::path::Path, precision: &str) -> (Vec<f64>, Vec<Vec<f32>>) {
    let p = format!("train.precision=\"{precision}\"");
    let (cfg, source) = tiny(&[
        "train.max_steps=3",
        "train.validate_every=3",
        "train.checkpoint_every=3",
        "train.log_every=1",
        "train.warmup_steps=0",
        "train.lr=0.0002",
        "model.transformer.dropout=0.0",
        "trajectory.transformer.dropout=0.0",
        &p,
    ]);
    let run = dir.join(precision);
    let summary = train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap();
    assert!(summary.validations.iter().all(|(_, l)| l.is_finite()));
    let losses = read_jsonl(&run.join("log.jsonl"))
        .unwrap()
        .iter()
        .filter(|r| r["kind"] == "train")
        .map(|r| r["motion/loss"].as_f64().unwrap())
        .collect();
    let ck = checkpoint::latest(&run).0.unwrap();
    let device = burn::tensor::Device::flex();
    let m = init_seeded(&device, 0, || cfg.motion().init(&device)).unwrap();
    let m: MotionDenoiser = ck.module("motion", m).unwrap();
    (losses, weights(&m))
}

#[test]
fn bf16_and_f16_train_close_to_f32_on_f32_master_weights() {
    let dir = tempfile::tempdir().unwrap();
    let (f32_losses, f32_weights) = run(dir.path(), "f32");
    let (cfg, _) = tiny(&[]);
    let device = burn::tensor::Device::flex();
    let seed = backend_seed(cfg.experiment.seed, Stream::Init, 0);
    let init = weights(&init_seeded(&device, seed, || cfg.motion().init(&device)).unwrap());
    let moved = max_diff(&f32_weights, &init);
    assert!(moved > 1e-5, "f32 training moved the weights ({moved})");
    // Step 1 sees the same weights and batch in every precision: only the rounding of the
    // forward pass differs (bf16 keeps 8 significant bits, f16 11; the loss is a mean over
    // thousands of values, so its relative error is far below one rounding step).
    for (precision, first_step_tolerance) in [("bf16", 2e-2), ("f16", 5e-3)] {
        let (losses, trained) = run(dir.path(), precision);
        assert_eq!(losses.len(), 3, "{precision}: one loss per step");
        let rel = (losses[0] - f32_losses[0]).abs() / f32_losses[0];
        assert!(
            rel < first_step_tolerance,
            "{precision}: step-1 loss {} vs f32 {} (relative {rel})",
            losses[0],
            f32_losses[0]
        );
        assert!(
            losses.iter().all(|l| l.is_finite()),
            "{precision}: {losses:?}"
        );
        // The updates are applied to f32 weights: training moves them about as far as in f32
        // (AdamW's steps are about lr each, far below bf16's spacing near these weights).
        let moved_here = max_diff(&trained, &init);
        assert!(
            moved_here > 0.5 * moved && moved_here < 2.0 * moved,
            "{precision}: weights moved {moved_here}, f32 run {moved}"
        );
        let values: Vec<f32> = trained.iter().flatten().copied().collect();
        let bf16_exact = values.iter().filter(|v| v.to_bits() & 0xFFFF == 0).count();
        assert!(
            bf16_exact * 100 < values.len(),
            "{precision}: {bf16_exact} of {} stored weights are bf16 numbers: the master weights are not f32",
            values.len()
        );
    }
}
