//! `dyad export --model <run|checkpoint> [--checkpoint best|latest|step-N] -o <bundle>
//! [--overwrite]`:
//! writes an inference bundle (SPEC 6): the EMA weights of both models as safetensors, the
//! manifest (architectures, diffusion and feature configs, rig, activity mean, source revision,
//! config hash) and the tokenizer codebook. Reading it needs no training code.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use clap::Args;
use dyad_model::stored::{self, CheckpointChoice};

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The trained model: a run folder, a checkpoint folder or a bundle.
    #[arg(long, required_unless_present = "model_positional")]
    pub model: Option<PathBuf>,
    /// The model as a positional argument: the old spelling of --model, kept working with a
    /// deprecation line.
    #[arg(hide = true, conflicts_with = "model")]
    pub model_positional: Option<PathBuf>,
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
    let model = match (args.model, args.model_positional) {
        (Some(model), _) => model,
        (None, Some(model)) => {
            eprintln!(
                "warning: `dyad export <model>` is deprecated; write `dyad export --model {}`",
                model.display()
            );
            model
        }
        (None, None) => bail!("name the trained model with --model <run|checkpoint|bundle>"),
    };
    let models = stored::load(&model, args.checkpoint, &Device::flex())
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
