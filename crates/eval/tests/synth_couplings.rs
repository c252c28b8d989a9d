//! The synthetic set's couplings, measured as issue 22 asks: with the evaluator's own quality
//! battery, on the ground truth of the default set (`dyad synth` defaults) as `dyad prepare`
//! splits it. Each figure fails its floor when the coupling it reads breaks: the generator
//! before issue 22 (version 1) gave a speak/listen hand-speed ratio of 1.19 and a BA_gain of
//! about 0 on the same split.

use std::path::Path;

use dyad_data::dataset::prepare::{PrepareConfig, scan};
use dyad_data::dataset::{DatasetKind, Split};
use dyad_data::skeleton::Skeleton;
use dyad_eval::Metric;
use dyad_eval::files::{LoadOptions, load_dir};
use dyad_eval::score::{ScoreConfig, reference_values};
use dyad_synth::SynthConfig;
use std::collections::BTreeMap;

/// The battery on the ground truth of the default set's two-person clips of `split`, read
/// from the files `dyad synth` wrote exactly as `dyad metrics` reads them.
fn battery(root: &Path, split: Split) -> BTreeMap<Metric, f64> {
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
    reference_values(&rig, &set.clips, &ScoreConfig::default())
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
    let test = battery(&root, Split::Test);
    let (ratio, gain) = (get(&test, Metric::SpeakListen), get(&test, Metric::BaGain));
    let (facing, turns) = (
        get(&test, Metric::ListenerFacing),
        get(&test, Metric::TurnResponse),
    );
    assert!(ratio >= 2.0, "speak/listen hand speed {ratio}");
    assert!(gain >= 0.10, "BA_gain {gain}");
    assert!(facing >= 0.70, "listener facing the speaker {facing}");
    assert!(turns >= 0.75, "turn response {turns}");
    // The training clips couple as strongly (not one lucky test clip).
    let train = battery(&root, Split::Train);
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
}
