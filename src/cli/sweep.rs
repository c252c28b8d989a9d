//! `dyad sweep <sweep.toml> [--jobs N] [--slurm out.sh] [--dry-run] [--overwrite] [--only a,b]
//! [-o DIR] [--threads N]`: expand a base config and a grid / list of variants into named runs with a
//! manifest, check every run's config, then run them here (N at a time, each a `dyad train`
//! child process with its own log), print the commands, or write a Slurm array script.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_sweep::{Launch, RunOptions, SlurmOptions, SweepRun, SweepSpec};
use dyad_train::config;

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep file (e.g. experiments/sweeps/ablation.toml).
    pub sweep: PathBuf,
    /// Runs at the same time (local), or the array's parallelism with --slurm [default: 1].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub jobs: Option<usize>,
    /// Write a Slurm array script here instead of running.
    #[arg(long, value_name = "SCRIPT")]
    pub slurm: Option<PathBuf>,
    /// Print the commands and what would be skipped; run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Run again (from step 0) even the runs the manifest lists as done.
    #[arg(long, alias = "force")]
    pub overwrite: bool,
    /// Only these runs (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Output folder [default: the sweep file's `out`, else runs/sweeps].
    #[arg(short, long, alias = "out", value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// CPU threads of each run (`dyad train --threads`) [default: every core, or
    /// RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
}

pub fn run(args: SweepArgs) -> Result<()> {
    let mut spec = SweepSpec::load(&args.sweep)?;
    if let Some(out) = args.output.clone() {
        spec.out = out;
    }
    let sweep = spec.expand()?;
    for r in &sweep.runs {
        config::load(&r.config, &r.overrides)
            .with_context(|| format!("sweep run `{}` ({})", r.name, r.config.display()))?;
    }
    let exe = std::env::current_exe().context("locating the dyad binary")?;
    let build = |run: &SweepRun, launch: Launch| {
        let mut c = Command::new(&exe);
        c.arg("train").arg("--config").arg(&run.config);
        if let Some(n) = args.threads {
            c.arg("--threads").arg(n.to_string());
        }
        for o in &run.overrides {
            c.arg("--set").arg(o);
        }
        c.arg("--output").arg(&run.run_dir);
        // New and retried runs continue a run folder that holds a checkpoint (a crashed or
        // re-queued job) and start one otherwise; a changed run starts again.
        c.arg(match launch {
            Launch::Redo => "--overwrite",
            Launch::New | Launch::Retry => "--auto-resume",
        });
        c
    };
    let options = RunOptions {
        jobs: args.jobs.unwrap_or(1),
        force: args.overwrite,
        only: args.only.clone(),
    };
    eprintln!(
        "sweep `{}`: {} runs into {}",
        sweep.name,
        sweep.runs.len(),
        sweep.dir.display()
    );
    if args.dry_run {
        for line in dyad_sweep::dry_run(&sweep, &options, build)? {
            println!("{line}");
        }
        return Ok(());
    }
    if let Some(script) = &args.slurm {
        let opts = SlurmOptions::from_spec(
            &spec,
            args.jobs,
            std::env::current_dir().context("reading the working directory")?,
        );
        dyad_sweep::write_slurm(&sweep, &opts, build, script)?;
        eprintln!(
            "wrote {} (submit with `sbatch {}`); manifest in {}",
            script.display(),
            script.display(),
            sweep.dir.display()
        );
        return Ok(());
    }
    let outcome = dyad_sweep::run(&sweep, &options, build, |p| eprintln!("{p}"))?;
    eprintln!(
        "{} done, {} skipped, {} failed; manifest {}",
        outcome.done,
        outcome.skipped,
        outcome.failures.len(),
        sweep.dir.join("manifest.csv").display()
    );
    if !outcome.failures.is_empty() {
        let names: Vec<String> = outcome
            .failures
            .iter()
            .map(|f| format!("{} (log {})", f.name, f.log.display()))
            .collect();
        bail!(
            "{} of {} runs failed: {}",
            outcome.failures.len(),
            sweep.runs.len(),
            names.join(", ")
        );
    }
    Ok(())
}
