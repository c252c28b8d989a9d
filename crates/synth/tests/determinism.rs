//! `dyad synth` is reproducible bit for bit: the same config gives the same bytes in every
//! file, and a different seed changes them.

use dyad_synth::{SynthConfig, generate};
use std::collections::BTreeMap;
use std::path::Path;

fn small(seed: u64) -> SynthConfig {
    SynthConfig {
        seed,
        pairs: 1,
        seconds: 16.0,
        beat_clips: 1,
        beat_seconds: 3.0,
        beat_speakers: 1,
        ..SynthConfig::default()
    }
}

/// Every file under `root`, by relative path, with its bytes.
fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/");
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    generate(&small(11), a.path(), &mut |_| {}).unwrap();
    generate(&small(11), b.path(), &mut |_| {}).unwrap();
    generate(&small(12), c.path(), &mut |_| {}).unwrap();
    let (fa, fb, fc) = (files(a.path()), files(b.path()), files(c.path()));
    // 2 BVH + 2 WAV, 1 BEAT BVH + WAV, split CSV, truth BVH, sidecar.
    assert_eq!(fa.len(), 9, "{:?}", fa.keys().collect::<Vec<_>>());
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (name, bytes) in &fa {
        assert!(
            bytes == &fb[name],
            "{name} differs between two runs with the same seed"
        );
    }
    // Another seed: the motion and audio files change (names may too: actors are drawn).
    let changed = fa
        .iter()
        .filter(|(n, bytes)| fc.get(*n).is_none_or(|o| o != *bytes))
        .count();
    assert!(
        changed >= 7,
        "only {changed} files changed with another seed"
    );
}

#[test]
fn rerunning_into_a_previous_set_replaces_it_without_stale_files() {
    let dir = tempfile::tempdir().unwrap();
    let two = SynthConfig {
        pairs: 2,
        ..small(3)
    };
    generate(&two, dir.path(), &mut |_| {}).unwrap();
    assert_eq!(files(&dir.path().join("interact")).len(), 8);
    let mut lines = Vec::new();
    generate(&small(3), dir.path(), &mut |l| lines.push(l.to_string())).unwrap();
    assert_eq!(
        files(&dir.path().join("interact")).len(),
        4,
        "the second conversation's files are gone"
    );
    assert_eq!(lines.len(), 2, "one progress line per clip: {lines:?}");
    // The sidecar reads back to what generate returned, and a broken one is a clear error.
    let truth = dyad_synth::SynthTruth::load(dir.path()).unwrap();
    assert_eq!(truth.conversations.len(), 1);
    std::fs::write(dir.path().join("synth_truth.json"), "{\"format\": 1}").unwrap();
    let err = dyad_synth::SynthTruth::load(dir.path())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("synth_truth.json") && err.contains("missing field"),
        "{err}"
    );
}
