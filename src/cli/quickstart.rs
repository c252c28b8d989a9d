//! `dyad quickstart [-o out/quickstart] [--steps N]`: the whole chain that exists so far, on
//! data it makes itself — synthesize the two-person set, prepare it into a cache, cut training
//! windows, and train both models with `experiments/tiny.toml` (written into the output folder
//! with `base.toml`, so the run is reproducible from there). Generation, evaluation and tables
//! join this command as those parts land.

use super::prepare::run_prepare;
use anyhow::{Context, Result};
use clap::Args;
use dyad_data::dataset::prepare::{PrepareConfig, open_verified};
use dyad_data::dataset::{DatasetKind, Split, WindowConfig, WindowDataset};
use dyad_data::synth::{SynthConfig, generate};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct QuickstartArgs {
    /// Folder for everything the quickstart writes.
    #[arg(short, long, default_value = "out/quickstart")]
    pub output: PathBuf,
    /// Root seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Training steps of the tiny run (experiments/tiny.toml says 300).
    #[arg(long)]
    pub steps: Option<u64>,
}

/// The experiment configs the quickstart trains with (the repository's own files).
const BASE_TOML: &str = include_str!("../../experiments/base.toml");
const TINY_TOML: &str = include_str!("../../experiments/tiny.toml");

pub fn run(args: QuickstartArgs) -> Result<()> {
    let t0 = Instant::now();
    let (data, cache) = (args.output.join("synth"), args.output.join("cache"));
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;

    eprintln!(
        "[1/4] synthesizing the two-person dataset into {}",
        data.display()
    );
    let synth = SynthConfig {
        seed: args.seed,
        ..SynthConfig::default()
    };
    generate(&synth, &data, &mut |_| {}).context("synthesizing the dataset")?;

    eprintln!("[2/4] preparing it into {}", cache.display());
    let config = PrepareConfig {
        split_seed: args.seed,
        ..PrepareConfig::default()
    };
    run_prepare(DatasetKind::Synth, &data, &cache, &config, false)?;

    eprintln!("[3/4] cutting training windows");
    let cache = open_verified(&cache)?;
    for split in [Split::Train, Split::Test] {
        let clips = Arc::new(cache.load_clips(Some(split))?);
        let windows = WindowDataset::new(clips.clone(), WindowConfig::default(), 0, args.seed);
        let pairs = clips.iter().filter(|c| c.persons.len() == 2).count();
        let mean_activity = if windows.is_empty() {
            0.0
        } else {
            (0..windows.len())
                .filter_map(|i| windows.get(i))
                .map(|w| f64::from(w.activity))
                .sum::<f64>()
                / windows.len() as f64
        };
        eprintln!(
            "  {}: {} clips ({pairs} two-person), {} windows of {} frames, mean activity {:.2}",
            split.as_str(),
            clips.len(),
            windows.len(),
            windows.config().span(),
            mean_activity
        );
    }

    eprintln!("[4/4] training the tiny config (both models) on it");
    let configs = args.output.join("config");
    std::fs::create_dir_all(&configs)
        .with_context(|| format!("cannot create {}", configs.display()))?;
    std::fs::write(configs.join("base.toml"), BASE_TOML)
        .context("writing the quickstart's base.toml")?;
    std::fs::write(configs.join("tiny.toml"), TINY_TOML)
        .context("writing the quickstart's tiny.toml")?;
    let cache_path = cache.dir.display().to_string().replace('\\', "/");
    let mut overrides = vec![
        format!("experiment.seed={}", args.seed),
        format!("data.sources.0.path={cache_path:?}"),
        format!("data.sources.1.path={cache_path:?}"),
    ];
    if let Some(steps) = args.steps {
        overrides.push(format!("train.max_steps={steps}"));
        overrides.push(format!("train.warmup_steps={}", (steps / 10).min(20)));
    }
    let (cfg, source) = dyad_train::config::load(&configs.join("tiny.toml"), &overrides)?;
    let run = args.output.join("runs").join(&cfg.experiment.name);
    let options = dyad_train::TrainOptions {
        run_dir: run.clone(),
        mode: dyad_train::RunMode::Overwrite,
        backend: dyad_train::Backend::Flex,
        stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    };
    let mut observer = super::train::BarObserver::new();
    let summary = dyad_train::train(&cfg, &source, &options, &mut observer)?;
    observer.finish();
    super::train::print_summary(&summary, &run);
    if let (Some(first), Some(last)) = (summary.validations.first(), summary.validations.last()) {
        eprintln!(
            "  validation loss {:.4} at step {} -> {:.4} at step {}",
            first.1, first.0, last.1, last.0
        );
    }
    eprintln!(
        "done in {:.1} s. Loss curve: {}. Generation, evaluation and tables join here as they are built. Manifest: {}",
        t0.elapsed().as_secs_f64(),
        run.join("loss.png").display(),
        cache.dir.join("manifest.csv").display()
    );
    Ok(())
}
