//! The training loop (SPEC 5): data -> objectives -> AdamW step -> EMA -> logs, validation,
//! checkpoints.
//!
//! In: a validated [`ExperimentConfig`], where it came from, and [`TrainOptions`] (run folder,
//! new/resume/overwrite, backend, a stop flag for Ctrl-C). Out: a run folder (see
//! [`crate::run_dir`]) and a [`TrainSummary`].
//!
//! Order of work per step `s` (0-based; logs and checkpoints count completed steps `s + 1`):
//! items `s*B .. s*B+B` of the data sequence; learning rate `lr_at(s)`; for each trained model
//! its draws from the streams keyed by `(seed, stream, 2s + model)`, the backend RNG seeded
//! for dropout, forward, backward, global-norm clipping, AdamW, EMA. Everything a step uses is a
//! function of the seed, the step and the weights, which is why a resumed run ends with the
//! same weights as an uninterrupted one.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use burn::module::Module;
use burn::tensor::Device;
use dyad_data::skeleton::Skeleton;
use dyad_model::stored::{
    CODEBOOK, FeatureLayout, InferenceManifest, MANIFEST, MANIFEST_FORMAT, rig_description,
};
use dyad_model::{Diffusion, MotionDenoiser, MotionLoss, TrajectoryModel};

use crate::backend::Backend;
use crate::checkpoint::{self, Architecture, Best, Checkpoint, CheckpointState, CheckpointWriter};
use crate::config::{ConfigSource, ExperimentConfig, ModelKind};
use crate::data::{self, DataForInference, TrainingData, ValidationSet, paired};
use crate::error::TrainError;
use crate::logging::{PALETTE, ScalarLog, Series, plot_losses, read_jsonl};
use crate::objective::{Draws, trajectory_objective};
use crate::report::{Accumulator, Observer, StepReport, memory_mb, validation_values};
use crate::run_dir::{self, RunMode, config_hash};
use crate::schedule::lr_at;
use crate::seeding::{Stream, backend_seed, init_seeded, stream_rng};
use crate::sequence_objective::{denoiser_objective, denoiser_values, draw_offsets};
use crate::trained::Trained;
use crate::validation::{ValidationReport, validate, validation_device};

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

struct Models {
    motion: Option<Trained<MotionDenoiser>>,
    trajectory: Option<Trained<TrajectoryModel>>,
}

/// The architecture a config asks for (compared with a checkpoint's on resume).
pub fn architecture(config: &ExperimentConfig) -> Architecture {
    Architecture {
        motion: config.trains(ModelKind::Motion).then(|| config.motion()),
        trajectory: config
            .trains(ModelKind::Trajectory)
            .then(|| config.trajectory_model()),
        diffusion_steps: config.diffusion.steps,
    }
}

fn init_models(config: &ExperimentConfig, device: &Device) -> Result<Models, TrainError> {
    let seed = config.experiment.seed;
    let motion = if config.trains(ModelKind::Motion) {
        let m = init_seeded(device, backend_seed(seed, Stream::Init, 0), || {
            config.motion().init(device)
        })?;
        Some(Trained::new(m, &config.train))
    } else {
        None
    };
    let trajectory = if config.trains(ModelKind::Trajectory) {
        let m = init_seeded(device, backend_seed(seed, Stream::Init, 1), || {
            config.trajectory_model().init(device)
        })?;
        Some(Trained::new(m, &config.train))
    } else {
        None
    };
    Ok(Models { motion, trajectory })
}

fn load_trained<M: Module + Clone>(
    ck: &Checkpoint,
    name: &str,
    t: Trained<M>,
) -> Result<Trained<M>, TrainError> {
    let model = ck.module(name, t.model)?;
    let ema = ck.module(&format!("{name}_ema"), t.ema)?;
    let optim = ck.optimizer(&format!("{name}_optim"), t.optim)?;
    Ok(Trained { model, ema, optim })
}

fn write_trained<M: Module + Clone>(
    w: &mut CheckpointWriter,
    name: &str,
    t: &Trained<M>,
) -> Result<(), TrainError> {
    w.module(name, &t.model)?;
    w.module(&format!("{name}_ema"), &t.ema)?;
    w.optimizer(&format!("{name}_optim"), &t.optim)
}

/// The inference manifest of a checkpoint at `step` (what `dyad generate` and `dyad export`
/// read; [`dyad_model::stored`]).
fn inference_manifest(
    config: &ExperimentConfig,
    data: &DataForInference,
    step: u64,
) -> InferenceManifest {
    let arch = architecture(config);
    InferenceManifest {
        format: MANIFEST_FORMAT,
        experiment: config.experiment.name.clone(),
        step,
        motion: arch.motion,
        trajectory: arch.trajectory,
        diffusion: config.diffusion.clone(),
        guidance: config.inference.guidance,
        features: data.features.clone(),
        fps: data.fps,
        layout: FeatureLayout::current(),
        rig: rig_description(&Skeleton::mixamo()),
        codebook: data.codebook.is_some(),
        activity_mean: data.activity_mean,
        config_hash: config_hash(config),
        source_revision: run_dir::SOURCE_REVISION.to_string(),
        dyad_version: env!("CARGO_PKG_VERSION").to_string(),
    }
}

/// Writes one checkpoint; a failed write (disk full, read-only folder) is one error that says
/// which checkpoint stays usable (the writer removes its temporary folder).
fn write_models(
    w: Result<CheckpointWriter, TrainError>,
    models: &Models,
    state: &CheckpointState,
    inference: (&ExperimentConfig, &DataForInference),
    last_good: &std::path::Path,
) -> Result<PathBuf, TrainError> {
    let write = || {
        let mut w = w?;
        if let Some(m) = &models.motion {
            write_trained(&mut w, "motion", m)?;
        }
        if let Some(t) = &models.trajectory {
            write_trained(&mut w, "trajectory", t)?;
        }
        let (config, data) = inference;
        let manifest = inference_manifest(config, data, state.step);
        w.file(
            MANIFEST,
            &serde_json::to_vec_pretty(&manifest).expect("the manifest serialises"),
        )?;
        if let Some(book) = &data.codebook {
            w.file(CODEBOOK, book)?;
        }
        w.finish(state)
    };
    write().map_err(|e| TrainError::CheckpointWrite {
        step: state.step,
        message: e.to_string(),
        last_good: if last_good.as_os_str().is_empty() {
            "none (no checkpoint written yet)".into()
        } else {
            format!("{} (it loads)", last_good.display())
        },
    })
}

struct Validator<'a> {
    config: &'a ExperimentConfig,
    data: &'a TrainingData,
    /// The validation windows with a real second person (the trajectory model's).
    pairs: Vec<ValidationSet>,
    diffusion: &'a Diffusion,
    loss: &'a MotionLoss,
    device: Device,
}

impl Validator<'_> {
    /// Validation of the EMA weights of every trained model: the values to log and the score
    /// (sum of the models' totals) for the best checkpoint.
    fn run(&self, models: &Models) -> Result<(Vec<(String, f64)>, f64), TrainError> {
        let (c, d) = (self.config, &self.device);
        let (batch, seed, steps) = (c.train.batch_size, c.experiment.seed, c.diffusion.steps);
        let future = c.data.window.future;
        let mut values = Vec::new();
        let mut score = 0.0;
        if let Some(m) = &models.motion {
            let r: ValidationReport = validate(
                &m.ema,
                &self.data.validation,
                batch,
                seed,
                steps,
                0,
                |model, items, offset, rng| {
                    let values = denoiser_values(&model.config, future);
                    let draws = Draws::validation(items.len(), values, 1, steps, offset, rng);
                    Ok(denoiser_objective(
                        model,
                        self.diffusion,
                        self.loss,
                        items,
                        &draws,
                        &[],
                        0..items.len(),
                        d,
                    )?)
                },
            )?;
            score += r.total;
            values.extend(validation_values("motion", &r));
        }
        if let Some(t) = &models.trajectory {
            let r = validate(
                &t.ema,
                &self.pairs,
                batch,
                seed,
                steps,
                1,
                |model, items, offset, rng| {
                    let draws = Draws::validation(
                        items.len(),
                        Draws::trajectory_values(future),
                        2,
                        steps,
                        offset,
                        rng,
                    );
                    Ok(trajectory_objective(
                        model,
                        self.diffusion,
                        items,
                        &draws,
                        0..items.len(),
                        d,
                    )?)
                },
            )?;
            score += r.total;
            values.extend(validation_values("trajectory", &r));
        }
        values.push(("total".into(), score));
        Ok((values, score))
    }
}

fn plot(run_dir: &std::path::Path, name: &str) -> Result<(), TrainError> {
    let records = read_jsonl(&run_dir.join("log.jsonl"))?;
    let series = [
        Series::from_records(
            "train: motion",
            PALETTE[0],
            &records,
            "train",
            "motion/loss",
        ),
        Series::from_records(
            "valid: motion (EMA)",
            PALETTE[1],
            &records,
            "valid",
            "motion/total",
        ),
        Series::from_records(
            "train: trajectory",
            PALETTE[2],
            &records,
            "train",
            "trajectory/loss",
        ),
        Series::from_records(
            "valid: trajectory (EMA)",
            PALETTE[3],
            &records,
            "valid",
            "trajectory/total",
        ),
    ];
    let series: Vec<Series> = series
        .into_iter()
        .filter(|s| !s.points.is_empty())
        .collect();
    plot_losses(
        &run_dir.join("loss.png"),
        &series,
        &format!("{name}: training and validation loss"),
    )?;
    Ok(())
}

fn as_refs(values: &[(String, f64)]) -> Vec<(&str, f64)> {
    values.iter().map(|(k, v)| (k.as_str(), *v)).collect()
}

/// Trains per `config` into `options.run_dir`.
pub fn train(
    config: &ExperimentConfig,
    source: &ConfigSource,
    options: &TrainOptions,
    observer: &mut dyn Observer,
) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    let run = &options.run_dir;
    if options.mode == RunMode::Resume && !run.join("config.toml").is_file() {
        return Err(TrainError::NoCheckpoint {
            path: run.clone(),
            reason: "no run here (no config.toml); start it without --resume".into(),
        });
    }
    let devices = options.backend.devices(config.train.devices)?;
    let device = devices[0].clone();
    let data = data::load(config)?;
    let seed = config.experiment.seed;
    let (batch, max_steps) = (config.train.batch_size, config.train.max_steps);

    let mut models = init_models(config, &device)?;
    let mut best: Option<Best> = None;
    let mut start = 0;
    let mut last_checkpoint = PathBuf::new();
    // One writer per run folder from here, before anything is written, to the end of the run
    // (released by the OS if the process is killed). A run that cannot start writes nothing.
    let _lock = dyad_data::lock::FolderLock::acquire(run, "dyad train")?;
    match options.mode {
        RunMode::Resume => {
            let (found, skipped) = checkpoint::latest(run);
            for s in skipped {
                observer.message(&format!("skipping an unusable checkpoint: {s}"));
            }
            match found {
                Some(ck) => {
                    if let Some(diff) = ck.state.architecture.difference(&architecture(config)) {
                        return Err(TrainError::Architecture {
                            path: ck.dir.clone(),
                            reason: diff,
                        });
                    }
                    models.motion = models
                        .motion
                        .map(|m| load_trained(&ck, "motion", m))
                        .transpose()?;
                    models.trajectory = models
                        .trajectory
                        .map(|t| load_trained(&ck, "trajectory", t))
                        .transpose()?;
                    start = ck.state.step;
                    best = ck.state.best;
                    let now = data::position(start * batch as u64, data.epoch_len);
                    if now != (ck.state.data_epoch, ck.state.data_index) {
                        observer.message(&format!(
                            "note: the data position differs from the checkpoint's (epoch {}, item {} then; epoch {}, item {} now): the data or the batch size changed, so this run will not match an uninterrupted one",
                            ck.state.data_epoch, ck.state.data_index, now.0, now.1
                        ));
                    }
                    last_checkpoint = ck.dir.clone();
                    if let Some(p) = run_dir::note_resumed_config(run, start, config)? {
                        observer.message(&format!("the config differs from the run's config.toml; the new one is kept as {}", p.display()));
                    }
                    observer.message(&format!(
                        "resuming from {} (step {start})",
                        ck.dir.display()
                    ));
                }
                None => observer
                    .message("no complete checkpoint yet: starting this run again from step 0"),
            }
        }
        mode => run_dir::create(run, mode, config, source, options.backend.as_str())?,
    }
    let mut log = ScalarLog::create(run, (options.mode == RunMode::Resume).then_some(start))?;
    for note in log.notes() {
        observer.message(&format!("warning: {note}"));
    }

    let skeleton = Skeleton::mixamo();
    let loss = MotionLoss::from_skeleton(config.loss.clone(), &skeleton)?;
    let diffusion = config.diffusion.init()?;
    let validator = Validator {
        config,
        data: &data,
        pairs: data
            .validation
            .iter()
            .map(|v| ValidationSet {
                name: v.name.clone(),
                items: paired(&v.items),
            })
            .filter(|v| !v.items.is_empty())
            .collect(),
        diffusion: &diffusion,
        loss: &loss,
        device: validation_device(&device),
    };
    let hash = config_hash(config);
    let arch = architecture(config);
    let state_at = |done: u64, best: Option<Best>| {
        CheckpointState::new(
            done,
            seed,
            data::position(done * batch as u64, data.epoch_len),
            best,
            hash.clone(),
            arch.clone(),
        )
    };

    let mut lines = vec![format!(
        "data: {} training windows per epoch from {} source(s); validation: {} windows",
        data.epoch_len,
        data.sources.len(),
        data.validation.iter().map(|v| v.items.len()).sum::<usize>()
    )];
    if let Some(m) = &models.motion {
        lines.push(m.model.summary());
    }
    if let Some(t) = &models.trajectory {
        lines.push(t.model.summary());
    }
    lines.push(format!(
        "backend {} x{} device(s), batch {batch}, {max_steps} steps",
        options.backend.as_str(),
        devices.len()
    ));
    observer.started(start, max_steps, &lines);

    let (f, steps_n) = (config.data.window.future, config.diffusion.steps);
    let t = &config.train;
    let mut acc = Accumulator::default();
    let mut validations = Vec::new();
    let (mut windows, mut seconds) = (0usize, 0.0f64);
    let mut interrupted = false;
    let mut done = start;
    let last_good = |p: &PathBuf| {
        if p.as_os_str().is_empty() {
            "none (no checkpoint written yet)".to_string()
        } else {
            p.display().to_string()
        }
    };
    while done < max_steps {
        if options.stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let step = done;
        let began = Instant::now();
        let items = data.batch(step, batch);
        let data_seconds = began.elapsed().as_secs_f64();
        let lr = lr_at(step, t);
        let mut report = StepReport {
            step: step + 1,
            max_steps,
            lr,
            models: Vec::new(),
            seconds: 0.0,
            data_seconds,
            batch,
        };
        let mut t_of = Vec::new();
        let mut source_of = Vec::new();
        let fail = |e: TrainError| match e {
            TrainError::NonFinite {
                step, what, value, ..
            } => TrainError::NonFinite {
                step: step + 1,
                what,
                value,
                last_good: last_good(&last_checkpoint),
            },
            other => other,
        };
        if let Some(m) = models.motion.as_mut() {
            let k = 2 * step;
            let motion = config.motion();
            let values = denoiser_values(&motion, f);
            let offsets = if motion.architecture.is_sequence() {
                let rng = &mut stream_rng(seed, Stream::Position, k);
                draw_offsets(batch, motion.position_offsets, rng)
            } else {
                Vec::new()
            };
            let draws = Draws::draw(
                batch,
                values,
                1,
                steps_n,
                t.partner_mask_probability,
                &mut stream_rng(seed, Stream::Noise, k),
                &mut stream_rng(seed, Stream::Mask, k),
            );
            let stats = m
                .step(
                    step,
                    batch,
                    &devices,
                    lr,
                    t,
                    "motion",
                    |shard| backend_seed(seed, Stream::Dropout, k * 64 + shard as u64),
                    |model, range, dev| {
                        Ok(denoiser_objective(
                            model, &diffusion, &loss, &items, &draws, &offsets, range, dev,
                        )?)
                    },
                )
                .map_err(fail)?;
            t_of.push(("motion", draws.steps.clone()));
            source_of.push(("motion", items.iter().map(|i| i.source).collect()));
            report.models.push(("motion", stats));
        }
        let pairs = paired(&items);
        if let Some(tr) = models.trajectory.as_mut().filter(|_| !pairs.is_empty()) {
            let (items, batch) = (&pairs, pairs.len());
            let k = 2 * step + 1;
            let p = config.trajectory.target_mask_probability;
            let draws = Draws::draw(
                batch,
                Draws::trajectory_values(f),
                2,
                steps_n,
                p,
                &mut stream_rng(seed, Stream::Noise, k),
                &mut stream_rng(seed, Stream::Mask, k),
            );
            let stats = tr
                .step(
                    step,
                    batch,
                    &devices,
                    lr,
                    t,
                    "trajectory",
                    |shard| backend_seed(seed, Stream::Dropout, k * 64 + shard as u64),
                    |model, range, dev| {
                        Ok(trajectory_objective(
                            model, &diffusion, items, &draws, range, dev,
                        )?)
                    },
                )
                .map_err(fail)?;
            t_of.push(("trajectory", draws.steps.clone()));
            source_of.push(("trajectory", items.iter().map(|i| i.source).collect()));
            report.models.push(("trajectory", stats));
        }
        done = step + 1;
        report.seconds = began.elapsed().as_secs_f64();
        windows += batch;
        seconds += report.seconds;
        acc.push(&report, &source_of, &data.sources, &t_of);
        observer.step(&report);

        if done % t.log_every == 0 || done == max_steps {
            log.record(done, "train", &as_refs(&acc.take()))?;
        }
        if done % t.validate_every == 0 || done == max_steps {
            let (values, score) = validator.run(&models)?;
            log.record(done, "valid", &as_refs(&values))?;
            validations.push((done, score));
            let is_best = score.is_finite() && best.is_none_or(|b| score < b.loss);
            if is_best {
                best = Some(Best {
                    step: done,
                    loss: score,
                });
                write_models(
                    CheckpointWriter::best(run),
                    &models,
                    &state_at(done, best),
                    (config, &data.inference),
                    &last_checkpoint,
                )?;
            }
            observer.validated(done, score, is_best);
            log.flush()?;
            plot(run, &config.experiment.name)?;
        }
        if done % t.checkpoint_every == 0 || done == max_steps {
            last_checkpoint = write_models(
                CheckpointWriter::numbered(run, done),
                &models,
                &state_at(done, best),
                (config, &data.inference),
                &last_checkpoint,
            )?;
            checkpoint::prune(run, t.keep_checkpoints)?;
            observer.message(&format!("checkpoint {}", last_checkpoint.display()));
        }
    }
    if interrupted && done > start && !last_checkpoint.ends_with(checkpoint::step_name(done)) {
        last_checkpoint = write_models(
            CheckpointWriter::numbered(run, done),
            &models,
            &state_at(done, best),
            (config, &data.inference),
            &last_checkpoint,
        )?;
        checkpoint::prune(run, t.keep_checkpoints)?;
        observer.message(&format!(
            "stopped at step {done}; checkpoint {}",
            last_checkpoint.display()
        ));
    }
    log.finish()?;
    if done > start {
        plot(run, &config.experiment.name)?;
    }
    Ok(TrainSummary {
        start_step: start,
        end_step: done,
        interrupted,
        best,
        validations,
        last_checkpoint,
        windows_per_second: if seconds > 0.0 {
            windows as f64 / seconds
        } else {
            0.0
        },
        peak_rss_mb: memory_mb().1,
    })
}
