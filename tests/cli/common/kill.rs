//! The kill tests' schedule (how many kills, seeded moments) and the checks that a run folder
//! or cache left by a killed process is sound (the kill and failure tests).

use std::path::{Path, PathBuf};

/// Kills per command: `DYAD_KILLS` (default 3).
pub fn kills() -> usize {
    std::env::var("DYAD_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3)
}

/// Training steps of a run that is killed `kills` times: long enough that the schedule's
/// random kills and its last failpoint (a run's second checkpoint after the relaunches) are
/// still ahead when the trainer runs fast. With 4 + 2 * kills steps (2 + 2 * kills for the
/// sweep) runs finished before their kills once training got faster (parallel dropout masks,
/// the allocator setting).
pub fn kill_steps(kills: usize) -> usize {
    10 + 4 * kills
}

/// The schedule's seed: `DYAD_KILL_SEED` (default fixed).
pub fn seed() -> u64 {
    std::env::var("DYAD_KILL_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed)
}

/// A small xorshift generator for kill moments.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(dyad_fs::seed::GOLDEN) | 1)
    }

    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Checks that every checkpoint folder of `run` that `--resume` could pick is complete (its
/// marker lists files of the sizes found, `state.json` parses); returns the newest step (0
/// when there is none).
pub fn check_checkpoints(run: &Path, context: &str) -> u64 {
    let mut newest = 0;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(run.join("checkpoints"))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("step-"))
        .map(|e| e.path())
        .collect();
    if run.join("best").exists() {
        dirs.push(run.join("best"));
    }
    for dir in dirs {
        let marker = std::fs::read(dir.join("COMPLETE"))
            .unwrap_or_else(|_| panic!("{context}: {} has no COMPLETE marker", dir.display()));
        let files: std::collections::BTreeMap<String, u64> = serde_json::from_slice(&marker)
            .unwrap_or_else(|e| panic!("{context}: {}/COMPLETE: {e}", dir.display()));
        for (file, size) in &files {
            let found = std::fs::metadata(dir.join(file)).map(|m| m.len()).ok();
            assert_eq!(found, Some(*size), "{context}: {}/{file}", dir.display());
        }
        let state: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("state.json")).unwrap())
                .unwrap_or_else(|e| panic!("{context}: {}/state.json: {e}", dir.display()));
        if dir.file_name().is_some_and(|n| n != "best") {
            newest = newest.max(state["step"].as_u64().unwrap());
        }
    }
    newest
}

/// `None` when `cache` has no header (an unfinished prepare); otherwise it must open and every
/// clip must load: the number of clips.
pub fn check_cache(cache: &Path) -> Option<usize> {
    use dyad_data::dataset::cache::Cache;
    if !cache.join("cache.json").is_file() {
        return None;
    }
    let opened =
        Cache::open(cache, None).unwrap_or_else(|e| panic!("a cache with a header must open: {e}"));
    let clips = opened
        .load_clips(None)
        .unwrap_or_else(|e| panic!("a cache with a header must load: {e}"));
    Some(clips.len())
}
