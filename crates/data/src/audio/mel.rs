//! Mel filterbanks (Slaney scale and normalisation) and the 27-band log-mel feature.
//!
//! Power spectrum (`n_fft / 2 + 1` bins) in, `n_mels` band powers out. The filterbank is
//! librosa 0.11's `filters.mel(sr, n_fft, n_mels, fmin, fmax, htk=False, norm="slaney")`:
//! the Slaney mel scale (linear below 1 kHz at 200/3 Hz per mel, logarithmic above with step
//! `ln(6.4) / 27`), `n_mels + 2` points evenly spaced in mel between fmin and fmax,
//! triangular weights over the FFT bin frequencies, each triangle scaled by
//! `2 / (f[i+2] - f[i])` (equal area). The log-mel feature is `ln(max(mel, floor))` with
//! floor `1e-6` (SPEC 3.2).

use super::error::AudioError;
use super::stft::{Framing, power_spectrogram};

/// Floor of the natural-log mel feature (SPEC 3.2).
pub const LOG_FLOOR: f64 = 1e-6;

/// Slaney Hz -> mel (librosa `hz_to_mel(htk=False)`).
pub fn hz_to_mel(hz: f64) -> f64 {
    const F_SP: f64 = 200.0 / 3.0;
    const MIN_LOG_HZ: f64 = 1000.0;
    let min_log_mel = MIN_LOG_HZ / F_SP;
    let logstep = 6.4f64.ln() / 27.0;
    if hz >= MIN_LOG_HZ {
        min_log_mel + (hz / MIN_LOG_HZ).ln() / logstep
    } else {
        hz / F_SP
    }
}

/// Slaney mel -> Hz (librosa `mel_to_hz(htk=False)`).
pub fn mel_to_hz(mel: f64) -> f64 {
    const F_SP: f64 = 200.0 / 3.0;
    const MIN_LOG_HZ: f64 = 1000.0;
    let min_log_mel = MIN_LOG_HZ / F_SP;
    let logstep = 6.4f64.ln() / 27.0;
    if mel >= min_log_mel {
        MIN_LOG_HZ * (logstep * (mel - min_log_mel)).exp()
    } else {
        F_SP * mel
    }
}

/// A mel filterbank stored sparsely: for each band, the first bin and its weights.
#[derive(Debug, Clone, PartialEq)]
pub struct MelFilterbank {
    bands: Vec<(usize, Vec<f64>)>,
    bins: usize,
}

impl MelFilterbank {
    /// librosa `filters.mel(sr=sample_rate, n_fft, n_mels, fmin, fmax, htk=False, norm="slaney")`.
    pub fn slaney(
        sample_rate: u32,
        n_fft: usize,
        n_mels: usize,
        fmin: f64,
        fmax: f64,
    ) -> Result<Self, AudioError> {
        let nyquist = f64::from(sample_rate) / 2.0;
        if n_mels == 0 || !(0.0..fmax).contains(&fmin) || fmax > nyquist + 1e-9 {
            return Err(AudioError::InvalidConfig {
                name: "mel bands",
                value: format!("n_mels {n_mels}, fmin {fmin}, fmax {fmax} at {sample_rate} Hz"),
                reason: "need n_mels > 0 and 0 <= fmin < fmax <= sample_rate / 2".into(),
            });
        }
        let bins = n_fft / 2 + 1;
        let fft_freqs: Vec<f64> = (0..bins)
            .map(|i| i as f64 * f64::from(sample_rate) / n_fft as f64)
            .collect();
        let (lo, hi) = (hz_to_mel(fmin), hz_to_mel(fmax));
        let points: Vec<f64> = (0..n_mels + 2)
            .map(|i| mel_to_hz(lo + (hi - lo) * i as f64 / (n_mels + 1) as f64))
            .collect();
        let bands = (0..n_mels)
            .map(|m| {
                let (f0, f1, f2) = (points[m], points[m + 1], points[m + 2]);
                let enorm = 2.0 / (f2 - f0);
                let weights: Vec<f64> = fft_freqs
                    .iter()
                    .map(|&f| {
                        let lower = (f - f0) / (f1 - f0);
                        let upper = (f2 - f) / (f2 - f1);
                        lower.min(upper).max(0.0) * enorm
                    })
                    .collect();
                let first = weights.iter().position(|&w| w > 0.0).unwrap_or(0);
                let last = weights
                    .iter()
                    .rposition(|&w| w > 0.0)
                    .map_or(first, |l| l + 1);
                (first, weights[first..last].to_vec())
            })
            .collect();
        Ok(Self { bands, bins })
    }

    /// Number of bands.
    pub fn n_mels(&self) -> usize {
        self.bands.len()
    }

    /// Number of FFT bins the bank expects.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Band powers of one power spectrum into `out` (`n_mels()` values).
    pub fn apply(&self, power: &[f64], out: &mut [f64]) {
        debug_assert_eq!(power.len(), self.bins);
        for (o, (first, w)) in out.iter_mut().zip(&self.bands) {
            *o = w.iter().zip(&power[*first..]).map(|(a, b)| a * b).sum();
        }
    }
}

/// `ln(max(x, LOG_FLOOR))` in place.
pub fn log_floor(values: &mut [f64]) {
    for v in values {
        *v = v.max(LOG_FLOOR).ln();
    }
}

/// 27-band (or any) log-mel of a whole clip, `[frames][n_mels]`: librosa
/// `np.log(np.maximum(melspectrogram(y, sr, n_fft, hop_length=sr/fps, n_mels, fmin=0, fmax,
/// htk=False), 1e-6))` where `sr / fps` is an integer.
pub fn log_mel(
    samples: &[f32],
    framing: Framing,
    n_fft: usize,
    n_mels: usize,
    fmax: f64,
) -> Result<Vec<Vec<f64>>, AudioError> {
    let bank = MelFilterbank::slaney(framing.sample_rate, n_fft, n_mels, 0.0, fmax)?;
    Ok(power_spectrogram(samples, framing, n_fft)?
        .iter()
        .map(|p| {
            let mut m = vec![0.0; n_mels];
            bank.apply(p, &mut m);
            log_floor(&mut m);
            m
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slaney_scale_round_trips_and_hits_its_knots() {
        // Hand-computed knots: 1 kHz is mel 15; 6.4 kHz is mel 15 + 27.
        assert!((hz_to_mel(1000.0) - 15.0).abs() < 1e-12);
        assert!((hz_to_mel(6400.0) - 42.0).abs() < 1e-9);
        assert!((hz_to_mel(200.0 / 3.0) - 1.0).abs() < 1e-12);
        for hz in [0.0, 50.0, 999.0, 1000.0, 4321.0, 8000.0] {
            assert!((mel_to_hz(hz_to_mel(hz)) - hz).abs() < 1e-9);
        }
    }

    #[test]
    fn slaney_normalisation_gives_each_triangle_unit_area_in_hz() {
        // Equal-area ("slaney") triangles integrate to 1 over frequency: sum(w) * bin_width ~ 1.
        let bank = MelFilterbank::slaney(16000, 4096, 27, 0.0, 8000.0).unwrap();
        let bin_hz = 8000.0 / 2048.0;
        for (_, w) in &bank.bands {
            let area: f64 = w.iter().sum::<f64>() * bin_hz;
            assert!((area - 1.0).abs() < 0.02, "area {area}");
        }
        assert!(MelFilterbank::slaney(16000, 2048, 27, 0.0, 9000.0).is_err());
    }
}
