//! Scoring in memory equals scoring the same motion written in the `dyad metrics` layout and
//! read back (BVH in cm, XYZ Euler, retargeted Mixamo -> Mixamo; 32-bit float WAV), so that
//! `dyad metrics` on files that `dyad eval` writes reproduces eval's numbers.

use std::path::Path;

use dyad_data::bvh;
use dyad_data::rotation::EulerOrder;
use dyad_data::skeleton::Skeleton;
use dyad_eval::files::{LoadOptions, load_dir};
use dyad_eval::score::{ScoreConfig, score_sets};
use dyad_eval::{ClipSample, Metric, PersonSample};
use dyad_synth::SynthConfig;
use dyad_synth::body::BodyRig;
use dyad_synth::clip::{PersonClip, SAMPLE_RATE, conversation};

fn write_wav(path: &Path, samples: &[f32]) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: SAMPLE_RATE,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for &s in samples {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
}

fn in_memory(name: &str, persons: &[PersonClip]) -> ClipSample {
    ClipSample {
        name: name.into(),
        persons: persons
            .iter()
            .map(|p| PersonSample::from_motion(&p.motion, &p.audio, SAMPLE_RATE).unwrap())
            .collect(),
    }
}

#[test]
fn files_score_like_the_same_motion_in_memory() {
    let cfg = SynthConfig {
        seconds: 16.0,
        ..SynthConfig::default()
    };
    let body = BodyRig::mixamo();
    let convs: Vec<_> = (0..2)
        .map(|i| conversation(&cfg, &body, i, 30.0).unwrap())
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let (rdir, gdir) = (tmp.path().join("r"), tmp.path().join("g"));
    let mut reference = Vec::new();
    let mut generated = Vec::new();
    // Reference: both conversations; "generated": conversation 1 under conversation 0's name
    // and conversation 0's person A alone as a single-person clip.
    for (dir, clips) in [
        (
            &rdir,
            vec![("c0", &convs[0].persons[..]), ("c1", &convs[1].persons[..])],
        ),
        (
            &gdir,
            vec![
                ("c0", &convs[1].persons[..]),
                ("solo", &convs[0].persons[..1]),
            ],
        ),
    ] {
        std::fs::create_dir_all(dir).unwrap();
        for (name, persons) in clips {
            let tags: &[&str] = if persons.len() == 2 {
                &[".a", ".b"]
            } else {
                &[""]
            };
            for (tag, p) in tags.iter().zip(persons) {
                bvh::write(
                    &dir.join(format!("{name}{tag}.bvh")),
                    &p.motion.to_bvh(EulerOrder::XYZ, 100.0),
                )
                .unwrap();
                write_wav(&dir.join(format!("{name}{tag}.wav")), &p.audio);
            }
            let clip = in_memory(name, persons);
            if dir == &rdir {
                reference.push(clip);
            } else {
                generated.push(clip);
            }
        }
    }
    let rig = Skeleton::mixamo();
    let cfg = ScoreConfig::default();
    let memory = score_sets(&rig, &reference, &generated, &cfg);
    let opts = LoadOptions::default();
    let r = load_dir(&rdir, &opts, &rig, &mut |_| {}).unwrap();
    let g = load_dir(&gdir, &opts, &rig, &mut |_| {}).unwrap();
    assert!(
        r.problems.is_empty() && g.problems.is_empty(),
        "{:?} {:?}",
        r.problems,
        g.problems
    );
    // Same clips in the same (name) order, same beats.
    assert_eq!(g.clips.len(), 2);
    for (a, b) in g.clips.iter().zip(&generated) {
        assert_eq!(a.name, b.name);
        for (pa, pb) in a.persons.iter().zip(&b.persons) {
            assert_eq!(pa.audio_beats, pb.audio_beats, "{}", a.name);
            assert_eq!(pa.positions.frames(), pb.positions.frames());
        }
    }
    let files = score_sets(&rig, &r.clips, &g.clips, &cfg);
    for m in [
        Metric::Fpd,
        Metric::Ba,
        Metric::Div,
        Metric::Dyn,
        Metric::FootSlid,
        Metric::Fdd,
        Metric::InteractionDiv,
    ] {
        let (x, y) = (memory.value(m).unwrap(), files.value(m).unwrap());
        // BVH text rounds angles; a kinematic beat (a strict speed minimum) can flip where
        // two frames' speeds nearly tie, so BA agrees to 1e-3 and the rest to 1e-4.
        let rel = if m == Metric::Ba { 1e-3 } else { 1e-4 };
        let tol = rel * x.abs().max(1e-3);
        assert!((x - y).abs() <= tol, "{m}: memory {x} vs files {y}");
    }
    // The generated c0 is a different conversation: far from its reference.
    assert!(memory.value(Metric::Fpd).unwrap() > 1e-4);
}
