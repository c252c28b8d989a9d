//! A tiny run on the synthetic data: the validation loss falls, every log is written and the
//! TensorBoard event file parses.

use std::collections::BTreeSet;

use dyad_train::logging::{read_jsonl, read_scalars};
use dyad_train::{Silent, TrainOptions, train};

use crate::common::tiny;

#[test]
fn tiny_run_lowers_the_validation_loss_and_writes_every_log() {
    let (cfg, source) = tiny(&[
        "train.max_steps=80",
        "train.validate_every=20",
        "train.checkpoint_every=40",
        "train.log_every=10",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let summary = train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap();
    assert_eq!((summary.start_step, summary.end_step), (0, 80));
    let v: Vec<f64> = summary.validations.iter().map(|(_, l)| *l).collect();
    assert_eq!(v.len(), 4);
    assert!(v[3] < 0.8 * v[0], "validation loss should fall: {v:?}");
    let best = summary.best.unwrap();
    assert!(best.loss <= v.iter().cloned().fold(f64::INFINITY, f64::min) + 1e-12);

    for f in [
        "config.toml",
        "run.json",
        "log.jsonl",
        "loss.png",
        "best/COMPLETE",
        "checkpoints/step-00000040/COMPLETE",
        "checkpoints/step-00000080/COMPLETE",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["config_hash"].as_str().unwrap().len(), 16);
    assert!(!info["source_revision"].as_str().unwrap().is_empty());

    // The event file parses and holds the scalars the loop logs.
    let scalars = read_scalars(&run.join("tensorboard")).unwrap();
    let tags: BTreeSet<&str> = scalars.iter().map(|s| s.tag.as_str()).collect();
    for tag in [
        "train/motion/loss",
        "train/motion/samp",
        "train/motion/foot",
        "train/trajectory/loss",
        "train/lr",
        "train/motion/grad_norm",
        "train/windows_per_s",
        "train/motion/source/pairs",
        "train/motion/t0",
        "valid/motion/total",
        "valid/total",
    ] {
        assert!(tags.contains(tag), "{tag} not in the event file ({tags:?})");
    }
    let lr: Vec<i64> = scalars
        .iter()
        .filter(|s| s.tag == "train/lr")
        .map(|s| s.step)
        .collect();
    assert_eq!(lr, (1..=8).map(|k| 10 * k).collect::<Vec<i64>>());
    let valid = scalars
        .iter()
        .filter(|s| s.tag == "valid/total")
        .map(|s| s.value as f64)
        .collect::<Vec<_>>();
    for (a, b) in valid.iter().zip(&v) {
        assert!(
            (a - b).abs() <= 1e-6 * b.abs().max(1.0),
            "event file {a} vs summary {b}"
        );
    }
    // JSONL mirrors it.
    let records = read_jsonl(&run.join("log.jsonl")).unwrap();
    assert_eq!(records.iter().filter(|r| r["kind"] == "valid").count(), 4);
    // The plot is a PNG.
    assert_eq!(
        &std::fs::read(run.join("loss.png")).unwrap()[..8],
        b"\x89PNG\r\n\x1a\n"
    );
}

#[test]
fn an_existing_run_is_refused_without_resume_or_overwrite() {
    let (cfg, source) = tiny(&[
        "train.max_steps=2",
        "train.validate_every=2",
        "experiment.models=[\"trajectory\"]",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap();
    let err = train(&cfg, &source, &TrainOptions::new(&run), &mut Silent)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("already exists") && err.contains("--resume"),
        "{err}"
    );
    let mut options = TrainOptions::new(&run);
    options.mode = dyad_train::RunMode::Overwrite;
    std::fs::write(run.join("notes.txt"), "mine").unwrap();
    train(&cfg, &source, &options, &mut Silent).unwrap();
    assert_eq!(
        std::fs::read_to_string(run.join("notes.txt")).unwrap(),
        "mine",
        "overwrite deletes only the run's own files"
    );
}
