//! `dyad export <run|checkpoint> [--checkpoint best|latest|step-N] -o <bundle> [--overwrite]`:
//! writes an inference bundle (SPEC 6): the EMA weights of both models as safetensors, the
//! manifest (architectures, diffusion and feature configs, rig, activity mean, source revision,
//! config hash) and the tokenizer codebook. Reading it needs no training code.

use std::path::PathBuf;

use anyhow::{Context, Result};
use burn::tensor::Device;
use clap::Args;
use dyad_model::stored::{self, CheckpointChoice};

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// A run folder, a checkpoint folder or a bundle.
    pub model: PathBuf,
    /// Which checkpoint of a run: best, latest or step-N.
    #[arg(long, default_value = "best")]
    pub checkpoint: CheckpointChoice,
    /// The bundle folder to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace a bundle already at the output.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: ExportArgs) -> Result<()> {
    let models = stored::load(&args.model, args.checkpoint, &Device::flex())
        .context("cannot read the trained model")?;
    stored::export(&models, &args.output, args.overwrite).context("cannot write the bundle")?;
    let m = &models.manifest;
    eprintln!(
        "exported `{}` step {} from {} to {} (motion: {}, trajectory: {}, codebook: {}; revision {}, config {})",
        m.experiment,
        m.step,
        models.dir.display(),
        args.output.display(),
        if m.motion.is_some() { "yes" } else { "no" },
        if m.trajectory.is_some() { "yes" } else { "no" },
        if m.codebook { "yes" } else { "no" },
        m.source_revision,
        m.config_hash
    );
    Ok(())
}
