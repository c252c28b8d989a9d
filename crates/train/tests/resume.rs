//! Resume equals continue (SPEC 5): k steps, stop, `--resume` to 2k gives the weights of 2k
//! straight steps — bit for bit on Flex with the same seed (dropout on: the backend RNG is
//! reseeded per step).
//!
//! Its own test binary with one rayon thread (`dyad train --deterministic` does the same):
//! Flex sums large tensors as parallel chunk sums that rayon combines in an order that depends
//! on work stealing, so with several threads two identical runs agree only to float rounding.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use dyad_model::{MotionDenoiser, TrajectoryModel};
use dyad_train::checkpoint::{self, Checkpoint};
use dyad_train::seeding::init_seeded;
use dyad_train::{ExperimentConfig, Observer, RunMode, Silent, StepReport, TrainOptions, train};

#[path = "train/common.rs"]
mod common;

use common::{tiny, weights};

/// One rayon thread before anything starts the global pool (see the module docs).
fn single_threaded() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // Every test calls this first, so the pool is built here, before any Burn operation.
    ONCE.call_once(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build_global()
            .expect("no test of this binary started rayon's global pool before this call");
    });
}

/// Raises the stop flag after `at` steps (what Ctrl-C does).
struct StopAt {
    at: u64,
    flag: Arc<AtomicBool>,
}

impl Observer for StopAt {
    fn step(&mut self, report: &StepReport) {
        if report.step == self.at {
            self.flag.store(true, Ordering::SeqCst);
        }
    }
}

/// A module's parameters, one flat vector each.
type Weights = Vec<Vec<f32>>;

/// The motion, EMA and trajectory weights of a checkpoint.
fn final_weights(cfg: &ExperimentConfig, ck: &Checkpoint) -> (Weights, Weights, Weights) {
    let device = burn::tensor::Device::flex();
    // Initialise under the backend-RNG lock: a bare init here would draw from Flex's global RNG
    // while another test's training step (holding the lock) draws its dropout masks.
    let m = init_seeded(&device, 0, || cfg.motion().init(&device)).unwrap();
    let e = init_seeded(&device, 0, || cfg.motion().init(&device)).unwrap();
    let t = init_seeded(&device, 0, || cfg.trajectory_model().init(&device)).unwrap();
    let m: MotionDenoiser = ck.module("motion", m).unwrap();
    let e: MotionDenoiser = ck.module("motion_ema", e).unwrap();
    let t: TrajectoryModel = ck.module("trajectory", t).unwrap();
    (weights(&m), weights(&e), weights(&t))
}

#[test]
fn resume_equals_continue_bit_for_bit() {
    single_threaded();
    let k = 6;
    let (cfg, source) = tiny(&[
        "train.max_steps=12",
        "train.validate_every=4",
        "train.checkpoint_every=100",
        "train.warmup_steps=3",
        "train.log_every=1",
    ]);
    let dir = tempfile::tempdir().unwrap();

    let straight = dir.path().join("straight");
    train(&cfg, &source, &TrainOptions::new(&straight), &mut Silent).unwrap();

    let split = dir.path().join("split");
    let mut options = TrainOptions::new(&split);
    let mut stop = StopAt {
        at: k,
        flag: options.stop.clone(),
    };
    let first = train(&cfg, &source, &options, &mut stop).unwrap();
    assert!(first.interrupted);
    assert_eq!(first.end_step, k);
    options.mode = RunMode::Resume;
    options.stop = Arc::new(AtomicBool::new(false));
    let second = train(&cfg, &source, &options, &mut Silent).unwrap();
    assert_eq!((second.start_step, second.end_step), (k, 12));

    let a =
        Checkpoint::open(&straight.join("checkpoints").join(checkpoint::step_name(12))).unwrap();
    let b = checkpoint::latest(&split).0.expect("a complete checkpoint");
    assert_eq!(b.state.step, 12);
    let (wa, ea, ta) = final_weights(&cfg, &a);
    let (wb, eb, tb) = final_weights(&cfg, &b);
    assert!(wa == wb, "motion weights differ after resume");
    assert!(ea == eb, "EMA weights differ after resume");
    assert!(ta == tb, "trajectory weights differ after resume");
    // The logs continue across the interruption: every step once, in order (log_every = 1).
    let records = dyad_train::logging::read_jsonl(&split.join("log.jsonl")).unwrap();
    let steps: Vec<u64> = records
        .iter()
        .filter(|r| r["kind"] == "train")
        .map(|r| r["step"].as_u64().unwrap())
        .collect();
    assert!(
        steps.windows(2).all(|w| w[0] < w[1]),
        "steps strictly increase: {steps:?}"
    );
    assert_eq!(
        steps,
        (1..=12).collect::<Vec<u64>>(),
        "no step lost or repeated"
    );
}

#[test]
fn architecture_changes_are_refused_on_resume() {
    single_threaded();
    let (cfg, source) = tiny(&["train.max_steps=2", "train.validate_every=2"]);
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    train(&cfg, &source, &TrainOptions::new(&run), &mut Silent).unwrap();
    let (wider, source) = tiny(&["train.max_steps=4", "model.transformer.d_model=32"]);
    let mut options = TrainOptions::new(&run);
    options.mode = RunMode::Resume;
    let err = train(&wider, &source, &options, &mut Silent)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cannot resume") && err.contains("d_model"),
        "{err}"
    );
}
