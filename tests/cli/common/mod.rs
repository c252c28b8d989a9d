//! What every CLI test module shares: the `dyad` binary with a clean environment, the checks
//! of a finished command, and the fixtures ([`fixtures`]: synthetic sets, prepared caches and
//! tiny trained models, each built once per test run and shared).
//!
//! [`kill`] holds the kill schedule and the soundness checks of what a killed process leaves
//! (the kill and failure tests).

pub mod fixtures;
pub mod kill;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The built `dyad` binary on Burn's CPU backend, with no failpoint inherited from the
/// environment.
pub fn dyad() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dyad"));
    c.env("BURN_DEVICE", "flex").env_remove("DYAD_FAILPOINT");
    c
}

/// [`dyad`] on one rayon thread: Flex's parallel sums then have one order, so runs repeat bit
/// for bit.
pub fn dyad_serial() -> Command {
    let mut c = dyad();
    c.env("RAYON_NUM_THREADS", "1");
    c
}

/// `dyad <args>`, run to its end.
pub fn dyad_output(args: &[&str]) -> Output {
    dyad().args(args).output().expect("the dyad binary runs")
}

/// The repository root (`experiments/`, `docs/`).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A command's stderr as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A command that must have succeeded (panics with its stderr otherwise); its stderr.
pub fn ok(out: Output) -> String {
    stderr(&succeeded(out))
}

/// A command that must have succeeded (panics with its stderr otherwise), as it ran.
pub fn succeeded(out: Output) -> Output {
    assert!(out.status.success(), "{}", stderr(&out));
    out
}

/// A command that must have failed (panics with its stderr otherwise); its stderr.
pub fn failed(out: Output) -> String {
    let err = stderr(&out);
    assert!(
        !out.status.success(),
        "expected a failure, got success: {err}"
    );
    err
}

/// Runs a command that must succeed; its stderr (panics naming the command otherwise).
pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("the dyad binary runs");
    let err = stderr(&out);
    assert!(out.status.success(), "{cmd:?} failed:\n{err}");
    err
}

/// A JSON file, parsed.
pub fn json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The `.wav` files under `dir` (any depth), sorted.
pub fn wavs(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "wav") {
                found.push(p);
            }
        }
    }
    found.sort();
    found
}
