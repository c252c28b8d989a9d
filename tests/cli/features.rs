//! `dyad features` end to end: a WAV written in a temp dir becomes a CSV with the SPEC header
//! and one row per motion frame; bad input is one clear line and a non-zero exit.

use std::path::Path;

use crate::common::dyad;

/// A 16-bit mono PCM WAV (RIFF header written by hand, so the test needs no WAV crate).
fn write_wav(path: &Path, rate: u32, samples: &[f64]) {
    let data: Vec<u8> = samples
        .iter()
        .flat_map(|v| ((v * 32767.0).round() as i16).to_le_bytes())
        .collect();
    let mut b = Vec::new();
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes()); // PCM
    b.extend_from_slice(&1u16.to_le_bytes()); // mono
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * 2).to_le_bytes());
    b.extend_from_slice(&2u16.to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(data.len() as u32).to_le_bytes());
    b.extend_from_slice(&data);
    std::fs::write(path, b).unwrap();
}

fn syllables(rate: u32, seconds: f64) -> Vec<f64> {
    (0..(f64::from(rate) * seconds) as usize)
        .map(|i| {
            let t = i as f64 / f64::from(rate);
            let env = (2.0 * std::f64::consts::PI * 2.5 * t).sin().max(0.0);
            0.5 * env * (2.0 * std::f64::consts::PI * 180.0 * t).sin()
        })
        .collect()
}

#[test]
fn features_writes_one_row_per_motion_frame_with_the_spec_header() {
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("talk.wav");
    let csv = dir.path().join("talk.csv");
    write_wav(&wav, 44100, &syllables(44100, 2.0));
    let out = dyad()
        .arg("features")
        .arg(&wav)
        .arg("-o")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("token column is -1"), "{stderr}");

    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 2 + 27 + 4);
    assert_eq!(
        (header[0], header[1], header[2], header[28]),
        ("frame", "time", "mel_0", "mel_26")
    );
    assert_eq!(
        &header[29..],
        ["onset_strength", "onset", "rhythm", "token"]
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 61, "2 s at 30 fps is frames 0..=60");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len());
        assert_eq!(r[0], k as f64);
        assert!((r[1] - k as f64 / 30.0).abs() < 1e-6);
        assert!(r[30] == 0.0 || r[30] == 1.0);
        assert!((0.0..=1.0).contains(&r[31]));
        assert_eq!(r[32], -1.0);
    }
    assert!(
        rows.iter().any(|r| r[30] == 1.0),
        "2.5 Hz syllables give onsets"
    );

    let out = dyad()
        .args(["features", "--fps", "25", "--overwrite"])
        .arg(&wav)
        .arg("-o")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 51
    );
}

#[test]
fn bad_input_is_one_clear_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let silent = dir.path().join("silent.wav");
    write_wav(&silent, 16000, &vec![0.0; 16000]);
    let out = dyad()
        .arg("features")
        .arg(&silent)
        .arg("-o")
        .arg(dir.path().join("x.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with("error: ") && stderr.contains("silent.wav") && stderr.contains("silent"),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1);

    let wav = dir.path().join("ok.wav");
    write_wav(&wav, 16000, &syllables(16000, 0.5));
    let out = dyad()
        .arg("features")
        .arg(&wav)
        .arg("-o")
        .arg(dir.path().join("x.csv"))
        .arg("--codebook")
        .arg(dir.path().join("nope.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.toml"));
}

#[test]
fn features_with_a_codebook_fills_the_token_column() {
    use dyad_data::audio::kmeans::{KMeansConfig, fit_codebook};
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("talk.wav");
    let csv = dir.path().join("talk.csv");
    let book_path = dir.path().join("codebook.toml");
    let x = syllables(16000, 3.0);
    write_wav(&wav, 16000, &x);
    let clip: Vec<f32> = x
        .iter()
        .map(|&v| ((v * 32767.0).round() / 32768.0) as f32)
        .collect();
    let book = fit_codebook(
        &[clip],
        16000,
        &KMeansConfig {
            k: 8,
            ..KMeansConfig::default()
        },
    )
    .unwrap();
    book.save(&book_path).unwrap();
    let out = dyad()
        .arg("features")
        .arg(&wav)
        .arg("-o")
        .arg(&csv)
        .arg("--codebook")
        .arg(&book_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tokens: Vec<i64> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(tokens.len(), 91);
    assert!(tokens.iter().all(|t| (0..8).contains(t)));
    assert!(
        tokens
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            >= 2
    );
}
