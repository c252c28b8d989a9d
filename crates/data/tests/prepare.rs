//! `prepare` end to end on a small synthetic set (SPEC 3.3): the BEAT-layout clip (120 fps,
//! BEAT rig, A-pose, cm) comes back on the 65-joint rig at 30 fps with the generator's
//! Mixamo-space ground truth within 2 cm; two-person clips stay paired in one world frame;
//! stale caches and wrong roots are refused with clear messages.

use dyad_data::bvh;
use dyad_data::dataset::prepare::{PrepareConfig, PrepareError, open_verified, prepare};
use dyad_data::dataset::{DatasetKind, Split};
use dyad_data::fk::forward_kinematics;
use dyad_data::layout::{SPEECH_DIM, decode_motion_frame};
use dyad_data::motion::Motion;
use dyad_data::resample::resample;
use dyad_data::skeleton::Skeleton;
use dyad_synth::{SynthConfig, SynthTruth, generate};
use std::path::Path;

fn small_set(dir: &Path) -> SynthTruth {
    let cfg = SynthConfig {
        pairs: 2,
        seconds: 16.0,
        beat_clips: 2,
        beat_seconds: 3.0,
        ..SynthConfig::default()
    };
    generate(&cfg, dir, &mut |_| {}).unwrap()
}

fn config() -> PrepareConfig {
    let mut c = PrepareConfig::default();
    c.tokenizer.k = 16; // a tiny set has too few frames for 256 centroids
    c
}

#[test]
fn synthetic_set_prepares_and_beat_clips_match_the_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, out) = (tmp.path().join("synth"), tmp.path().join("cache"));
    let truth = small_set(&data);
    let summary = prepare(
        DatasetKind::Synth,
        &data,
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap();
    assert!(!summary.up_to_date && summary.codebook_fitted);
    assert_eq!(summary.clips.len(), 4, "{:?}", summary.skipped);
    assert!(summary.skipped.is_empty(), "{:?}", summary.skipped);
    for f in [
        "cache.json",
        "manifest.csv",
        "manifest.parquet",
        "report.txt",
        "codebook.bin",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }

    let cache = open_verified(&out).unwrap();
    let clips = cache.load_clips(None).unwrap();
    let rig = Skeleton::mixamo();
    for clip in &clips {
        for p in &clip.persons {
            assert!(p.is_consistent());
            // Tokens came from the fitted codebook: integers in 0..16.
            for f in 0..p.frames() {
                let tok = p.speech_row(f)[SPEECH_DIM - 1];
                assert!((0.0..16.0).contains(&tok) && tok.fract() == 0.0);
            }
        }
    }
    let pairs: Vec<_> = clips.iter().filter(|c| c.persons.len() == 2).collect();
    assert_eq!(pairs.len(), 2);
    assert_eq!(pairs[0].frames(), 16 * 30);

    // BEAT clips: positions from the cache vs the 120 fps Mixamo-space truth at 30 fps.
    for beat in &truth.beat {
        let clip = clips
            .iter()
            .find(|c| c.name == beat.clip)
            .expect("every BEAT clip is prepared");
        let file = bvh::read(&data.join(&beat.truth_bvh)).unwrap();
        let gt = resample(&Motion::from_bvh(&file, 0.01).unwrap(), 30.0).unwrap();
        let person = &clip.persons[0];
        let frames = person.frames().min(gt.num_frames());
        assert!(frames >= 89, "{frames}");
        let mut worst: f64 = 0.0;
        for f in 0..frames {
            let row = decode_motion_frame(person.motion_row(f));
            let got = forward_kinematics(&rig, &row.rotations, row.root).positions;
            let want = gt.pose(f).positions;
            for (a, b) in got.iter().zip(&want) {
                worst = worst.max((*a - *b).norm());
            }
        }
        assert!(worst < 0.02, "{}: worst joint error {worst} m", beat.clip);
        let split = if beat.split == "test" {
            Split::Test
        } else {
            Split::Train
        };
        assert_eq!(clip.split, split, "BEAT's train_test_split.csv decides");
    }

    // A second run is a no-op; touching a source makes the cache stale.
    let again = prepare(
        DatasetKind::Synth,
        &data,
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap();
    assert!(again.up_to_date);
    let wav = data.join(&truth.conversations[0].persons[0].wav);
    let bytes = std::fs::read(&wav).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    std::fs::write(&wav, &bytes).unwrap();
    let err = open_verified(&out).unwrap_err().to_string();
    assert!(
        err.contains("stale") && err.contains("re-run `dyad prepare`"),
        "{err}"
    );
    let rebuilt = prepare(
        DatasetKind::Synth,
        &data,
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap();
    assert!(!rebuilt.up_to_date);
    open_verified(&out).unwrap();
}

#[test]
fn wrong_roots_and_bad_configs_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cache");
    let err = prepare(
        DatasetKind::Beat,
        &tmp.path().join("missing"),
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("does not exist"), "{err}");
    let err = prepare(
        DatasetKind::Interact,
        tmp.path(),
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("bvhs/"), "{err}");
    let err = prepare(
        DatasetKind::Synth,
        tmp.path(),
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("dyad synth"), "{err}");
    let bad = PrepareConfig {
        fps: 0.0,
        ..config()
    };
    assert!(matches!(
        prepare(
            DatasetKind::Synth,
            tmp.path(),
            &out,
            &bad,
            false,
            &mut |_| {}
        ),
        Err(PrepareError::Config(_))
    ));
    assert!(!out.join("cache.json").exists());
}

#[test]
fn unreadable_clips_are_skipped_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, out) = (tmp.path().join("synth"), tmp.path().join("cache"));
    let truth = small_set(&data);
    let broken = data.join(&truth.conversations[1].persons[1].bvh);
    std::fs::write(&broken, "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let summary = prepare(
        DatasetKind::Synth,
        &data,
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(summary.clips.len(), 3);
    assert!(
        summary
            .skipped
            .iter()
            .any(|s| s.reason.contains("skipped") && s.reason.contains("line")),
        "{:?}",
        summary.skipped
    );
    let report = std::fs::read_to_string(out.join("report.txt")).unwrap();
    assert!(report.contains("skipped (2)"), "{report}");
}

#[test]
fn synthetic_data_of_an_older_generator_is_refused_not_mixed() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, out) = (tmp.path().join("synth"), tmp.path().join("cache"));
    let truth = small_set(&data);
    assert_eq!(truth.generator, dyad_data::dataset::SYNTH_GENERATOR_VERSION);
    prepare(
        DatasetKind::Synth,
        &data,
        &out,
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap();
    // The cache records the generator, and opens.
    let header: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("cache.json")).unwrap()).unwrap();
    assert_eq!(
        header["synth_generator"],
        dyad_data::dataset::SYNTH_GENERATOR_VERSION
    );
    open_verified(&out).unwrap();

    // A cache prepared before the generator had versions (no `synth_generator`): refused
    // with one line that says what to re-run.
    let mut old = header.clone();
    old.as_object_mut().unwrap().remove("synth_generator");
    std::fs::write(out.join("cache.json"), serde_json::to_vec(&old).unwrap()).unwrap();
    let err = open_verified(&out).unwrap_err().to_string();
    assert!(
        err.contains("generator version 1") && err.contains("re-run `dyad synth -o"),
        "{err}"
    );
    assert!(!err.contains('\n'), "one line: {err}");

    // A set whose sidecar has no generator (the generator before issue 22) is not prepared.
    let sidecar = data.join(dyad_data::dataset::SYNTH_SIDECAR);
    let mut side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&sidecar).unwrap()).unwrap();
    side.as_object_mut().unwrap().remove("generator");
    std::fs::write(&sidecar, serde_json::to_vec(&side).unwrap()).unwrap();
    let err = prepare(
        DatasetKind::Synth,
        &data,
        &tmp.path().join("cache2"),
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(err, PrepareError::SynthGenerator { .. }), "{err}");
    assert!(err.to_string().contains("version 1"), "{err}");
    // Without a sidecar at all, the version is unknown: refused too.
    std::fs::remove_file(&sidecar).unwrap();
    let err = prepare(
        DatasetKind::Synth,
        &data,
        &tmp.path().join("cache3"),
        &config(),
        false,
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("unknown (no readable synth_truth.json)"),
        "{err}"
    );
}
