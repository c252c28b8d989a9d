//! `dyad prepare <kind> <root> -o <cache> [--config prepare.toml] [--seed N] [--overwrite]`:
//! a dataset layout
//! (beat | interact | synth) into a versioned cache with a manifest (SPEC 3.3).
//!
//! The config file may name the job itself (`kind`, `root`, `output`) and holds the
//! preprocessing settings under `[settings]` (every key of
//! `dyad_data::dataset::prepare::PrepareConfig`); command-line arguments win.

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_data::dataset::DatasetKind;
use dyad_data::dataset::prepare::{PrepareConfig, PrepareSummary, Progress, prepare};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Args)]
pub struct PrepareArgs {
    /// Dataset layout.
    #[arg(value_enum, ignore_case = true)]
    pub kind: Option<DatasetKind>,
    /// The dataset root folder.
    pub root: Option<PathBuf>,
    /// The cache folder to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// A TOML job file: `kind`, `root`, `output` and a `[settings]` table.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Rebuild the cache even when it is up to date with the dataset.
    #[arg(long, alias = "force")]
    pub overwrite: bool,
    /// Seed of the train/val/test split of clips without a given split (`split_seed`)
    /// [default: `settings.split_seed` of --config, else 0].
    #[arg(long)]
    pub seed: Option<u64>,
}

/// The job file of `--config`.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JobFile {
    kind: Option<DatasetKind>,
    root: Option<PathBuf>,
    output: Option<PathBuf>,
    #[serde(default)]
    settings: PrepareConfig,
}

/// Runs a prepare with a progress bar and prints the summary.
pub fn run_prepare(
    kind: DatasetKind,
    root: &Path,
    output: &Path,
    config: &PrepareConfig,
    overwrite: bool,
) -> Result<PrepareSummary> {
    let start = Instant::now();
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "prepare {bar:30} {pos}/{len} clips {msg} [{elapsed_precise}]",
        )
        .expect("valid template"),
    );
    let mut on_progress = |p: Progress| match p {
        Progress::Tokenizer { files } => {
            bar.set_message(format!("fitting the tokenizer on {files} files"))
        }
        Progress::Clip { index, total, name } => {
            bar.set_length(total as u64);
            bar.set_position(index as u64);
            bar.set_message(name);
        }
    };
    let summary = prepare(kind, root, output, config, overwrite, &mut on_progress)
        .with_context(|| format!("preparing {} data from {}", kind.as_str(), root.display()))?;
    bar.finish_and_clear();
    if summary.up_to_date {
        eprintln!(
            "{} is up to date with {} (use --overwrite to rebuild)",
            output.display(),
            root.display()
        );
    } else {
        let seconds: f64 = summary.clips.iter().map(|c| c.seconds).sum();
        eprintln!(
            "prepared {} clips ({:.1} s of motion) into {} in {:.1} s; {} files skipped{}",
            summary.clips.len(),
            seconds,
            output.display(),
            start.elapsed().as_secs_f64(),
            summary.skipped.len(),
            if summary.skipped.is_empty() {
                String::new()
            } else {
                format!(" (reasons in {})", output.join("report.txt").display())
            }
        );
    }
    Ok(summary)
}

pub fn run(args: PrepareArgs) -> Result<()> {
    let job = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<JobFile>(&text)
                .with_context(|| format!("{} is not a valid prepare job", path.display()))?
        }
        None => JobFile::default(),
    };
    let Some(kind) = args.kind.or(job.kind) else {
        bail!("say which layout to read: `dyad prepare <beat|interact|synth> <root> -o <cache>`")
    };
    let Some(root) = args.root.or(job.root) else {
        bail!(
            "say where the dataset is: `dyad prepare {} <root> -o <cache>`",
            kind.as_str()
        )
    };
    let Some(output) = args.output.or(job.output) else {
        bail!("say where to write the cache: `-o <cache folder>`")
    };
    let mut settings = job.settings;
    if let Some(seed) = args.seed {
        settings.split_seed = seed;
    }
    run_prepare(kind, &root, &output, &settings, args.overwrite)?;
    Ok(())
}
