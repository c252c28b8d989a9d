//! The command line end to end: one test binary (one link of the whole workspace instead of
//! one per file), a module per command or concern. Each test runs the built `dyad` binary
//! (`CARGO_BIN_EXE_dyad`) through [`common::dyad`]; the synthetic sets, caches and tiny trained
//! models they read are made once per test run and shared ([`common::fixtures`]).
//!
//! Run one module with a name filter: `cargo test --workspace --test cli generate::`.

mod backend;
mod common;
mod errors_doc;
mod eval;
mod failures;
mod features;
mod generate;
mod inspect;
mod kill;
mod lda;
mod metrics;
mod policy;
mod quickstart;
mod retarget;
mod standardise;
mod synth;
mod train;
mod view;
