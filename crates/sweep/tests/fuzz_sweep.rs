//! Fuzz target for sweep files: every input ends in `Ok` or a typed error: no panic, no hang,
//! no huge allocation (see the data crate's `fuzz_support`). Builds without Burn.

#[path = "../../data/tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::path::{Path, PathBuf};

use dyad_sweep::SweepSpec;
use fuzz_support::{Guard, fuzz, label};

#[global_allocator]
static ALLOC: Guard = Guard;

const CI_CASES: u64 = 2000;

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn cases_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fuzz_cases"))
}

fn text(bytes: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(bytes).map_err(|_| "Utf8: not UTF-8".to_string())
}

#[test]
fn fuzz_sweep_file() {
    let dir = repo().join("experiments/sweeps");
    let seeds: Vec<Vec<u8>> = ["ablation.toml", "lr_width.toml"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    let dict: &[&[u8]] = &[
        b"[grid]\n",
        b"[[runs]]\n",
        b"name = ",
        b"base = \"../tiny.toml\"\n",
        b"set = [\"train.lr=1\"]\n",
        b"\"train.lr\" = [1e-4, 5e-4]\n",
        b"jobs = ",
        b"[slurm]\n",
        b"config = ",
        b"\"a.b.c\"",
    ];
    let path = dir.join("fuzz.toml");
    fuzz("sweep_file", CI_CASES, seeds, dict, &cases_dir(), |b| {
        SweepSpec::parse(text(b)?, Path::new(&path))
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}
