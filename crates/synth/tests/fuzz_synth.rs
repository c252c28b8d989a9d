//! Fuzz target for the synthetic set's config (`dyad synth --config`): every input ends in
//! `Ok` or a typed error: no panic, no hang, no huge allocation (see the data crate's
//! `fuzz_support`).

#[path = "../../data/tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::path::Path;

use dyad_synth::SynthConfig;
use fuzz_support::{Guard, fuzz, label};

#[global_allocator]
static ALLOC: Guard = Guard;

/// Inputs per target in `cargo test`.
const CI_CASES: u64 = 3000;

fn cases_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fuzz_cases"))
}

fn text(bytes: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(bytes).map_err(|_| "Utf8: not UTF-8".to_string())
}

#[test]
fn fuzz_synth_config() {
    let seeds = vec![
        toml::to_string(&SynthConfig::default())
            .unwrap()
            .into_bytes(),
    ];
    let dict: &[&[u8]] = &[b" = ", b"[", b"]", b"true", b"false", b"\"", b"-1", b"1e9"];
    fuzz("synth_config", CI_CASES, seeds, dict, cases_dir(), |b| {
        SynthConfig::from_toml(text(b)?, "synth.toml")
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}
