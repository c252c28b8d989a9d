//! The synthetic set's couplings, measured as issue 22 asks: with the evaluator's own quality
//! battery, on the ground truth of the default set (`dyad synth` defaults) as `dyad prepare`
//! splits it. Each figure fails its floor when the coupling it reads breaks: the generator
//! before issue 22 (version 1) gave a speak/listen hand-speed ratio of 1.19 and a BA_gain of
//! about 0 on the same split.
//!
//! The head-turn latency (issue 22: the listener's head turns toward the new speaker within
//! 1 s) is measured here per turn change, beside the battery's turn response (which counts
//! the turns within 1 s): the time from the turn change to the first frame on which the new
//! listener's twist has moved 10 deg towards the new speaker (`quality/turns.rs`'s
//! definitions). `cargo test --workspace synth_couplings -- --nocapture` prints every figure
//! (docs/metrics.md, "Measured on the default synthetic set").

use std::path::Path;

use dyad_data::dataset::prepare::{PrepareConfig, scan};
use dyad_data::dataset::{DatasetKind, Split};
use dyad_data::skeleton::Skeleton;
use dyad_eval::files::{LoadOptions, load_dir};
use dyad_eval::metrics::quality::turns::{
    NEEDS_TURN_DEG, TURN_DEG, turn_changes, twist_and_bearing,
};
use dyad_eval::score::{ScoreConfig, reference_values};
use dyad_eval::{ClipSample, Metric};
use dyad_synth::SynthConfig;
use std::collections::BTreeMap;

/// Per turn change that needs a turn (the new speaker at least [`NEEDS_TURN_DEG`] to one side
/// of the new listener), the seconds until the listener's twist has moved [`TURN_DEG`]
/// towards it; `None` when it has not within 3 s (or by the clip's end).
fn turn_latencies(rig: &Skeleton, clips: &[ClipSample]) -> Vec<Option<f64>> {
    let mut out = Vec::new();
    for c in clips.iter().filter(|c| c.is_pair()) {
        let (a, b) = (&c.persons[0], &c.persons[1]);
        for (x, y) in [(a, b), (b, a)] {
            let fps = x.positions.fps();
            let (twist, bearing) = twist_and_bearing(rig, &x.positions, &y.positions).unwrap();
            for t0 in turn_changes(&x.voice, &y.voice, fps) {
                if t0 >= twist.len() || bearing[t0].abs() < NEEDS_TURN_DEG {
                    continue;
                }
                let side = bearing[t0].signum();
                let end = (t0 + (3.0 * fps).round() as usize).min(twist.len() - 1);
                out.push(
                    (t0 + 1..=end)
                        .find(|&f| side * (twist[f] - twist[t0]) >= TURN_DEG)
                        .map(|f| (f - t0) as f64 / fps),
                );
            }
        }
    }
    out
}

/// The battery on the ground truth of the default set's two-person clips of `split`, read
/// from the files `dyad synth` wrote exactly as `dyad metrics` reads them, and the turn
/// latencies ([`turn_latencies`]) of those clips.
fn battery(root: &Path, split: Split) -> (BTreeMap<Metric, f64>, Vec<Option<f64>>) {
    let scanned = scan(
        DatasetKind::Synth,
        root,
        PrepareConfig::default().split_seed,
    )
    .unwrap();
    let dir = root.join(format!("metrics-{split:?}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut clips = 0;
    for c in scanned
        .clips
        .iter()
        .filter(|c| c.split == split && c.persons.len() == 2)
    {
        for (tag, p) in ["a", "b"].iter().zip(&c.persons) {
            std::fs::copy(&p.bvh, dir.join(format!("{}.{tag}.bvh", c.name))).unwrap();
            std::fs::copy(&p.wav, dir.join(format!("{}.{tag}.wav", c.name))).unwrap();
        }
        clips += 1;
    }
    assert!(clips > 0, "no two-person {split:?} clip");
    let rig = Skeleton::mixamo();
    let set = load_dir(&dir, &LoadOptions::default(), &rig, &mut |_| {}).unwrap();
    assert!(set.problems.is_empty(), "{:?}", set.problems);
    assert_eq!(set.clips.len(), clips);
    let values = reference_values(&rig, &set.clips, &ScoreConfig::default());
    let latencies = turn_latencies(&rig, &set.clips);
    eprintln!("{split:?} split, {clips} two-person clip(s), the ground truth's battery:");
    for (m, v) in &values {
        eprintln!("  {} {v:.4}", m.key());
    }
    eprintln!("  turn latencies, s: {latencies:?}");
    (values, latencies)
}

/// The median of the latencies, a turn never made counting as infinitely late.
fn median_latency(latencies: &[Option<f64>]) -> f64 {
    let mut v: Vec<f64> = latencies
        .iter()
        .map(|l| l.unwrap_or(f64::INFINITY))
        .collect();
    assert!(!v.is_empty(), "no turn change that needs a turn");
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_default_sets_ground_truth_shows_couplings_the_battery_can_measure() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("synth");
    dyad_synth::generate(&SynthConfig::default(), &root, &mut |_| {}).unwrap();
    let get = |m: &BTreeMap<Metric, f64>, k: Metric| {
        *m.get(&k)
            .unwrap_or_else(|| panic!("{} missing: {m:?}", k.key()))
    };
    // The test split: the thresholds.
    let (test, latencies) = battery(&root, Split::Test);
    let (ratio, gain) = (get(&test, Metric::SpeakListen), get(&test, Metric::BaGain));
    let (facing, turns) = (
        get(&test, Metric::ListenerFacing),
        get(&test, Metric::TurnResponse),
    );
    assert!(ratio >= 2.0, "speak/listen hand speed {ratio}");
    assert!(gain >= 0.10, "BA_gain {gain}");
    assert!(facing >= 0.70, "listener facing the speaker {facing}");
    assert!(turns >= 0.75, "turn response {turns}");
    let median = median_latency(&latencies);
    assert!(
        median <= 1.0,
        "median turn latency {median} s: {latencies:?}"
    );
    // The training clips couple as strongly (not one lucky test clip).
    let (train, latencies) = battery(&root, Split::Train);
    let (ratio, gain) = (
        get(&train, Metric::SpeakListen),
        get(&train, Metric::BaGain),
    );
    let (facing, turns) = (
        get(&train, Metric::ListenerFacing),
        get(&train, Metric::TurnResponse),
    );
    assert!(ratio >= 1.8, "train speak/listen hand speed {ratio}");
    assert!(gain >= 0.10, "train BA_gain {gain}");
    assert!(facing >= 0.70, "train listener facing the speaker {facing}");
    assert!(turns >= 0.75, "train turn response {turns}");
    let median = median_latency(&latencies);
    assert!(
        median <= 1.0,
        "train median turn latency {median} s: {latencies:?}"
    );
}
