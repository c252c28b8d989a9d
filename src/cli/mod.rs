//! Subcommands. Raw arguments are parsed once by clap here and handed to each command's
//! `run` as a typed struct.

mod features;
mod inspect;
mod prepare;
mod quickstart;
mod retarget;
mod sweep;
mod synth;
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
        Command::Quickstart(args) => quickstart::run(args),
        Command::View(args) => view::run(args),
    }
}
