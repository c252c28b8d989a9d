//! Golden tests against librosa 0.11 (fixture made by `tools/audio_golden.py`; CI needs no
//! Python). The feature functions are called directly at rates where `sr / fps` is an integer
//! (48 kHz / 30 fps, hop 1600; 16 kHz / 25 fps, hop 640), n_fft 2048 for both.

mod common;

use common::signals::{Lcg, checksum, golden_signal, quantise, speech_like, to_f32};
use dyad_data::audio::mel::log_mel;
use dyad_data::audio::mfcc::{N_MFCC, delta_at, mfcc};
use dyad_data::audio::onset::{onset_detect, onset_detect_hop, onset_strength, onset_times_hop};
use dyad_data::audio::peaks::{PeakParams, peak_pick};
use dyad_data::audio::rhythm::{rhythm_curve_clip, rms};
use dyad_data::audio::stft::{Framing, copy_frame};
use serde_json::Value;

fn golden() -> Value {
    let text = include_str!("fixtures/audio/librosa_golden.json");
    serde_json::from_str(text).expect("the committed fixture is valid JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn onset_frames(flags: &[bool]) -> Vec<u64> {
    flags
        .iter()
        .enumerate()
        .filter(|(_, f)| **f)
        .map(|(i, _)| i as u64)
        .collect()
}

/// Runs `check` on every (case, signal) of the fixture with the rebuilt signal.
fn each_signal(mut check: impl FnMut(Framing, usize, &str, &[f32], &Value)) {
    let g = golden();
    assert_eq!(g["librosa"], "0.11.0");
    for case in g["cases"].as_array().unwrap() {
        let sr = case["sample_rate"].as_u64().unwrap() as u32;
        let fps = case["fps"].as_u64().unwrap() as u32;
        let n_fft = case["n_fft"].as_u64().unwrap() as usize;
        let framing = Framing::new(sr, fps).unwrap();
        for (name, expected) in case["signals"].as_object().unwrap() {
            let (y, sum) = golden_signal(name, sr);
            assert_eq!(y.len() as u64, expected["len"].as_u64().unwrap());
            assert_eq!(
                sum,
                expected["checksum"].as_u64().unwrap(),
                "{name} at {sr} Hz was not rebuilt exactly"
            );
            check(
                framing,
                n_fft,
                &format!("{name} @ {sr} Hz / {fps} fps"),
                &y,
                expected,
            );
        }
    }
}

#[test]
fn log_mel_matches_librosa_within_1e3() {
    each_signal(|framing, n_fft, label, y, expected| {
        let mel = log_mel(y, framing, n_fft, 27, 8000.0).unwrap();
        assert_eq!(
            mel.len() as u64,
            expected["frames"].as_u64().unwrap(),
            "{label}: frame count"
        );
        let ours: Vec<f64> = mel.into_iter().flatten().collect();
        let err = max_abs_diff(&ours, &floats(&expected["log_mel"]));
        eprintln!("{label}: log-mel max abs error {err:.2e}");
        assert!(err < 1e-3, "{label}: log-mel max abs error {err}");
    });
}

#[test]
fn onset_strength_matches_librosa_within_1e3() {
    each_signal(|framing, n_fft, label, y, expected| {
        let env = onset_strength(y, framing, n_fft).unwrap();
        let err = max_abs_diff(&env, &floats(&expected["onset_strength"]));
        eprintln!("{label}: onset strength max abs error {err:.2e}");
        assert!(err < 1e-3, "{label}: onset strength max abs error {err}");
    });
}

#[test]
fn onset_frames_equal_librosa_on_clicks_and_speech() {
    each_signal(|framing, n_fft, label, y, expected| {
        let ours = onset_frames(&onset_detect(y, framing, n_fft).unwrap());
        let theirs: Vec<u64> = expected["onsets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert!(!theirs.is_empty(), "{label}: the fixture has onsets");
        assert_eq!(ours, theirs, "{label}: onset frames");
    });
}

#[test]
fn rms_and_rhythm_curve_match_librosa_and_scipy() {
    each_signal(|framing, n_fft, label, y, expected| {
        let mut frame = vec![0.0; n_fft];
        let r: Vec<f64> = (0..framing.frame_count(y.len()))
            .map(|k| {
                copy_frame(y, 0, framing.centre(k), &mut frame);
                rms(&frame)
            })
            .collect();
        assert!(
            max_abs_diff(&r, &floats(&expected["rms"])) < 1e-5,
            "{label}: rms"
        );
        let onsets = onset_detect(y, framing, n_fft).unwrap();
        let rhythm = rhythm_curve_clip(&onsets, &r);
        let err = max_abs_diff(&rhythm, &floats(&expected["rhythm"]));
        assert!(err < 1e-4, "{label}: rhythm curve max abs error {err}");
    });
}

#[test]
fn peak_picking_equals_librosa_on_random_envelopes() {
    let g = golden();
    for case in g["peak_pick"].as_array().unwrap() {
        let p = floats(&case["params"]);
        let params = PeakParams {
            pre_max: p[0] as usize,
            post_max: p[1] as usize,
            pre_avg: p[2] as usize,
            post_avg: p[3] as usize,
            wait: p[4] as usize,
            delta: p[5],
        };
        let ours = onset_frames(&peak_pick(&floats(&case["x"]), params));
        let theirs: Vec<u64> = case["peaks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(ours, theirs, "peak_pick with {params:?}");
    }
}

#[test]
fn mfcc_matches_librosa_and_delta_matches_in_the_interior() {
    let g = golden();
    let m = &g["mfcc"];
    let sr = m["sample_rate"].as_u64().unwrap() as u32;
    let q = quantise(&speech_like(
        sr,
        m["seconds"].as_f64().unwrap(),
        m["seed"].as_u64().unwrap(),
    ));
    assert_eq!(checksum(&q), m["checksum"].as_u64().unwrap());
    let c = mfcc(&to_f32(&q), sr).unwrap();
    assert_eq!(c.len() as u64, m["frames"].as_u64().unwrap());
    let ours: Vec<f64> = c.iter().flatten().copied().collect();
    let err = max_abs_diff(&ours, &floats(&m["mfcc"]));
    assert!(err < 2e-3, "MFCC max abs error {err}");
    let n = c.len();
    let theirs = floats(&m["delta"]);
    let from = m["delta_interior_from"].as_u64().unwrap() as usize;
    for t in from..n - from {
        let d = delta_at(t, n, |j| c[j]);
        for i in 0..N_MFCC {
            let e = (d[i] - theirs[t * N_MFCC + i]).abs();
            assert!(e < 1e-3, "delta[{t}][{i}] off by {e}");
        }
    }
}

#[test]
fn lcg_mirrors_the_python_generator() {
    // Printed by the reference: `python3 tools/audio_golden.py --lcg 1 3`.
    let mut rng = Lcg::new(1);
    let outputs: Vec<u64> = (0..3).map(|_| rng.next_u64()).collect();
    assert_eq!(
        outputs,
        [
            7806831264735756412,
            9396908728118811419,
            11960119808228829710
        ]
    );
    assert_eq!(Lcg::new(1).uniform(), 0.42320917087271326);
}

#[test]
fn pipeline_rows_equal_librosa_once_the_running_maxima_have_settled() {
    // The pipeline replaces clip maxima by running maxima (module docs of `audio`). From the
    // frame on which the loudest onset-mel frame and the largest envelope value have both been
    // seen, its onset strength and onset flags must be librosa's exactly as in the fixture.
    use dyad_data::audio::extractor::{FeatureConfig, extract};
    use dyad_data::audio::onset::{ONSET_MELS, onset_filterbank};
    use dyad_data::audio::stft::power_spectrogram;
    use dyad_data::audio::tokens::TokenSource;
    each_signal(|framing, n_fft, label, y, expected| {
        let config = FeatureConfig {
            fps: framing.fps,
            n_fft,
            fmax: 8000.0,
        };
        let rows = extract(y, framing.sample_rate, &config, &TokenSource::None).unwrap();
        let bank = onset_filterbank(framing.sample_rate, n_fft).unwrap();
        let loudest = power_spectrogram(y, framing, n_fft)
            .unwrap()
            .iter()
            .map(|p| {
                let mut m = vec![0.0; ONSET_MELS];
                bank.apply(p, &mut m);
                m.into_iter().fold(0.0, f64::max)
            })
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (k, v)| if v > best.1 { (k, v) } else { best },
            )
            .0;
        let env = floats(&expected["onset_strength"]);
        let largest = env
            .iter()
            .enumerate()
            .fold((0, 0.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b })
            .0;
        let settled = loudest.max(largest);
        let onsets: Vec<u64> = expected["onsets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert!(
            settled + 10 < rows.len(),
            "{label}: maxima settle early enough to test"
        );
        for k in settled..rows.len() {
            assert!(
                (f64::from(rows[k].onset_strength) - env[k]).abs() < 1e-3,
                "{label}: frame {k}"
            );
            assert_eq!(
                rows[k].onset,
                onsets.contains(&(k as u64)),
                "{label}: onset flag of frame {k}"
            );
        }
    });
}

/// F1 of `ours` against `theirs` (exact frame matches): `2 |both| / (|ours| + |theirs|)`.
fn f1(ours: &[usize], theirs: &[usize]) -> f64 {
    let both = ours.iter().filter(|f| theirs.contains(f)).count();
    if ours.is_empty() && theirs.is_empty() {
        return 1.0;
    }
    2.0 * both as f64 / (ours.len() + theirs.len()) as f64
}

#[test]
fn f1_counts_exact_matches() {
    assert_eq!(f1(&[1, 2, 3], &[1, 2, 3]), 1.0);
    assert_eq!(f1(&[1, 2], &[2, 3]), 0.5);
    assert_eq!(f1(&[], &[4]), 0.0);
}

#[test]
fn offline_onsets_match_librosa() {
    // What the evaluator's BA reads: librosa onset_detect at 16 kHz, hop 512 (its default),
    // n_fft 2048 (fixture: tools/onset_golden.py). F1 >= 0.95 is the requirement (issue 22);
    // on these clips the frames are equal.
    let text = include_str!("fixtures/audio/onsets_golden.json");
    let g: Value = serde_json::from_str(text).expect("the committed fixture is valid JSON");
    assert_eq!(g["librosa"], "0.11.0");
    let sr = g["sample_rate"].as_u64().unwrap() as u32;
    let hop = g["hop"].as_u64().unwrap() as usize;
    for (name, expected) in g["signals"].as_object().unwrap() {
        let (y, sum) = golden_signal(name, sr);
        assert_eq!(
            sum,
            expected["checksum"].as_u64().unwrap(),
            "{name} rebuilt"
        );
        let theirs: Vec<usize> = expected["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let ours = onset_detect_hop(&y, sr, hop, 2048).unwrap();
        let score = f1(&ours, &theirs);
        eprintln!(
            "{name}: {} onsets, librosa {}, F1 {score:.3}",
            ours.len(),
            theirs.len()
        );
        assert!(
            score >= 0.95,
            "{name}: F1 {score}: ours {ours:?}, librosa {theirs:?}"
        );
        assert_eq!(ours, theirs, "{name}: onset frames");
        let times = onset_times_hop(&y, sr, hop, 2048).unwrap();
        for (t, e) in times.iter().zip(expected["times"].as_array().unwrap()) {
            assert!((t - e.as_f64().unwrap()).abs() < 1e-9, "{name}: {t} vs {e}");
        }
    }
}
