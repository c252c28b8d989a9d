//! `dyad generate`, `dyad export` and `dyad bench` end to end on the quickstart's tiny model
//! (a shared fixture: `experiments/tiny.toml` trained on the default synthetic set, one
//! thread): the BVHs pass `dyad inspect`, a bundle generates the same frames as its run, a
//! one-minute two-person stream stays physically plausible, dead blending hides the clip
//! seams, and bad input is one clear line with nothing half-written.

use std::path::{Path, PathBuf};
use std::process::Output;

use dyad_data::layout::{MOTION_DIM, ROOT};
use dyad_data::skeleton::{Side, Skeleton};

use crate::common::fixtures::{Trained, quickstart_model};
use crate::common::{dyad, dyad_serial, succeeded};

/// The quickstart's model and the conversations' voices.
fn trained() -> (&'static Trained, Vec<PathBuf>) {
    let t = quickstart_model();
    (t, t.wavs())
}

fn generate(model: &Path, a: &Path, b: &Path, out: &Path, extra: &[&str]) -> Output {
    dyad_serial()
        .arg("generate")
        .arg("--model")
        .arg(model)
        .arg("--a")
        .arg(a)
        .arg("--b")
        .arg(b)
        .arg("-o")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Reads a `.npy` member of `motion.npz` as rows of `width`.
fn npz_rows(npz: &Path, name: &str, width: usize) -> Vec<Vec<f32>> {
    let file = std::fs::File::open(npz).unwrap();
    let mut zip = zip::ZipArchive::new(file).unwrap();
    let mut entry = zip.by_name(&format!("{name}.npy")).unwrap();
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
    let header = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect::<Vec<_>>()
        .chunks_exact(width)
        .map(<[f32]>::to_vec)
        .collect()
}

fn wav_seconds(path: &Path) -> f64 {
    let r = hound::WavReader::open(path).unwrap();
    f64::from(r.duration()) / f64::from(r.spec().sample_rate)
}

#[test]
fn generated_bvhs_pass_inspect_and_the_bundle_generates_the_same_frames() {
    let (t, wavs) = trained();
    let out = tempfile::tempdir().unwrap();
    let (a, b) = (&wavs[0], &wavs[1]);
    let stderr = succeeded(generate(&t.run, a, b, out.path(), &["--seed", "3"])).stderr;
    let stderr = String::from_utf8_lossy(&stderr);
    assert!(stderr.contains("real-time factor"), "{stderr}");
    let seconds = wav_seconds(a).max(wav_seconds(b));
    for person in ["a", "b"] {
        let bvh = out.path().join(format!("clip.{person}.bvh"));
        let report = String::from_utf8_lossy(
            &succeeded(dyad_serial().arg("inspect").arg(&bvh).output().unwrap()).stdout,
        )
        .to_string();
        assert!(report.contains("problems: none"), "{report}");
        assert!(report.contains("joints: 65"), "{report}");
        let frames = dyad_data::bvh::read(&bvh).unwrap().num_frames as f64;
        assert!(
            (frames - seconds * 30.0).abs() <= 1.0,
            "{frames} frames for {seconds} s"
        );
        assert!(out.path().join(format!("clip.{person}.wav")).is_file());
    }
    for f in [
        "motion.npz",
        "timing.json",
        "preview.png",
        "preview.gif",
        "view.html",
    ] {
        assert!(out.path().join(f).is_file(), "{f}");
    }
    let timing: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("timing.json")).unwrap()).unwrap();
    assert!(timing["summary"]["real_time_factor"].as_f64().unwrap() > 0.0);
    assert!((timing["summary"]["lookahead_seconds"].as_f64().unwrap() - 1.5).abs() < 1e-9);

    // A bundle of the run generates the same frames (same seed, one thread).
    let bundle = out.path().join("bundle");
    succeeded(
        dyad_serial()
            .args(["export", "--model"])
            .arg(&t.run)
            .arg("-o")
            .arg(&bundle)
            .output()
            .unwrap(),
    );
    assert!(bundle.join("motion.safetensors").is_file() && bundle.join("bundle.json").is_file());
    let again = out.path().join("from-bundle");
    succeeded(generate(
        &bundle,
        a,
        b,
        &again,
        &["--seed", "3", "--no-preview"],
    ));
    let (x, y) = (
        npz_rows(&out.path().join("motion.npz"), "a", MOTION_DIM),
        npz_rows(&again.join("motion.npz"), "a", MOTION_DIM),
    );
    assert!(x == y, "the bundle generates other frames than its run");
}

/// Joint positions per frame of rows.
fn positions(rows: &[Vec<f32>]) -> Vec<Vec<dyad_data::rotation::Vec3>> {
    dyad_runtime::rows::positions(&Skeleton::mixamo(), rows)
}

/// Per frame transition `t -> t+1`: the largest joint speed change (m/s per frame) between
/// `t-1 -> t` and `t -> t+1`.
fn speed_jumps(p: &[Vec<dyad_data::rotation::Vec3>]) -> Vec<f64> {
    (1..p.len() - 1)
        .map(|t| {
            (0..p[t].len())
                .map(|j| {
                    let v0 = (p[t][j] - p[t - 1][j]) * 30.0;
                    let v1 = (p[t + 1][j] - p[t][j]) * 30.0;
                    (v1 - v0).norm()
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

fn p95(v: &[f64]) -> f64 {
    dyad_runtime::latency::quantile(v, 0.95)
}

/// `minutes` of each voice: the synthetic clips concatenated.
fn minute(wavs: &[PathBuf], offset: usize, out: &Path, minutes: usize) -> PathBuf {
    let mut samples = Vec::new();
    let mut k = offset;
    let mut rate = 16_000;
    while samples.len() < 60 * minutes * rate as usize {
        let pcm = dyad_data::audio::wav::load_wav(&wavs[k % wavs.len()]).unwrap();
        rate = pcm.sample_rate;
        samples.extend(pcm.samples);
        k += 1;
    }
    samples.truncate(60 * minutes * rate as usize);
    let path = out.join(format!("minute{offset}.wav"));
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&path, spec).unwrap();
    for s in samples {
        w.write_sample((s.clamp(-1.0, 1.0) * 32767.0) as i16)
            .unwrap();
    }
    w.finalize().unwrap();
    path
}

#[test]
fn a_minute_of_two_person_motion_stays_plausible_and_seams_are_hidden() {
    let (t, wavs) = trained();
    let dir = tempfile::tempdir().unwrap();
    // DYAD_TEST_MINUTES=10 for the long run of the notes; DYAD_TEST_BLEND=0 measures the seams
    // without dead blending (the seam assertion then only reports).
    let minutes: usize = std::env::var("DYAD_TEST_MINUTES").map_or(1, |m| m.parse().unwrap());
    let blend = std::env::var("DYAD_TEST_BLEND").unwrap_or_else(|_| "8".into());
    let (a, b) = (
        minute(&wavs, 0, dir.path(), minutes),
        minute(&wavs, 1, dir.path(), minutes),
    );
    let out = dir.path().join("long");
    succeeded(generate(
        &t.run,
        &a,
        &b,
        &out,
        &["--no-preview", "--no-view", "--blend", &blend],
    ));
    let rig = Skeleton::mixamo();
    let feet: Vec<usize> = [Side::Left, Side::Right]
        .iter()
        .map(|&s| rig.toes(s)[0])
        .collect();
    let rows: Vec<Vec<Vec<f32>>> = ["a", "b"]
        .iter()
        .map(|p| npz_rows(&out.join("motion.npz"), p, MOTION_DIM))
        .collect();
    assert!((rows[0].len() as f64 - 1800.0 * minutes as f64).abs() <= 1.0);
    let pos: Vec<_> = rows.iter().map(|r| positions(r)).collect();
    // Every check is measured and reported before any fails, so that one run of the long
    // version gives the whole picture.
    let (mut report, mut failures) = (Vec::new(), Vec::<String>::new());
    for (person, (r, p)) in rows.iter().zip(&pos).enumerate() {
        assert!(
            r.iter().flatten().all(|v| v.is_finite()),
            "person {person}: non-finite"
        );
        let (mut max_speed, mut at) = (0.0f64, (0, 0));
        for (t, w) in p.windows(2).enumerate() {
            for (j, (x, y)) in w[0].iter().zip(&w[1]).enumerate() {
                let v = (*y - *x).norm() * 30.0;
                if v > max_speed {
                    (max_speed, at) = (v, (t, j));
                }
            }
        }
        if std::env::var("DYAD_TEST_VERBOSE").is_ok() {
            for (t, w) in p.windows(2).enumerate() {
                for (j, (x, y)) in w[0].iter().zip(&w[1]).enumerate() {
                    let v = (*y - *x).norm() * 30.0;
                    if v > 8.0 {
                        eprintln!(
                            "  fast: frame {t} (mod 15: {}) {} {v:.1} m/s",
                            t % 15,
                            rig.name(j)
                        );
                    }
                }
            }
        }
        let mut speeds: Vec<f64> = p
            .windows(2)
            .flat_map(|w| w[0].iter().zip(&w[1]).map(|(x, y)| (*y - *x).norm() * 30.0))
            .collect();
        speeds.sort_by(f64::total_cmp);
        eprintln!(
            "person {person}: max joint speed {max_speed:.2} m/s at frame {} joint {}; p99 {:.2}, p999 {:.2}",
            at.0,
            rig.name(at.1),
            speeds[speeds.len() * 99 / 100],
            speeds[speeds.len() * 999 / 1000]
        );
        if max_speed > 8.0 {
            failures.push(format!("person {person}: joint speed {max_speed} m/s"));
        }
        let heights: Vec<f64> = r.iter().map(|row| f64::from(row[ROOT.start + 1])).collect();
        let (lo, hi) = heights
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &y| (l.min(y), h.max(y)));
        if !(lo >= 0.6 && hi <= 1.2) {
            failures.push(format!("person {person}: root height {lo}..{hi}"));
        }
        // Feet within 5 cm of the floor where the generated contact says so.
        let mut in_contact: Vec<f64> = Vec::new();
        for (t, (row, frame)) in r.iter().zip(p).enumerate() {
            for (side, &toe) in feet.iter().enumerate() {
                if row[MOTION_DIM - 2 + side] > 0.5 {
                    in_contact.push(frame[toe].y);
                    if frame[toe].y > 0.05 && std::env::var("DYAD_TEST_VERBOSE").is_ok() {
                        eprintln!(
                            "  high toe in contact: frame {t} (mod 15: {}) side {side} {:.3} m, contact {:.2}, root y {:.3}",
                            t % 15,
                            frame[toe].y,
                            row[MOTION_DIM - 2 + side],
                            row[ROOT.start + 1]
                        );
                    }
                }
            }
        }
        in_contact.sort_by(f64::total_cmp);
        let worst = in_contact.last().copied().unwrap_or(0.0);
        let quantile = |q: f64| {
            in_contact
                .get(((in_contact.len() as f64 * q) as usize).min(in_contact.len().max(1) - 1))
                .copied()
                .unwrap_or(0.0)
        };
        let above = in_contact.iter().filter(|&&y| y > 0.05).count();
        report.push(format!(
            "person {person}: max speed {max_speed:.2} m/s, root {lo:.2}..{hi:.2} m, contact share {:.3} of foot-frames, toe height in contact p50 {:.3} / p99 {:.3} / max {worst:.3} m, {above} foot-frames above 5 cm",
            in_contact.len() as f64 / (2 * r.len()) as f64,
            quantile(0.5),
            quantile(0.99),
        ));
        eprintln!("{}", report.last().unwrap());
        if worst > 0.05 {
            failures.push(report.last().unwrap().clone());
        }
    }
    let root = |r: &Vec<f32>| (f64::from(r[ROOT.start]), f64::from(r[ROOT.start + 2]));
    let distances: Vec<f64> = rows[0]
        .iter()
        .zip(&rows[1])
        .map(|(ra, rb)| {
            let ((xa, za), (xb, zb)) = (root(ra), root(rb));
            (xa - xb).hypot(za - zb)
        })
        .collect();
    let (near, far) = distances
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(n, f), &d| (n.min(d), f.max(d)));
    let outside = distances
        .iter()
        .filter(|d| !(0.3..=6.0).contains(*d))
        .count();
    eprintln!(
        "roots {near:.3}..{far:.3} m apart; {outside} of {} frames outside 0.3..6 m",
        distances.len()
    );
    if outside > 0 {
        failures.push(format!(
            "the roots come {near} m close / {far} m apart ({outside} frames outside 0.3..6 m)"
        ));
    }
    // Seams: the transitions into frames 15, 30, ... (a new window's first played frame).
    let jumps = speed_jumps(&pos[0]);
    let (mut seam, mut inside) = (Vec::new(), Vec::new());
    for (i, &j) in jumps.iter().enumerate() {
        // jumps[i] is the change at frame i+1 -> i+2 vs i -> i+1: a seam when i+2 is a window start.
        if (i + 2) % 15 == 0 {
            seam.push(j);
        } else {
            inside.push(j);
        }
    }
    eprintln!(
        "{}; seams p95 {:.3}, inside p95 {:.3}",
        report.join("; "),
        p95(&seam),
        p95(&inside)
    );
    if blend != "0" && p95(&seam) > 1.5 * p95(&inside) {
        failures.push(format!(
            "seam jumps p95 {} vs inside {}",
            p95(&seam),
            p95(&inside)
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_person_reacts_to_the_partners_audio_unless_the_partner_is_masked() {
    let (t, wavs) = trained();
    let dir = tempfile::tempdir().unwrap();
    let a = &wavs[0];
    let rows = |b: &Path, name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["--no-preview", "--no-view"];
        args.extend_from_slice(extra);
        succeeded(generate(&t.run, a, b, &out, &args));
        npz_rows(&out.join("motion.npz"), "a", MOTION_DIM)
    };
    let (b1, b2) = (&wavs[1], &wavs[2]);
    let n = 300; // the first 10 s (both B voices are at least that long)
    let (x1, x2) = (rows(b1, "b1", &[]), rows(b2, "b2", &[]));
    let first_window_differs = x1[..15] != x2[..15];
    let later_differs = x1[15..n] != x2[15..n];
    assert!(later_differs, "A reacts to B's audio");
    // A's partner masked and trajectories that do not read the audio: B cannot reach A.
    let fixed = ["--mask-partner", "a", "--trajectory", "target"];
    let (m1, m2) = (rows(b1, "m1", &fixed), rows(b2, "m2", &fixed));
    assert!(
        m1[..n] == m2[..n],
        "with its partner masked A does not change at all"
    );
    eprintln!("partner audio changes A's first window: {first_window_differs}");
}

#[test]
fn odd_but_valid_audio_works() {
    let t = quickstart_model();
    let dir = tempfile::tempdir().unwrap();
    // 44.1 kHz stereo: resampled and mixed down.
    let stereo = dir.path().join("stereo.wav");
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 44_100,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&stereo, spec).unwrap();
    for i in 0..44_100 * 2 {
        let s = (0.3 * (i as f64 * 0.05).sin() * 32767.0) as i16;
        w.write_sample(s).unwrap();
        w.write_sample(s / 2).unwrap();
    }
    w.finalize().unwrap();
    // Silence: a listener.
    let silent = dir.path().join("silent.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        ..spec
    };
    let mut w = hound::WavWriter::create(&silent, spec).unwrap();
    for _ in 0..16_000 * 2 {
        w.write_sample(0i16).unwrap();
    }
    w.finalize().unwrap();
    let out = dir.path().join("out");
    let stderr =
        String::from_utf8_lossy(&succeeded(generate(&t.run, &stereo, &silent, &out, &[])).stderr)
            .to_string();
    assert!(stderr.contains("resampled from 44100 Hz"), "{stderr}");
    assert!(stderr.contains("silent"), "{stderr}");
    let rows = npz_rows(&out.join("motion.npz"), "b", MOTION_DIM);
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    assert_eq!(rows.len(), 61);
}

#[test]
fn bad_input_is_one_line_and_writes_nothing() {
    let (t, wavs) = trained();
    let dir = tempfile::tempdir().unwrap();
    let not_wav = dir.path().join("notes.wav");
    std::fs::write(&not_wav, "these are not samples").unwrap();
    let missing = dir.path().join("missing.wav");
    // A bundle whose architecture does not fit its weights.
    let bundle = dir.path().join("bundle");
    succeeded(
        dyad_serial()
            .args(["export", "--model"])
            .arg(&t.run)
            .arg("-o")
            .arg(&bundle)
            .output()
            .unwrap(),
    );
    let manifest = bundle.join("bundle.json");
    let mut m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
    m["motion"]["transformer"]["d_model"] = serde_json::json!(128);
    std::fs::write(&manifest, serde_json::to_vec(&m).unwrap()).unwrap();
    for (model, a, needle) in [
        (&t.run, &missing, "missing.wav: no such file"),
        (&t.run, &not_wav, "notes.wav"),
        (&bundle, &wavs[0], "does not fit"),
    ] {
        let out = dir.path().join("out");
        let o = generate(model, a, &wavs[1], &out, &[]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let err = err.trim();
        assert!(err.contains(needle), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists(), "nothing is written on failure: {err}");
    }
}

#[test]
fn bench_times_both_paths() {
    let out = succeeded(
        dyad_serial()
            .args(["bench", "--size", "tiny", "--windows", "2", "--json"])
            .output()
            .unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["denoiser"]["median_ms"].as_f64().unwrap() > 0.0);
    assert!(v["two_person_step"]["real_time_factor"].as_f64().unwrap() > 0.0);
    assert_eq!(v["threads"], 1);
}

#[test]
fn bench_train_times_steps_of_both_objectives() {
    for loss in ["dyad", "anchor"] {
        let out = succeeded(
            dyad()
                .args([
                    "bench", "--train", "--size", "tiny", "--batch", "3", "--loss", loss,
                ])
                .args(["--runs", "2", "--warmup", "1", "--json"])
                .output()
                .unwrap(),
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["loss"], loss);
        assert_eq!(
            (v["batch"].as_u64(), v["runs"].as_u64()),
            (Some(3), Some(2))
        );
        let ms = v["step_ms_median"].as_f64().unwrap();
        let rate = v["windows_per_s"].as_f64().unwrap();
        assert!(
            ms > 0.0 && (rate - 3.0 / (ms / 1e3)).abs() < 1e-6 * rate,
            "{v}"
        );
        assert!(v["peak_rss_mib"].as_f64().unwrap() > 1.0, "{v}");
        // Warm-up and timed steps: three finite losses.
        let losses = v["losses"].as_array().unwrap();
        assert_eq!(losses.len(), 3);
        assert!(losses.iter().all(|l| l.as_f64().unwrap().is_finite()));
    }
    // A missing config is one error line naming it.
    let o = dyad()
        .args(["bench", "--train", "--config", "no/such.toml"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no/such.toml"), "{err}");
}
