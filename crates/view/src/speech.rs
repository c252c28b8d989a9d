//! Who is speaking, per motion frame, from the same features dyad trains on.
//!
//! 16 kHz samples -> [`dyad_data::audio::extractor::extract`] (one row per motion frame; its
//! 27 log-mel bands, SPEC 3.2) -> frame energy `E_k = 10 log10(sum_b exp(mel_b))` dB ->
//! speaking when `E_k` is within [`RELATIVE_DB`] of the clip's 95th-percentile energy and at
//! least [`FLOOR_MARGIN_DB`] above the log-mel floor, held for [`HOLD_FRAMES`] frames so the
//! gaps between syllables do not flicker. The page gets one flag and one energy per frame.

use dyad_data::audio::AudioError;
use dyad_data::audio::extractor::{FeatureConfig, extract};
use dyad_data::audio::mel::LOG_FLOOR;
use dyad_data::audio::tokens::TokenSource;

/// Speaking when the frame energy is at most this many dB below the clip's loud frames.
pub const RELATIVE_DB: f64 = 20.0;
/// ... and at least this many dB above the energy of an all-floor (silent) frame.
pub const FLOOR_MARGIN_DB: f64 = 30.0;
/// Frames a speaking flag is held after the last energetic frame (0.2 s at 30 fps).
pub const HOLD_FRAMES: usize = 6;

/// Per-frame speech energy (dB) and speaking flags.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeechActivity {
    pub energy_db: Vec<f32>,
    pub speaking: Vec<bool>,
}

/// Activity of `frames` motion frames at `fps` from 16 kHz `samples` (missing rows count as
/// silence, extra rows are dropped).
pub fn speech_activity(
    samples: &[f32],
    sample_rate: u32,
    fps: u32,
    frames: usize,
) -> Result<SpeechActivity, AudioError> {
    let config = FeatureConfig {
        fps,
        ..FeatureConfig::default()
    };
    let rows = if samples.is_empty() {
        Vec::new()
    } else {
        extract(samples, sample_rate, &config, &TokenSource::None)?
    };
    let silent_db = 10.0 * (LOG_FLOOR * dyad_data::audio::extractor::N_MELS as f64).log10();
    let energy: Vec<f64> = (0..frames)
        .map(|k| {
            rows.get(k).map_or(silent_db, |r| {
                let sum: f64 = r.mel.iter().map(|&m| f64::from(m).exp()).sum();
                10.0 * sum.max(f64::MIN_POSITIVE).log10()
            })
        })
        .collect();
    Ok(SpeechActivity {
        speaking: speaking_flags(&energy, silent_db),
        energy_db: energy.iter().map(|&e| e as f32).collect(),
    })
}

/// The thresholding and hold of the module docs over frame energies in dB.
pub fn speaking_flags(energy_db: &[f64], silent_db: f64) -> Vec<bool> {
    if energy_db.is_empty() {
        return Vec::new();
    }
    let mut sorted = energy_db.to_vec();
    sorted.sort_by(f64::total_cmp);
    let p95 = sorted[((sorted.len() - 1) as f64 * 0.95).round() as usize];
    let threshold = (p95 - RELATIVE_DB).max(silent_db + FLOOR_MARGIN_DB);
    let mut out = vec![false; energy_db.len()];
    let mut hold = 0usize;
    for (k, &e) in energy_db.iter().enumerate() {
        if e >= threshold {
            hold = HOLD_FRAMES + 1;
        }
        if hold > 0 {
            out[k] = true;
            hold -= 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_burst_of_tone_is_speech_and_silence_is_not() {
        // 3 s at 16 kHz: silence, a 1 s vowel-like tone from 1 s to 2 s, silence.
        let sr = 16_000;
        let x: Vec<f32> = (0..3 * sr)
            .map(|i| {
                let t = i as f32 / sr as f32;
                if (1.0..2.0).contains(&t) {
                    0.3 * (t * 220.0 * std::f32::consts::TAU).sin()
                        + 0.1 * (t * 1100.0 * std::f32::consts::TAU).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let a = speech_activity(&x, sr as u32, 30, 90).unwrap();
        assert_eq!(a.speaking.len(), 90);
        assert!(!a.speaking[10], "silence at 0.33 s");
        assert!(a.speaking[45], "tone at 1.5 s");
        assert!(!a.speaking[80], "silence at 2.67 s");
        // The hold: a few frames after the tone ends are still flagged, not a second later.
        assert!(a.speaking[62]);
        assert!(a.energy_db[45] > a.energy_db[10] + 40.0);
    }

    #[test]
    fn all_silence_never_speaks_and_the_hold_bridges_gaps() {
        let flags = speaking_flags(&[-100.0; 20], -100.0);
        assert!(flags.iter().all(|&s| !s));
        let mut e = vec![-100.0; 30];
        e[5] = 0.0;
        e[9] = 0.0;
        let flags = speaking_flags(&e, -100.0);
        assert!(flags[5..=9].iter().all(|&s| s));
        assert!(flags[9 + HOLD_FRAMES]);
        assert!(!flags[10 + HOLD_FRAMES]);
        assert!(!flags[4]);
    }
}
