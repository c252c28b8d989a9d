//! The wgpu path (`--backend wgpu`): a few training steps of both models, a checkpoint, and a
//! resume that loads it (model, EMA, AdamW state) and trains on. Compiled only with
//! `--features wgpu`; runs without a GPU on Mesa's lavapipe (Debian `mesa-vulkan-drivers`):
//!
//! ```sh
//! CUBECL_AUTOTUNE_LEVEL=minimal cargo test --workspace --features wgpu --target-dir target-wgpu --test wgpu_smoke
//! ```
//!
//! Not part of `.ci/run`: it needs a second full build of Burn with the wgpu, fusion and
//! autotune features (CI builds Flex only, and compile-checks wgpu).

#![cfg(feature = "wgpu")]

#[path = "train/common.rs"]
mod common;

use dyad_train::{Backend, RunMode, Silent, TrainOptions, train};

#[test]
fn wgpu_trains_saves_and_resumes() {
    let (cfg, source) = common::tiny(&[
        "train.max_steps=3",
        "train.validate_every=3",
        "train.checkpoint_every=3",
        "train.batch_size=4",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut options = TrainOptions::new(&run);
    options.backend = Backend::Wgpu;
    let first = train(&cfg, &source, &options, &mut Silent).unwrap();
    assert_eq!(first.end_step, 3);
    assert!(
        first.validations.iter().all(|(_, l)| l.is_finite()),
        "{:?}",
        first.validations
    );
    let (more, source) = common::tiny(&[
        "train.max_steps=5",
        "train.validate_every=5",
        "train.checkpoint_every=5",
        "train.batch_size=4",
    ]);
    options.mode = RunMode::Resume;
    let second = train(&more, &source, &options, &mut Silent).unwrap();
    assert_eq!((second.start_step, second.end_step), (3, 5));
    assert!(second.validations.iter().all(|(_, l)| l.is_finite()));
}
