//! `dyad synth -o <dir> [--pairs N] [--seconds S] [--seed K] [--beat-clips N] [--beat-seconds S]
//! [--config synth.toml] [--overwrite]`: writes the synthetic dataset (SPEC 3.3) in the InterAct and BEAT
//! layouts plus `synth_truth.json`. Flags override the config file, which overrides the
//! defaults of `dyad_synth::SynthConfig`.

use anyhow::{Context, Result};
use clap::Args;
use dyad_synth::{SynthConfig, generate};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output directory (new or empty; a previous synthetic set only with --overwrite).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Two-person conversations (InterAct layout) [default: 4].
    #[arg(long)]
    pub pairs: Option<usize>,
    /// Seconds per conversation, at least 16 [default: 20].
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Root seed [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Single-person clips (BEAT layout, 120 fps) [default: 2].
    #[arg(long)]
    pub beat_clips: Option<usize>,
    /// Seconds per BEAT clip [default: 8].
    #[arg(long)]
    pub beat_seconds: Option<f64>,
    /// A TOML file with any `SynthConfig` keys (seed, pairs, seconds, beat_clips, beat_seconds,
    /// beat_speakers, beat_split_csv, actors, syllable_rate, turn_seconds,
    /// backchannel_probability, listener_nod_probability, noise_amplitude, walk_speed,
    /// interactions); unknown keys are errors.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replace a previous synthetic set at the output.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: SynthArgs) -> Result<()> {
    let mut cfg = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read synth config {}", path.display()))?;
            SynthConfig::from_toml(&text, &path.display().to_string())?
        }
        None => SynthConfig::default(),
    };
    if let Some(v) = args.pairs {
        cfg.pairs = v;
    }
    if let Some(v) = args.seconds {
        cfg.seconds = v;
    }
    if let Some(v) = args.seed {
        cfg.seed = v;
    }
    if let Some(v) = args.beat_clips {
        cfg.beat_clips = v;
    }
    if let Some(v) = args.beat_seconds {
        cfg.beat_seconds = v;
    }
    cfg.validate()?;
    super::args::refuse_existing(&args.output, args.overwrite)?;
    let started = Instant::now();
    let bar = ProgressBar::new((cfg.pairs + cfg.beat_clips) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}")
            .expect("a valid progress template"),
    );
    let truth = generate(&cfg, &args.output, &mut |line| {
        // The bar is hidden when stderr is not a terminal; the lines still go to the log.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    eprintln!(
        "wrote {} conversations and {} BEAT clips to {} in {:.1} s (seed {})",
        truth.conversations.len(),
        truth.beat.len(),
        args.output.display(),
        started.elapsed().as_secs_f64(),
        cfg.seed
    );
    Ok(())
}
