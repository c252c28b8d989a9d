//! `dyad train --config <toml> [--set key=value]... [-o RUN_DIR] [--resume | --overwrite]
//! [--seed N] [--threads N] [--backend flex|wgpu|cuda] [--devices N]`: one training run (SPEC 5) with a progress bar
//! (steps/s, loss, ETA); Ctrl-C stops after the current step and writes a checkpoint (a
//! second Ctrl-C aborts at once; checkpoints are atomic, so nothing half-written is left).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_train::config::{self, ConfigSource};
use dyad_train::{
    Backend, Observer, RunMode, StepReport, TrainOptions, TrainSummary, holds_run, train,
};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Experiment config (e.g. experiments/tiny.toml). With --resume it may be left out: the
    /// run folder's config.toml is used.
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// The config as a positional argument: the old spelling of --config, kept working.
    #[arg(hide = true, conflicts_with = "config", value_name = "TOML")]
    pub config_positional: Option<PathBuf>,
    /// Override one config key, e.g. --set train.lr=1e-4 (repeatable; typed like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Run folder [default: runs/<experiment.name>].
    #[arg(short, long, alias = "run-dir", value_name = "RUN_DIR")]
    pub output: Option<PathBuf>,
    /// Continue the run in the run folder from its newest complete checkpoint.
    #[arg(long, conflicts_with = "overwrite")]
    pub resume: bool,
    /// Delete the run in the run folder and start again.
    #[arg(long, conflicts_with = "auto_resume")]
    pub overwrite: bool,
    /// Resume when the run folder holds a run, start a new one otherwise (what sweeps and
    /// re-queued cluster jobs use).
    #[arg(long, conflicts_with = "resume")]
    pub auto_resume: bool,
    /// Backend (wgpu and cuda are cargo features of the binary).
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
    /// Data-parallel devices [default: train.devices of the config].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub devices: Option<usize>,
    /// Bit-reproducible runs on Flex: one CPU thread. Flex sums large tensors in parallel
    /// chunks whose partial sums rayon combines in an order that depends on work stealing, so
    /// with several threads a resumed or repeated run matches only to float rounding.
    #[arg(long, conflicts_with = "threads")]
    pub deterministic: bool,
    /// Root seed of the run (every random stream: data, noise, masks, dropout, initial
    /// weights), as `--set experiment.seed=N` [default: experiment.seed of the config].
    #[arg(long)]
    pub seed: Option<u64>,
    /// CPU threads [default: every core, or RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
}

/// Progress bar and one line per validation and checkpoint.
pub struct BarObserver {
    bar: ProgressBar,
}

impl BarObserver {
    pub fn new() -> Self {
        BarObserver {
            bar: ProgressBar::hidden(),
        }
    }

    /// Removes the bar (before the summary is printed).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for BarObserver {
    fn started(&mut self, start: u64, max_steps: u64, lines: &[String]) {
        for l in lines {
            eprintln!("  {l}");
        }
        self.bar = ProgressBar::new(max_steps);
        self.bar.set_style(
            ProgressStyle::with_template("train {bar:30} {pos}/{len} steps {per_sec} loss {msg} [{elapsed_precise} < {eta_precise}]")
                .expect("valid template"),
        );
        self.bar.set_position(start);
        self.bar.reset_eta();
    }

    fn step(&mut self, report: &StepReport) {
        self.bar.set_position(report.step);
        self.bar.set_message(format!("{:.4}", report.loss()));
    }

    fn validated(&mut self, step: u64, total: f64, best: bool) {
        self.bar.println(format!(
            "step {step}: validation loss {total:.5}{}",
            if best { " (best)" } else { "" }
        ));
    }

    fn message(&mut self, text: &str) {
        if self.bar.is_hidden() {
            eprintln!("{text}");
        } else {
            self.bar.println(text);
        }
    }
}

/// Resolves the config: the given file with overrides, or the run folder's on resume.
fn resolve(args: &TrainArgs) -> Result<(dyad_train::ExperimentConfig, ConfigSource, PathBuf)> {
    let mut overrides = args.overrides.clone();
    if let Some(seed) = args.seed {
        overrides.push(format!("experiment.seed={seed}"));
    }
    let (mut cfg, source) = match args.config.as_ref().or(args.config_positional.as_ref()) {
        Some(path) => config::load(path, &overrides)?,
        None if args.resume || args.auto_resume => {
            let dir = args
                .output
                .clone()
                .context("--resume without a config needs the run folder, -o <run folder>")?;
            let text = std::fs::read_to_string(dir.join("config.toml"))
                .with_context(|| format!("reading {}/config.toml", dir.display()))?;
            let cfg = config::load_str(&text, &overrides)?;
            (
                cfg,
                ConfigSource {
                    files: vec![dir.join("config.toml")],
                    overrides,
                },
            )
        }
        None => {
            bail!("name an experiment config, e.g. `dyad train --config experiments/tiny.toml`")
        }
    };
    if let Some(n) = args.devices {
        cfg.train.devices = n;
        cfg.validate()?;
    }
    let dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(&cfg.experiment.name));
    Ok((cfg, source, dir))
}

/// Prints what a finished run did.
pub fn print_summary(summary: &TrainSummary, dir: &std::path::Path) {
    let best = summary.best.map_or("none".to_string(), |b| {
        format!("{:.5} at step {}", b.loss, b.step)
    });
    eprintln!(
        "{} at step {} ({:.1} windows/s, peak memory {}); best validation loss {best}. Run folder: {} (loss.png, log.jsonl, tensorboard/, checkpoints/, best/)",
        if summary.interrupted {
            "stopped"
        } else {
            "finished"
        },
        summary.end_step,
        summary.windows_per_second,
        summary
            .peak_rss_mb
            .map_or("n/a".to_string(), |m| format!("{m:.0} MiB")),
        dir.display()
    );
}

pub fn run(args: TrainArgs) -> Result<()> {
    if args.deterministic {
        // Before anything starts rayon's global pool (Burn's Flex runs on it).
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build_global()
            .context("--deterministic: rayon's thread pool is already running")?;
    }
    super::args::set_threads(args.threads)?;
    let (cfg, source, dir) = resolve(&args)?;
    let backend = args.backend;
    super::args::check_backend(backend)?;
    let mode = match (args.resume, args.overwrite, args.auto_resume) {
        (true, _, _) => RunMode::Resume,
        (_, true, _) => RunMode::Overwrite,
        (_, _, true) if holds_run(&dir) => RunMode::Resume,
        _ => RunMode::New,
    };
    if mode == RunMode::New && holds_run(&dir) {
        bail!(
            "run folder {} already exists; pass --resume to continue it or --overwrite to replace it",
            dir.display()
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // A second Ctrl-C aborts at once (checkpoints are atomic, nothing half-written stays).
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\naborted");
            std::process::exit(130);
        }
        eprintln!("\nstopping after this step and writing a checkpoint (Ctrl-C again to abort)");
    })
    .context("installing the Ctrl-C handler (stop after the current step)")?;
    eprintln!("training `{}` into {}", cfg.experiment.name, dir.display());
    let options = TrainOptions {
        run_dir: dir.clone(),
        mode,
        backend,
        stop,
    };
    let mut observer = BarObserver::new();
    let summary = train(&cfg, &source, &options, &mut observer)?;
    observer.finish();
    print_summary(&summary, &dir);
    Ok(())
}
