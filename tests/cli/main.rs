//! The command line end to end: one test binary (one link of the whole workspace instead of
//! one per file), a module per command or concern. Each test runs the built `dyad` binary
//! (`CARGO_BIN_EXE_dyad`) on fixtures it makes in a temporary folder.
//!
//! Run one module with a name filter: `cargo test --workspace --test cli generate::`.

mod errors_doc;
mod eval;
mod failures;
mod features;
mod generate;
mod inspect;
mod kill;
mod kill_common;
mod lda;
mod metrics;
mod retarget;
mod standardise;
mod synth;
mod train;
mod view;
