//! Onset strength, librosa's way (SPEC 3.2 "rhythm"): power spectra in, one value per frame out.
//!
//! librosa 0.11 `onset.onset_strength(y, sr, hop_length, n_fft=2048)` is: a 128-band Slaney mel
//! spectrogram with `fmax = sr / 2`; `power_to_db` (`10 log10(max(S, 1e-10))`, then floored at
//! `max(S_db) - 80` over the whole clip, `top_db = 80`); spectral flux with `lag = 1`,
//! `max_size = 1`: `max(0, S_db[t] - S_db[t-1])`, mean over bands; then the envelope is padded
//! at the front by `lag + n_fft // (2 hop)` zeros and cut to the number of STFT frames.
//! So `env[k] = flux(S_db[k - shift - 1], S_db[k - shift])` with `shift = n_fft // (2 hop)`,
//! and `env[k] = 0` for `k <= shift`.
//!
//! [`onset_strength`] / [`onset_detect`] are the whole-clip librosa functions (golden-tested).
//! The frame-aligned pipeline ([`super::extractor`]) uses the same [`flux`] kernel with a
//! causal dB floor (see the module docs of [`super`]).

use super::error::AudioError;
use super::mel::MelFilterbank;
use super::peaks::{PeakParams, onset_detect_clip};
use super::stft::{Framing, power_spectrogram};

/// librosa `power_to_db` amplitude floor.
pub const AMIN: f64 = 1e-10;
/// librosa `power_to_db` dynamic range below the maximum.
pub const TOP_DB: f64 = 80.0;
/// Mel bands of the onset spectrogram (librosa `melspectrogram` default).
pub const ONSET_MELS: usize = 128;

/// `10 log10(max(p, 1e-10))` (`ref = 1.0`).
pub fn power_to_db(p: f64) -> f64 {
    10.0 * p.max(AMIN).log10()
}

/// The 128-band onset filterbank for a sample rate and FFT size (`fmax = sr / 2`).
pub fn onset_filterbank(sample_rate: u32, n_fft: usize) -> Result<MelFilterbank, AudioError> {
    MelFilterbank::slaney(
        sample_rate,
        n_fft,
        ONSET_MELS,
        0.0,
        f64::from(sample_rate) / 2.0,
    )
}

/// Mean over bands of `max(0, max(cur, floor) - max(prev, floor))`, bands in dB.
pub fn flux(prev_db: &[f64], cur_db: &[f64], floor_db: f64) -> f64 {
    let sum: f64 = prev_db
        .iter()
        .zip(cur_db)
        .map(|(&p, &c)| (c.max(floor_db) - p.max(floor_db)).max(0.0))
        .sum();
    sum / cur_db.len() as f64
}

/// Whole-clip onset envelope from per-frame 128-band mel powers and the frame shift.
pub fn onset_strength_from_mel(mel_power: &[Vec<f64>], shift: usize) -> Vec<f64> {
    let max = mel_power.iter().flatten().copied().fold(0.0, f64::max);
    let floor = power_to_db(max) - TOP_DB;
    let db: Vec<Vec<f64>> = mel_power
        .iter()
        .map(|f| f.iter().map(|&p| power_to_db(p)).collect())
        .collect();
    (0..mel_power.len())
        .map(|k| {
            if k <= shift {
                0.0
            } else {
                flux(&db[k - shift - 1], &db[k - shift], floor)
            }
        })
        .collect()
}

/// librosa `onset.onset_strength(y=samples, sr, hop_length=sr/fps, n_fft)`.
pub fn onset_strength(
    samples: &[f32],
    framing: Framing,
    n_fft: usize,
) -> Result<Vec<f64>, AudioError> {
    let bank = onset_filterbank(framing.sample_rate, n_fft)?;
    let mel: Vec<Vec<f64>> = power_spectrogram(samples, framing, n_fft)?
        .iter()
        .map(|p| {
            let mut m = vec![0.0; ONSET_MELS];
            bank.apply(p, &mut m);
            m
        })
        .collect();
    Ok(onset_strength_from_mel(&mel, framing.centre_shift(n_fft)))
}

/// librosa `onset.onset_detect(y=samples, sr, hop_length=sr/fps, sparse=False)` with the
/// envelope of [`onset_strength`] (default peak-picking windows).
pub fn onset_detect(
    samples: &[f32],
    framing: Framing,
    n_fft: usize,
) -> Result<Vec<bool>, AudioError> {
    let env = onset_strength(samples, framing, n_fft)?;
    Ok(onset_detect_clip(
        &env,
        PeakParams::librosa_defaults(framing),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flux_is_half_wave_rectified_and_floored() {
        // Band 0 rises 10 dB, band 1 falls (ignored), band 2 rises from below the floor: only
        // the part above the floor (-50 -> -40) counts. Mean over 3 bands = (10 + 0 + 10) / 3.
        let prev = [-20.0, -10.0, -90.0];
        let cur = [-10.0, -30.0, -40.0];
        assert!((flux(&prev, &cur, -50.0) - 20.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn envelope_is_shifted_by_lag_plus_centre_shift() {
        // A single step in power at frame 3: with shift 1 it shows up at frame 4.
        let mel: Vec<Vec<f64>> = (0..6)
            .map(|k| vec![if k >= 3 { 1.0 } else { 1e-3 }; 4])
            .collect();
        let env = onset_strength_from_mel(&mel, 1);
        assert_eq!(env.iter().filter(|&&v| v > 0.0).count(), 1);
        assert!((env[4] - 30.0).abs() < 1e-9, "{env:?}");
    }
}
