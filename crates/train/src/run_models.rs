//! The models one run trains, and how they go into and come out of its checkpoints.
//!
//! In: the config (which of the motion denoiser and the trajectory model it trains, and their
//! architecture), a device, and for writing the run's [`DataForInference`]. Out: [`Models`]
//! (each a [`Trained`] with its EMA and AdamW state), freshly initialised from the run seed
//! ([`Models::init`]), restored from a [`Checkpoint`] ([`Models::load`]) or written into a
//! [`CheckpointWriter`] with the inference manifest ([`Models::write`]):
//!
//! ```text
//! <name>.bpk  <name>_ema.bpk  <name>_optim.bpk   per trained model (name: motion, trajectory)
//! inference.json  codebook.bin                   what `dyad generate` / `dyad export` read
//! ```

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::tensor::Device;
use dyad_data::skeleton::Skeleton;
use dyad_model::stored::{
    CODEBOOK, FeatureLayout, InferenceManifest, MANIFEST, MANIFEST_FORMAT, rig_description,
};
use dyad_model::{
    ModelError, MotionDenoiser, MotionDenoiserConfig, TrajectoryModel, TrajectoryModelConfig,
};

use crate::checkpoint::{Architecture, Checkpoint, CheckpointState, CheckpointWriter};
use crate::config::{ExperimentConfig, ModelKind};
use crate::error::TrainError;
use crate::optimizer_step::Trained;
use crate::run_dir::{self, config_hash};
use crate::seeding::{Stream, backend_seed, init_seeded};
use crate::training_data::DataForInference;

/// The trained models of a run (`None`: the config does not train that model).
pub(crate) struct Models {
    pub motion: Option<Trained<MotionDenoiser>>,
    pub trajectory: Option<Trained<TrajectoryModel>>,
}

/// The motion denoiser a config asks for, with the data's feature statistics when the config
/// standardises.
fn motion_config(config: &ExperimentConfig, data: &DataForInference) -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        standardise: data.stats.clone(),
        ..config.motion()
    }
}

/// The trajectory model a config asks for, with the data's path statistics when the config
/// standardises it.
fn trajectory_config(config: &ExperimentConfig, data: &DataForInference) -> TrajectoryModelConfig {
    TrajectoryModelConfig {
        standardise: data.path_stats.clone(),
        ..config.trajectory_model()
    }
}

/// The architecture a config asks for on `data` (compared with a checkpoint's on resume).
pub(crate) fn architecture(config: &ExperimentConfig, data: &DataForInference) -> Architecture {
    Architecture {
        motion: config
            .trains(ModelKind::Motion)
            .then(|| motion_config(config, data)),
        trajectory: config
            .trains(ModelKind::Trajectory)
            .then(|| trajectory_config(config, data)),
        diffusion_steps: config.diffusion.steps,
    }
}

/// What a failed checkpoint write says about the checkpoint that stays usable.
pub(crate) fn last_good_text(last_good: &Path) -> String {
    if last_good.as_os_str().is_empty() {
        "none (no checkpoint written yet)".into()
    } else {
        last_good.display().to_string()
    }
}

impl Models {
    /// Fresh weights: model `i` (0 motion, 1 trajectory) under the backend seed of
    /// `(seed, Init, i)`, the EMA equal to them, a new AdamW. The weights are drawn on Flex
    /// whatever `device` is and then moved there, so one seed gives the same initial weights
    /// on every backend (Burn's backend RNGs differ: wgpu's and CUDA's draws are not Flex's).
    pub fn init(
        config: &ExperimentConfig,
        data: &DataForInference,
        device: &Device,
    ) -> Result<Models, TrainError> {
        Ok(Models {
            motion: init_trained(config, device, ModelKind::Motion, 0, |d| {
                motion_config(config, data).init(d)
            })?,
            trajectory: init_trained(config, device, ModelKind::Trajectory, 1, |d| {
                trajectory_config(config, data).init(d)
            })?,
        })
    }

    /// The weights, EMA and optimiser state of every trained model from `ck`.
    pub fn load(self, ck: &Checkpoint) -> Result<Models, TrainError> {
        Ok(Models {
            motion: self
                .motion
                .map(|m| load_trained(ck, "motion", m))
                .transpose()?,
            trajectory: self
                .trajectory
                .map(|t| load_trained(ck, "trajectory", t))
                .transpose()?,
        })
    }

    /// One line per trained model (its parameter count and shape).
    pub fn summaries(&self) -> Vec<String> {
        let motion = self.motion.as_ref().map(|m| m.model.summary());
        let trajectory = self.trajectory.as_ref().map(|t| t.model.summary());
        motion.into_iter().chain(trajectory).collect()
    }

    /// Writes one checkpoint; a failed write (disk full, read-only folder) is one error that
    /// says which checkpoint stays usable (the writer removes its temporary folder).
    pub fn write(
        &self,
        w: Result<CheckpointWriter, TrainError>,
        state: &CheckpointState,
        inference: (&ExperimentConfig, &DataForInference),
        last_good: &Path,
    ) -> Result<PathBuf, TrainError> {
        let write = || {
            let mut w = w?;
            if let Some(m) = &self.motion {
                write_trained(&mut w, "motion", m)?;
            }
            if let Some(t) = &self.trajectory {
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
            last_good: if last_good.as_os_str().is_empty() {
                last_good_text(last_good)
            } else {
                format!("{} (it loads)", last_good.display())
            },
            cause: Box::new(e),
        })
    }
}

/// Model `index` of `kind` built on Flex under the backend seed of `(seed, Init, index)` and
/// moved to `device` (a fork: a fresh leaf there); `None` when the config does not train it.
fn init_trained<M: Module + Clone>(
    config: &ExperimentConfig,
    device: &Device,
    kind: ModelKind,
    index: u64,
    build: impl FnOnce(&Device) -> Result<M, ModelError>,
) -> Result<Option<Trained<M>>, TrainError> {
    if !config.trains(kind) {
        return Ok(None);
    }
    let seed = backend_seed(config.experiment.seed, Stream::Init, index);
    let flex = Device::flex().autodiff();
    let model = init_seeded(&flex, seed, || build(&flex))?;
    let model = if *device == flex {
        model
    } else {
        model.fork(device)
    };
    Ok(Some(Trained::new(model, &config.train)))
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
    let arch = architecture(config, data);
    InferenceManifest {
        format: MANIFEST_FORMAT,
        experiment: config.experiment.name.clone(),
        step,
        motion: arch.motion,
        trajectory: arch.trajectory,
        diffusion: config.diffusion.clone(),
        guidance: config.inference.guidance,
        speech_guidance: config.inference.speech_guidance,
        features: data.features.clone(),
        fps: data.fps,
        layout: FeatureLayout::current(),
        rig: rig_description(&Skeleton::mixamo()),
        codebook: data.codebook.is_some(),
        activity_mean: data.activity_mean,
        activity_median: data.activity_median,
        config_hash: config_hash(config),
        source_revision: run_dir::SOURCE_REVISION.to_string(),
        dyad_version: env!("CARGO_PKG_VERSION").to_string(),
    }
}
