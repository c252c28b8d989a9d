//! The training loop (SPEC 5): data -> objectives -> AdamW step -> EMA -> logs, validation,
//! checkpoints.
//!
//! In: a validated [`ExperimentConfig`], where it came from, and [`TrainOptions`] (run folder,
//! new/resume/overwrite, backend, a stop flag for Ctrl-C). Out: a run folder (config, logs,
//! `loss.png`, checkpoints, `best/`) and a [`TrainSummary`].
//!
//! [`train`] runs these steps in order:
//! 1. [`Run::prepare`]: devices, data, the loss and the diffusion schedule (nothing written);
//! 2. [`Models::init`] from the seed, then the run folder's lock;
//! 3. [`Run::open`]: resume from the newest complete checkpoint, or create the run folder;
//! 4. per step, [`Run::step`] (one optimiser step of every trained model, [`Stepper`]) and
//!    [`Run::after_step`] (the log, validation and checkpoint cadence);
//! 5. [`Run::finish`]: the checkpoint of an interrupted run, the logs closed, the last plot.
//!
//! Order of work per step `s` (0-based; logs and checkpoints count completed steps `s + 1`):
//! items `s*B .. s*B+B` of the data sequence; learning rate `lr_at(s)`; for each trained model
//! its draws from the streams keyed by `(seed, stream, 2s + model)`, the backend RNG seeded
//! for dropout, forward, backward, global-norm clipping, AdamW, EMA. Everything a step uses is a
//! function of the seed, the step and the weights, which is why a resumed run ends with the
//! same weights as an uninterrupted one.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::tensor::Device;
use dyad_data::skeleton::Skeleton;
use dyad_model::{Backend, Diffusion, MotionLoss};

use crate::checkpoint::{self, Architecture, Best, CheckpointState, CheckpointWriter};
use crate::config::{ConfigSource, ExperimentConfig};
use crate::error::TrainError;
use crate::log_values::{Accumulator, memory_mb};
use crate::logging::{LogError, ScalarLog, plot_run};
use crate::model_steps::Stepper;
use crate::observer::{Observer, StepReport};
use crate::precision;
use crate::run_dir::{self, RunMode, config_hash};
use crate::run_models::{Models, architecture, last_good_text};
use crate::schedule::lr_at;
use crate::training_data::{self, TrainingData};
use crate::validation::Validator;

/// How to run.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub run_dir: PathBuf,
    pub mode: RunMode,
    pub backend: Backend,
    /// Set (e.g. by a Ctrl-C handler) to stop after the current step with a checkpoint.
    pub stop: Arc<AtomicBool>,
}

impl TrainOptions {
    /// A new run in `run_dir` on Flex.
    pub fn new(run_dir: impl Into<PathBuf>) -> Self {
        TrainOptions {
            run_dir: run_dir.into(),
            mode: RunMode::New,
            backend: Backend::Flex,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    /// The step the run (re)started at.
    pub start_step: u64,
    /// Steps completed at the end.
    pub end_step: u64,
    /// Stopped by the stop flag before `max_steps`.
    pub interrupted: bool,
    pub best: Option<Best>,
    /// Validation totals (EMA) in order: (step, loss).
    pub validations: Vec<(u64, f64)>,
    pub last_checkpoint: PathBuf,
    /// Mean training throughput.
    pub windows_per_second: f64,
    /// Peak resident memory (MiB), where the OS reports it.
    pub peak_rss_mb: Option<f64>,
}

/// Trains per `config` into `options.run_dir`.
pub fn train(
    config: &ExperimentConfig,
    source: &ConfigSource,
    options: &TrainOptions,
    observer: &mut dyn Observer,
) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    let run = Run::prepare(config, options)?;
    let models = Models::init(config, &run.data.inference, &run.devices[0])?;
    // One writer per run folder from here, before anything is written, to the end of the run
    // (released by the OS if the process is killed). A run that cannot start writes nothing.
    let _lock = dyad_fs::lock::FolderLock::acquire(&options.run_dir, "dyad train")?;
    let (mut models, mut progress) = run.open(source, models, observer)?;
    let resume_from = (options.mode == RunMode::Resume).then_some(progress.start);
    let mut log = ScalarLog::create(&options.run_dir, resume_from)?;
    for note in log.notes() {
        observer.message(&format!("warning: {note}"));
    }
    let validator = Validator::new(
        config,
        &run.data,
        &run.diffusion,
        &run.loss,
        &run.devices[0],
    );
    let max_steps = config.train.max_steps;
    observer.started(progress.start, max_steps, &run.describe(&models));
    let mut interrupted = false;
    while progress.done < max_steps {
        if options.stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        run.step(&mut models, &mut progress, observer)?;
        run.after_step(&models, &validator, &mut progress, &mut log, observer)?;
    }
    run.finish(&models, progress, log, interrupted, observer)
}

/// What every step of one run reads.
struct Run<'a> {
    config: &'a ExperimentConfig,
    options: &'a TrainOptions,
    devices: Vec<Device>,
    data: TrainingData,
    diffusion: Diffusion,
    loss: MotionLoss,
    /// The config's hash and architecture, recorded in every checkpoint's state.
    hash: String,
    arch: Architecture,
}

/// Where the loop stands: what a resume restores and what the summary reports.
struct Progress {
    /// The step the run (re)started at.
    start: u64,
    /// Steps completed.
    done: u64,
    best: Option<Best>,
    /// The newest checkpoint written or resumed from (empty: none yet).
    last_checkpoint: PathBuf,
    validations: Vec<(u64, f64)>,
    /// Training windows and seconds spent on steps (the summary's throughput).
    windows: usize,
    seconds: f64,
    /// Means since the last `train` log line.
    acc: Accumulator,
}

impl Progress {
    fn at(start: u64) -> Self {
        Progress {
            start,
            done: start,
            best: None,
            last_checkpoint: PathBuf::new(),
            validations: Vec::new(),
            windows: 0,
            seconds: 0.0,
            acc: Accumulator::default(),
        }
    }
}

impl<'a> Run<'a> {
    /// Everything the loop reads that does not depend on the run folder; writes nothing.
    fn prepare(
        config: &'a ExperimentConfig,
        options: &'a TrainOptions,
    ) -> Result<Self, TrainError> {
        let run = &options.run_dir;
        if options.mode == RunMode::Resume && !run.join("config.toml").is_file() {
            return Err(TrainError::NoCheckpoint {
                path: run.clone(),
                reason: "no run here (no config.toml); start it without --resume".into(),
            });
        }
        let devices = precision::training_devices(options.backend, &config.train)?;
        let data = training_data::load(config)?;
        let loss = MotionLoss::from_skeleton(config.loss.clone(), &Skeleton::mixamo())?;
        let diffusion = config.diffusion.init()?;
        let arch = architecture(config, &data.inference);
        Ok(Run {
            config,
            options,
            devices,
            data,
            diffusion,
            loss,
            hash: config_hash(config),
            arch,
        })
    }

    /// Resumes from the run folder's newest complete checkpoint (`--resume`), or creates the
    /// run folder; the models come back with the checkpoint's weights when there is one.
    fn open(
        &self,
        source: &ConfigSource,
        models: Models,
        observer: &mut dyn Observer,
    ) -> Result<(Models, Progress), TrainError> {
        let (config, run) = (self.config, &self.options.run_dir);
        if self.options.mode != RunMode::Resume {
            let backend = self.options.backend.as_str();
            run_dir::create(run, self.options.mode, config, source, backend)?;
            return Ok((models, Progress::at(0)));
        }
        let (found, skipped) = checkpoint::latest(run);
        for s in skipped {
            observer.message(&format!("skipping an unusable checkpoint: {s}"));
        }
        let Some(ck) = found else {
            observer.message("no complete checkpoint yet: starting this run again from step 0");
            return Ok((models, Progress::at(0)));
        };
        if let Some(diff) = ck.state.architecture.difference(&self.arch) {
            return Err(TrainError::Architecture {
                path: ck.dir.clone(),
                reason: diff,
            });
        }
        let models = models.load(&ck)?;
        let start = ck.state.step;
        let mut progress = Progress::at(start);
        progress.best = ck.state.best;
        let batch = config.train.batch_size as u64;
        let now = training_data::position(start * batch, self.data.epoch_len);
        if now != (ck.state.data_epoch, ck.state.data_index) {
            observer.message(&format!(
                "note: the data position differs from the checkpoint's (epoch {}, item {} then; epoch {}, item {} now): the data or the batch size changed, so this run will not match an uninterrupted one",
                ck.state.data_epoch, ck.state.data_index, now.0, now.1
            ));
        }
        progress.last_checkpoint = ck.dir.clone();
        if let Some(p) = run_dir::note_resumed_config(run, start, config)? {
            observer.message(&format!(
                "the config differs from the run's config.toml; the new one is kept as {}",
                p.display()
            ));
        }
        observer.message(&format!(
            "resuming from {} (step {start})",
            ck.dir.display()
        ));
        Ok((models, progress))
    }

    /// The lines [`Observer::started`] shows: data, models, devices.
    fn describe(&self, models: &Models) -> Vec<String> {
        let data = &self.data;
        let t = &self.config.train;
        let mut lines = vec![format!(
            "data: {} training windows per epoch from {} source(s); validation: {} windows",
            data.epoch_len,
            data.sources.len(),
            data.validation.iter().map(|v| v.items.len()).sum::<usize>()
        )];
        lines.extend(models.summaries());
        lines.push(format!(
            "backend {} x{} device(s), {} compute, batch {}, {} steps",
            self.options.backend.describe(&self.devices[0]),
            self.devices.len(),
            t.precision.as_str(),
            t.batch_size,
            t.max_steps
        ));
        lines
    }

    /// One optimiser step of every trained model on the next batch.
    fn step(
        &self,
        models: &mut Models,
        progress: &mut Progress,
        observer: &mut dyn Observer,
    ) -> Result<(), TrainError> {
        let t = &self.config.train;
        let step = progress.done;
        let began = Instant::now();
        let items = self.data.batch(step, t.batch_size);
        let data_seconds = began.elapsed().as_secs_f64();
        let lr = lr_at(step, t);
        let stepper = Stepper {
            config: self.config,
            devices: &self.devices,
            diffusion: &self.diffusion,
            loss: &self.loss,
        };
        let outcome = stepper
            .run(models, step, lr, &items)
            .map_err(|e| reported(e, &progress.last_checkpoint))?;
        let report = StepReport {
            step: step + 1,
            max_steps: t.max_steps,
            lr,
            models: outcome.models,
            seconds: began.elapsed().as_secs_f64(),
            data_seconds,
            batch: t.batch_size,
        };
        progress.done = step + 1;
        progress.windows += t.batch_size;
        progress.seconds += report.seconds;
        let sources = &self.data.sources;
        progress
            .acc
            .push(&report, &outcome.source_of, sources, &outcome.t_of);
        observer.step(&report);
        Ok(())
    }

    /// The cadence after step `progress.done`: the `train` log line, validation (with the
    /// best checkpoint and the plot), the numbered checkpoint; each also after the last step.
    fn after_step(
        &self,
        models: &Models,
        validator: &Validator<'_>,
        progress: &mut Progress,
        log: &mut ScalarLog,
        observer: &mut dyn Observer,
    ) -> Result<(), TrainError> {
        let (t, done) = (&self.config.train, progress.done);
        let due = |every: u64| done % every == 0 || done == t.max_steps;
        if due(t.log_every) {
            log.record(done, "train", &as_refs(&progress.acc.take()))
                .map_err(log_failed(done, &progress.last_checkpoint))?;
        }
        if due(t.validate_every) {
            let (score, is_best) = self.validate(models, validator, progress, log)?;
            observer.validated(done, score, is_best);
            log.flush()
                .map_err(log_failed(done, &progress.last_checkpoint))?;
            plot_run(&self.options.run_dir, &self.config.experiment.name)?;
        }
        if due(t.checkpoint_every) {
            self.checkpoint(models, progress)?;
            let path = progress.last_checkpoint.display();
            observer.message(&format!("checkpoint {path}"));
        }
        Ok(())
    }

    /// Validates the EMA weights, logs the values and writes `best/` when the score improved:
    /// the score and whether it is the best so far.
    fn validate(
        &self,
        models: &Models,
        validator: &Validator<'_>,
        progress: &mut Progress,
        log: &mut ScalarLog,
    ) -> Result<(f64, bool), TrainError> {
        let done = progress.done;
        let (values, score) = validator.run(models)?;
        log.record(done, "valid", &as_refs(&values))
            .map_err(log_failed(done, &progress.last_checkpoint))?;
        progress.validations.push((done, score));
        let is_best = score.is_finite() && progress.best.is_none_or(|b| score < b.loss);
        if is_best {
            progress.best = Some(Best {
                step: done,
                loss: score,
            });
            models.write(
                CheckpointWriter::best(&self.options.run_dir),
                &self.state_at(done, progress.best),
                (self.config, &self.data.inference),
                &progress.last_checkpoint,
            )?;
        }
        Ok((score, is_best))
    }

    /// Writes the numbered checkpoint of `progress.done` and prunes the old ones.
    fn checkpoint(&self, models: &Models, progress: &mut Progress) -> Result<(), TrainError> {
        let (run, done) = (&self.options.run_dir, progress.done);
        progress.last_checkpoint = models.write(
            CheckpointWriter::numbered(run, done),
            &self.state_at(done, progress.best),
            (self.config, &self.data.inference),
            &progress.last_checkpoint,
        )?;
        checkpoint::prune(run, self.config.train.keep_checkpoints)?;
        Ok(())
    }

    /// A checkpoint's state after `done` steps.
    fn state_at(&self, done: u64, best: Option<Best>) -> CheckpointState {
        let batch = self.config.train.batch_size as u64;
        CheckpointState::new(
            done,
            self.config.experiment.seed,
            training_data::position(done * batch, self.data.epoch_len),
            best,
            self.hash.clone(),
            self.arch.clone(),
        )
    }

    /// The checkpoint of a run stopped between two checkpoints, the logs closed, the plot.
    fn finish(
        &self,
        models: &Models,
        mut progress: Progress,
        log: ScalarLog,
        interrupted: bool,
        observer: &mut dyn Observer,
    ) -> Result<TrainSummary, TrainError> {
        let (start, done) = (progress.start, progress.done);
        let saved = progress
            .last_checkpoint
            .ends_with(checkpoint::step_name(done));
        if interrupted && done > start && !saved {
            self.checkpoint(models, &mut progress)?;
            observer.message(&format!(
                "stopped at step {done}; checkpoint {}",
                progress.last_checkpoint.display()
            ));
        }
        log.finish()?;
        if done > start {
            plot_run(&self.options.run_dir, &self.config.experiment.name)?;
        }
        Ok(TrainSummary {
            start_step: start,
            end_step: done,
            interrupted,
            best: progress.best,
            validations: progress.validations,
            last_checkpoint: progress.last_checkpoint,
            windows_per_second: if progress.seconds > 0.0 {
                progress.windows as f64 / progress.seconds
            } else {
                0.0
            },
            peak_rss_mb: memory_mb().1,
        })
    }
}

/// A step's error as the user reads it: a non-finite loss or gradient names the 1-based step
/// and the checkpoint that stays usable.
fn reported(e: TrainError, last_checkpoint: &Path) -> TrainError {
    match e {
        TrainError::NonFinite {
            step, what, value, ..
        } => TrainError::NonFinite {
            step: step + 1,
            what,
            value,
            last_good: last_good_text(last_checkpoint),
        },
        other => other,
    }
}

/// A failed log write (disk full, read-only folder) at `step`, naming the checkpoint to resume
/// from (`last`, empty when there is none yet); other log errors stay [`TrainError::Log`].
fn log_failed(step: u64, last: &Path) -> impl FnOnce(LogError) -> TrainError + '_ {
    move |e| match e {
        LogError::Io { .. } | LogError::TensorBoard { .. } => TrainError::LogWrite {
            step,
            source: e,
            last_good: if last.as_os_str().is_empty() {
                last_good_text(last)
            } else {
                format!("{} (it loads)", last.display())
            },
        },
        other => TrainError::Log(other),
    }
}

fn as_refs(values: &[(String, f64)]) -> Vec<(&str, f64)> {
    values.iter().map(|(k, v)| (k.as_str(), *v)).collect()
}
