//! # dyad-train — experiment configs, the training loop, checkpoints, logging, sweeps (SPEC 5)
//!
//! Main types: [`ExperimentConfig`] (typed TOML, `extends` + `--set`, every error names its
//! key), [`train`] with [`TrainOptions`] (the loop), [`checkpoint`] (atomic checkpoints with a
//! completion marker), [`logging::ScalarLog`] (TensorBoard + JSONL + `loss.png`) and [`sweep`]
//! (grids of runs, local workers or a Slurm array).
//!
//! Data flow of a run:
//!
//! ```text
//! experiments/*.toml --config::load--> ExperimentConfig --data::load--> TrainingData
//!   (prepared caches of `dyad prepare`, weighted MixedDataset + held-out ValidationSets)
//! per step s: items s*B..s*B+B -> objective (MotionDenoiser / TrajectoryModel, draws keyed by
//!   (seed, stream, s)) -> backward per device shard -> global-norm clip -> AdamW (step_multi
//!   with several devices) -> EMA -> report (ScalarLog), validation, checkpoints in <run>/
//! ```
//!
//! ```no_run
//! use dyad_train::{Silent, TrainOptions, config, train};
//!
//! let (cfg, source) = config::load("experiments/tiny.toml".as_ref(), &["train.max_steps=50".into()])?;
//! let summary = train(&cfg, &source, &TrainOptions::new("runs/tiny"), &mut Silent)?;
//! println!("best validation loss {:?}", summary.best);
//! # Ok::<(), dyad_train::TrainError>(())
//! ```

pub mod backend;
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod ema;
pub mod error;
pub mod grads;
pub mod logging;
pub mod objective;
pub mod report;
pub mod run_dir;
pub mod schedule;
pub mod seeding;
pub mod sequence_objective;
pub mod sweep;
pub mod trained;
pub mod trainer;
pub mod validation;

pub use backend::Backend;
pub use config::{ExperimentConfig, ModelKind};
pub use error::{ConfigError, TrainError};
pub use report::{Observer, Silent, StepReport};
pub use run_dir::RunMode;
pub use trainer::{TrainOptions, TrainSummary, train};
