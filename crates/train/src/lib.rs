//! # dyad-train — experiment configs, the training loop, checkpoints, logging (SPEC 5)
//!
//! Data flow of a run (internal modules in brackets; every module of the crate is named here):
//!
//! ```text
//! experiments/*.toml --config::load--> ExperimentConfig          [config; errors: error]
//!   --[precision]--> the checked autodiff devices of `--backend flex|wgpu|cuda` x
//!                    `train.devices` (the backend choice is dyad_model::Backend)
//!   --[run_dir]--> <run>/config.toml, run.json (refused if the folder holds a run, unless
//!                  --resume / --overwrite)
//!   --[training_data]--> TrainingData: weighted MixedDataset over the prepared caches of
//!                        `dyad prepare` + held-out ValidationSets; with
//!                        model.standardise_root the root columns' window statistics
//!                        [root_stats] written into the model's statistics
//! train [trainer], per step s:
//!   lr = lr_at(s) [schedule]
//!   items s*B..s*B+B --[batch]--> tensors --[model_steps]--> draws keyed by (seed, stream,
//!     2s + model) [seeding] --> [objective] (G_m, G_traj) or [sequence_objective] (LDA)
//!     --[optimizer_step]--> on the compute copy ([precision]: f32, or bf16/f16 over f32
//!       master weights) backward per device shard, global-norm clip [grads], AdamW,
//!       EMA [ema]
//!   --> Observer::step(StepReport) [observer]; means --[log_values]--> [logging] (log.jsonl,
//!       TensorBoard, loss.png)
//!   every validate_every: [validation] on the EMA weights -> log, best/ [run_models]
//!   every checkpoint_every: [run_models] -> [checkpoint] -> <run>/checkpoints/step-N/
//!                           (atomic, COMPLETE marker)
//! ```
//!
//! ## Public surface
//! - Training: [`train`] with [`TrainOptions`] (run folder, [`RunMode`], [`Backend`], stop
//!   flag) returns a [`TrainSummary`]; progress goes to an [`Observer`] ([`StepReport`] per
//!   step; [`Silent`] ignores it); [`holds_run`] says whether a folder holds a run. Errors:
//!   [`TrainError`], [`ConfigError`] (each keeps the error behind it as its `source`).
//! - [`config`]: [`ExperimentConfig`] and its sections, `config::load` / `config::load_str`
//!   (typed TOML, `extends` + `--set`, every error names its key), [`ModelKind`].
//! - [`checkpoint`]: reading a run's checkpoints (`latest`, `Checkpoint::open`, the
//!   `state.json` types); writing them stays inside the loop.
//! - [`logging`]: the run's logs read back (`read_jsonl`, `read_scalars`) and the loss plot.
//! - [`precision`]: `train.precision` (mixed precision with f32 master weights) and the
//!   run's checked devices.
//! - [`seeding`]: the random streams keyed by (seed, stream, index) that make runs repeatable.
//! - [`sequence_objective`]: the LDA baselines' loss and its position offsets.
//! - One training step, for benchmarks: [`Trained`] (weights, EMA, AdamW and its step) with
//!   [`StepStats`], [`Draws`] and the objectives [`motion_objective`] and
//!   [`trajectory_objective`] ([`Objective`]); [`step_bench`]: a whole training step of the
//!   motion denoiser on synthetic windows, with dyad's objective or the PyTorch anchor's
//!   (`dyad bench --train`, `benches/train_step.rs`).
//!
//! Everything else (the data mix, batches, validation, gradient clipping, the EMA, the
//! schedule, the run folder's files) is internal.
//!
//! ```no_run
//! use dyad_train::{Silent, TrainOptions, config, train};
//!
//! let (cfg, source) = config::load("experiments/tiny.toml".as_ref(), &["train.max_steps=50".into()])?;
//! let summary = train(&cfg, &source, &TrainOptions::new("runs/tiny"), &mut Silent)?;
//! println!("best validation loss {:?}", summary.best);
//! # Ok::<(), dyad_train::TrainError>(())
//! ```

mod batch;
pub mod checkpoint;
pub mod config;
mod ema;
mod error;
mod grads;
mod log_values;
pub mod logging;
mod model_steps;
mod objective;
mod observer;
mod optimizer_step;
pub mod precision;
mod root_stats;
mod run_dir;
mod run_models;
mod schedule;
pub mod seeding;
pub mod sequence_objective;
pub mod step_bench;
mod trainer;
mod training_data;
mod validation;

pub use config::{ExperimentConfig, ModelKind};
/// The backend choice lives in `dyad-model` (inference uses it too); re-exported for callers
/// of [`train`].
pub use dyad_model::Backend;
pub use error::{Cause, ConfigError, TrainError};
pub use objective::{Draws, Objective, motion_objective, trajectory_objective};
pub use observer::{Observer, Silent, StepReport};
pub use optimizer_step::{StepStats, Trained};
pub use run_dir::{RunMode, holds_run};
pub use trainer::{TrainOptions, TrainSummary, train};
