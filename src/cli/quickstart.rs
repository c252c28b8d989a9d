//! `dyad quickstart [-o out/quickstart]`: the whole chain that exists so far, on data it makes
//! itself — synthesize the two-person set, prepare it into a cache, cut training windows and
//! report what a training run would see. (Training, generation, evaluation and tables join
//! this command as those parts land.)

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
}

pub fn run(args: QuickstartArgs) -> Result<()> {
    let t0 = Instant::now();
    let (data, cache) = (args.output.join("synth"), args.output.join("cache"));
    std::fs::create_dir_all(&args.output).with_context(|| format!("cannot create {}", args.output.display()))?;

    eprintln!("[1/3] synthesizing the two-person dataset into {}", data.display());
    let synth = SynthConfig { seed: args.seed, ..SynthConfig::default() };
    generate(&synth, &data, &mut |_| {}).context("synthesizing the dataset")?;

    eprintln!("[2/3] preparing it into {}", cache.display());
    let config = PrepareConfig { split_seed: args.seed, ..PrepareConfig::default() };
    run_prepare(DatasetKind::Synth, &data, &cache, &config, false)?;

    eprintln!("[3/3] cutting training windows");
    let cache = open_verified(&cache)?;
    for split in [Split::Train, Split::Test] {
        let clips = Arc::new(cache.load_clips(Some(split))?);
        let windows = WindowDataset::new(clips.clone(), WindowConfig::default(), 0, args.seed);
        let pairs = clips.iter().filter(|c| c.persons.len() == 2).count();
        let mean_activity = if windows.is_empty() {
            0.0
        } else {
            (0..windows.len()).filter_map(|i| windows.get(i)).map(|w| f64::from(w.activity)).sum::<f64>() / windows.len() as f64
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
    eprintln!(
        "done in {:.1} s. Next steps land here as they are built: training, generation, evaluation. \
         Manifest: {}",
        t0.elapsed().as_secs_f64(),
        cache.dir.join("manifest.csv").display()
    );
    Ok(())
}
