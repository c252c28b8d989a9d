//! `dyad` — the command line over the dyad crates. Each subcommand lives in its own file
//! under `cli/`; this file only parses arguments and reports errors.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    // A bad DYAD_FAILPOINT (a test setting) is refused before any work starts.
    if let Err(e) = dyad_data::failpoint::check_env() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
