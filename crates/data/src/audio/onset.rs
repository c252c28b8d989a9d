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
//! [`onset_strength`] / [`onset_detect`] are the whole-clip librosa functions on a
//! [`Framing`] (one frame per motion frame; golden-tested at integer hops);
//! [`onset_detect_hop`] is `onset_detect` at any integer hop — librosa's own default hop of
//! 512 samples is what the evaluator's beat alignment reads ([`onset_times_hop`]: the onset
//! times, `units="time"`). The frame-aligned pipeline ([`super::extractor`]) uses the same
//! [`flux`] kernel with a causal dB floor (see the module docs of [`super`]).

use super::error::AudioError;
use super::mel::MelFilterbank;
use super::peaks::{PeakParams, onset_detect_clip};
use super::stft::{Framing, PowerSpectrum, copy_frame, power_spectrogram};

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

/// librosa's default `hop_length` (512 samples).
pub const LIBROSA_HOP: usize = 512;

/// librosa `onset.onset_strength(y=samples, sr, hop_length=hop, n_fft)` at an integer hop:
/// frames centred on samples `k * hop` (`center=True`, zero padding), `1 + len // hop` of them.
pub fn onset_strength_hop(
    samples: &[f32],
    sample_rate: u32,
    hop: usize,
    n_fft: usize,
) -> Result<Vec<f64>, AudioError> {
    if hop == 0 {
        return Err(AudioError::InvalidConfig {
            name: "hop",
            value: "0".into(),
            reason: "the hop must be at least one sample".into(),
        });
    }
    let bank = onset_filterbank(sample_rate, n_fft)?;
    let mut ps = PowerSpectrum::new(n_fft)?;
    let (mut frame, mut power) = (vec![0.0; n_fft], vec![0.0; ps.bins()]);
    let mel: Vec<Vec<f64>> = (0..=samples.len() / hop)
        .map(|k| {
            copy_frame(samples, 0, k * hop, &mut frame);
            ps.compute(&frame, &mut power);
            let mut m = vec![0.0; ONSET_MELS];
            bank.apply(&power, &mut m);
            m
        })
        .collect();
    Ok(onset_strength_from_mel(&mel, n_fft / (2 * hop)))
}

/// librosa `onset.onset_detect(y=samples, sr, hop_length=hop, n_fft)` (default peak-picking
/// windows, whole-clip scaling): the onset frame indices, ascending.
pub fn onset_detect_hop(
    samples: &[f32],
    sample_rate: u32,
    hop: usize,
    n_fft: usize,
) -> Result<Vec<usize>, AudioError> {
    let env = onset_strength_hop(samples, sample_rate, hop, n_fft)?;
    let params = PeakParams::librosa_defaults_at(f64::from(sample_rate), hop as f64);
    Ok(onset_detect_clip(&env, params)
        .iter()
        .enumerate()
        .filter_map(|(k, &on)| on.then_some(k))
        .collect())
}

/// The same with `units="time"`: onset times in seconds, `k * hop / sr`
/// (librosa `frames_to_time`).
pub fn onset_times_hop(
    samples: &[f32],
    sample_rate: u32,
    hop: usize,
    n_fft: usize,
) -> Result<Vec<f64>, AudioError> {
    Ok(onset_detect_hop(samples, sample_rate, hop, n_fft)?
        .into_iter()
        .map(|k| (k * hop) as f64 / f64::from(sample_rate))
        .collect())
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

    #[test]
    fn an_integer_hop_framing_equals_the_framing_of_the_same_hop() {
        // 16 kHz at 25 fps is an integer hop of 640: both forms must give the same envelope.
        let samples: Vec<f32> = (0..16_000)
            .map(|i| {
                if (i / 3000) % 2 == 1 {
                    ((i * 7) % 13) as f32 / 13.0 - 0.5
                } else {
                    0.0
                }
            })
            .collect();
        let framing = Framing::new(16_000, 25).unwrap();
        let a = onset_strength(&samples, framing, 2048).unwrap();
        let b = onset_strength_hop(&samples, 16_000, 640, 2048).unwrap();
        assert_eq!(a, b);
        let frames = onset_detect_hop(&samples, 16_000, 640, 2048).unwrap();
        let flags = onset_detect(&samples, framing, 2048).unwrap();
        let expected: Vec<usize> = (0..flags.len()).filter(|&k| flags[k]).collect();
        assert_eq!(frames, expected);
        assert!(!frames.is_empty());
        let times = onset_times_hop(&samples, 16_000, 640, 2048).unwrap();
        assert_eq!(times[0], frames[0] as f64 * 0.04);
        assert!(onset_strength_hop(&samples, 16_000, 0, 2048).is_err());
    }
}
