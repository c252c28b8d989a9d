//! `dyad` — the command line over the dyad crates. Each subcommand lives in its own file
//! under `cli/`; this file only parses arguments and reports errors.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    // A bad DYAD_FAILPOINT (a test setting) is refused before any work starts.
    if let Err(e) = dyad_fs::failpoint::check_env() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    // And a bad DYAD_MATMUL (the inference matmuls' precision) before any model runs.
    if let Err(e) = dyad_model::check_matmul_env() {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    // Freed tensor buffers stay in the heap for the next op instead of going back to the
    // kernel page by page: 17 % of an inference window, 18 % of a paper-size training step
    // at batch 64 (dyad_model::allocator).
    dyad_model::allocator::keep_freed_memory();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", one_line(&err));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, `context: cause: cause`, leaving out a cause whose
/// text the line already holds (library errors often show their source in their message).
fn one_line(err: &anyhow::Error) -> String {
    let mut line = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}
