//! Fuzz targets for the trainer's text inputs: experiment configs (TOML, after `extends` is
//! resolved) with `--set` overrides (sweep files: `crates/sweep/tests/fuzz_sweep.rs`). Every
//! input ends in `Ok` or a typed
//! error: no panic, no hang, no huge allocation (see the data crate's `fuzz_support`).

#[path = "../../data/tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::path::PathBuf;

use dyad_train::config;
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
fn fuzz_experiment_config() {
    let seeds: Vec<Vec<u8>> = ["tiny.toml", "paper.toml", "ablations/wo_traj.toml"]
        .iter()
        .map(|f| {
            let (cfg, _) = config::load(&repo().join("experiments").join(f), &[]).unwrap();
            cfg.to_toml().into_bytes()
        })
        .collect();
    let dict: &[&[u8]] = &[
        b"[train]\n",
        b"[model.transformer]\n",
        b"[[data.sources]]\n",
        b"max_steps = ",
        b"batch_size = ",
        b"lr = ",
        b"d_model = ",
        b"n_heads = ",
        b"extends = \"base.toml\"\n",
        b" = nan\n",
        b" = -inf\n",
        b"\"\\u0000\"",
        b"[[",
        b"]]",
    ];
    // Half the inputs carry a `--set` too (from the input's last line).
    fuzz(
        "experiment_config",
        CI_CASES,
        seeds,
        dict,
        &cases_dir(),
        |b| {
            let t = text(b)?;
            let overrides: Vec<String> = match t.rsplit_once('\n') {
                Some((_, last)) if b.len() % 2 == 0 && last.contains('=') => vec![last.to_string()],
                _ => Vec::new(),
            };
            config::load_str(t, &overrides)
                .map(|_| ())
                .map_err(|e| label(&e))
        },
    );
}
