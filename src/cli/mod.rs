//! Subcommands. Raw arguments are parsed once by clap here and handed to each command's
//! `run` as a typed struct.
//!
//! # The policy every command follows
//! `docs/cli.md` writes it down (inputs positional, outputs `-o/--output`, `--model` and
//! `--config` flags, `--overwrite`, `--seed`, `--threads`, value enums, ranges checked by
//! clap) and `tests/cli/policy.rs` checks it on every subcommand's `--help`; a new command is
//! entered in that test's table. One command, one file `cli/<cmd>.rs` with `<Cmd>Args` and
//! `run`, registered below with two lines (its `mod` and its `Command` variant + `run` arm);
//! the shared value parsers, `--threads` and the `--overwrite` refusal are in `args.rs`.
//! Errors are `anyhow` with context naming the file or flag; `main` prints one line.

mod args;
mod bench;
mod bench_train;
mod eval;
mod export;
mod features;
mod generate;
mod inspect;
mod metrics;
mod prepare;
mod quickstart;
mod retarget;
mod sweep;
mod synth;
mod table;
mod train;
mod view;

use clap::{Parser, Subcommand};

/// Real-time co-speech two-person interaction generation.
#[derive(Debug, Parser)]
#[command(name = "dyad", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

// One value per process, parsed once: the size of its largest variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a BVH file's joints, frames, fps, duration, channel layout and problems.
    Inspect(inspect::InspectArgs),
    /// Retarget a BVH file of any skeleton onto the 65-joint rig.
    Retarget(retarget::RetargetArgs),
    /// Speech features of one WAV file as CSV, one row per motion frame.
    Features(features::FeaturesArgs),
    /// Write the synthetic two-person dataset (InterAct and BEAT layouts, ground truth).
    Synth(synth::SynthArgs),
    /// Turn a dataset (beat, interact, synth) into a versioned cache with a manifest.
    Prepare(prepare::PrepareArgs),
    /// Train the motion denoiser and/or the trajectory model from an experiment config.
    Train(train::TrainArgs),
    /// Expand a sweep file into runs and run them (here or as a Slurm array).
    Sweep(sweep::SweepArgs),
    /// Write an inference bundle (safetensors weights + manifest) from a run or checkpoint.
    Export(export::ExportArgs),
    /// Generate both persons' motion from two voices (BVH, WAV, npz, timing, previews).
    Generate(generate::GenerateArgs),
    /// Time the denoiser and the whole two-person step (per window, real-time factor).
    Bench(bench::BenchArgs),
    /// Score generated BVH + WAV files against a reference set with every metric.
    Metrics(metrics::MetricsArgs),
    /// Generate a whole test split as the paper evaluates and score it (results.json).
    Eval(eval::EvalArgs),
    /// Render one of the paper's tables from `dyad eval` results (Markdown, CSV, LaTeX).
    Table(table::TableArgs),
    /// Run the whole chain on the built-in synthetic data.
    Quickstart(quickstart::QuickstartArgs),
    /// One offline HTML page: both persons in 3D with their audio.
    View(view::ViewArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect(args) => inspect::run(args),
        Command::Retarget(args) => retarget::run(args),
        Command::Features(args) => features::run(args),
        Command::Synth(args) => synth::run(args),
        Command::Prepare(args) => prepare::run(args),
        Command::Train(args) => train::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Metrics(args) => metrics::run(args),
        Command::Table(args) => table::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Quickstart(args) => quickstart::run(args),
        Command::Export(args) => export::run(args),
        Command::Generate(args) => generate::run(args),
        Command::Bench(args) => bench::run(args),
        Command::View(args) => view::run(args),
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn the_command_line_definition_is_consistent() {
        // Catches conflicting flags, duplicate short options, bad defaults at test time.
        super::Cli::command().debug_assert();
    }
}
