//! Subcommands. Raw arguments are parsed once by clap here and handed to each command's
//! `run` as a typed struct.

pub mod features;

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
    /// Speech features of one WAV file as CSV, one row per motion frame.
    Features(features::FeaturesArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Features(args) => features::run(args),
    }
}
