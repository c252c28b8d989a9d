//! MFCC(13) + delta + delta-delta at 50 Hz: the input of the built-in speech tokenizer
//! (SPEC 3.2 "semantic token", option 2; the same idea as HuBERT's first-iteration targets).
//!
//! Samples at any rate in, 39 values per 20 ms frame out. Frame `j` is centred on sample
//! `round(j * sr / 50)` ([`super::stft::Framing`]), so 50 Hz frame `j` lines up with
//! SpeechTokenizer token `j`.
//! - MFCC: librosa `feature.mfcc(S=power_to_db(melspectrogram(y, sr, n_fft=512,
//!   hop_length=sr/50, n_mels=40, fmax=min(8000, sr/2)), top_db=None), n_mfcc=13)`, i.e. DCT-II
//!   with orthonormal scaling of the dB mel spectrum. `top_db` is off so that a frame depends
//!   only on its own samples (streamable). 512 points = 32 ms at 16 kHz, a usual speech window.
//! - delta: the regression formula of the HTK book (sec. 5.6),
//!   `d[t] = sum_{k=1..4} k (c[t+k] - c[t-k]) / (2 sum k^2)`, window 9, indices clamped to
//!   the clip (HTK's edge replication). In the interior this equals librosa
//!   `feature.delta(width=9, order=1)` (a Savitzky-Golay first derivative); at the edges
//!   librosa's `mode="interp"` fits a polynomial instead.
//! - delta-delta: the same regression applied to the deltas (HTK), reading `c` up to 8 frames
//!   ahead.

use super::error::AudioError;
use super::mel::MelFilterbank;
use super::onset::power_to_db;
use super::stft::{Framing, PowerSpectrum, copy_frame};

/// Token / MFCC frame rate (SpeechTokenizer's 20 ms frames).
pub const TOKEN_RATE: u32 = 50;
/// FFT size of the MFCC analysis.
pub const MFCC_N_FFT: usize = 512;
/// Mel bands under the cepstrum.
pub const MFCC_MELS: usize = 40;
/// Cepstral coefficients kept.
pub const N_MFCC: usize = 13;
/// Values per frame: MFCC, delta, delta-delta.
pub const MFCC_DIM: usize = 3 * N_MFCC;
/// Frames on each side read by one delta.
pub const DELTA_RADIUS: usize = 4;

/// Per-frame MFCC computation (FFT plan, filterbank and DCT matrix made once).
#[derive(Debug)]
pub struct MfccAnalyzer {
    framing: Framing,
    spectrum: PowerSpectrum,
    bank: MelFilterbank,
    dct: Vec<[f64; MFCC_MELS]>,
    frame: Vec<f64>,
    power: Vec<f64>,
    mel: Vec<f64>,
}

impl MfccAnalyzer {
    /// For a signal at `sample_rate` Hz (frames at 50 Hz).
    pub fn new(sample_rate: u32) -> Result<Self, AudioError> {
        let framing = Framing::new(sample_rate, TOKEN_RATE)?;
        let fmax = (f64::from(sample_rate) / 2.0).min(8000.0);
        let spectrum = PowerSpectrum::new(MFCC_N_FFT)?;
        let bank = MelFilterbank::slaney(sample_rate, MFCC_N_FFT, MFCC_MELS, 0.0, fmax)?;
        let n = MFCC_MELS as f64;
        let dct = (0..N_MFCC)
            .map(|i| {
                let scale = if i == 0 {
                    (1.0 / n).sqrt()
                } else {
                    (2.0 / n).sqrt()
                };
                let mut row = [0.0; MFCC_MELS];
                for (m, r) in row.iter_mut().enumerate() {
                    *r = scale
                        * (std::f64::consts::PI * i as f64 * (2 * m + 1) as f64 / (2.0 * n)).cos();
                }
                row
            })
            .collect();
        Ok(Self {
            framing,
            power: vec![0.0; spectrum.bins()],
            spectrum,
            bank,
            dct,
            frame: vec![0.0; MFCC_N_FFT],
            mel: vec![0.0; MFCC_MELS],
        })
    }

    /// The 50 Hz framing.
    pub fn framing(&self) -> Framing {
        self.framing
    }

    /// Samples after a frame's centre that the frame reads (exclusive end offset).
    pub fn half_window(&self) -> usize {
        MFCC_N_FFT / 2
    }

    /// MFCCs of frame `j`; `signal[0]` is absolute sample `offset`.
    pub fn frame(&mut self, signal: &[f32], offset: usize, j: usize) -> [f64; N_MFCC] {
        copy_frame(signal, offset, self.framing.centre(j), &mut self.frame);
        self.spectrum.compute(&self.frame, &mut self.power);
        self.bank.apply(&self.power, &mut self.mel);
        for m in &mut self.mel {
            *m = power_to_db(*m);
        }
        let mut out = [0.0; N_MFCC];
        for (o, row) in out.iter_mut().zip(&self.dct) {
            *o = row.iter().zip(&self.mel).map(|(a, b)| a * b).sum();
        }
        out
    }
}

/// HTK regression delta at frame `t` of a `len`-frame sequence read through `x`.
pub fn delta_at<const D: usize>(t: usize, len: usize, x: impl Fn(usize) -> [f64; D]) -> [f64; D] {
    let denom: f64 = 2.0 * (1..=DELTA_RADIUS).map(|k| (k * k) as f64).sum::<f64>();
    let mut out = [0.0; D];
    for k in 1..=DELTA_RADIUS {
        let ahead = x((t + k).min(len - 1));
        let behind = x(t.saturating_sub(k));
        for ((o, a), b) in out.iter_mut().zip(ahead).zip(behind) {
            *o += k as f64 * (a - b);
        }
    }
    out.map(|v| v / denom)
}

/// `[mfcc | delta | delta-delta]` rows from per-frame MFCCs and their deltas.
pub fn stack(c: &[f64; N_MFCC], d: &[f64; N_MFCC], dd: &[f64; N_MFCC]) -> [f64; MFCC_DIM] {
    let mut out = [0.0; MFCC_DIM];
    out[..N_MFCC].copy_from_slice(c);
    out[N_MFCC..2 * N_MFCC].copy_from_slice(d);
    out[2 * N_MFCC..].copy_from_slice(dd);
    out
}

/// MFCCs of every 50 Hz frame of a clip.
pub fn mfcc(samples: &[f32], sample_rate: u32) -> Result<Vec<[f64; N_MFCC]>, AudioError> {
    let mut a = MfccAnalyzer::new(sample_rate)?;
    Ok((0..a.framing().frame_count(samples.len()))
        .map(|j| a.frame(samples, 0, j))
        .collect())
}

/// The 39-dimensional tokenizer features of every 50 Hz frame of a clip.
pub fn mfcc_features(
    samples: &[f32],
    sample_rate: u32,
) -> Result<Vec<[f64; MFCC_DIM]>, AudioError> {
    let c = mfcc(samples, sample_rate)?;
    let n = c.len();
    let d: Vec<[f64; N_MFCC]> = (0..n).map(|t| delta_at(t, n, |j| c[j])).collect();
    let dd: Vec<[f64; N_MFCC]> = (0..n).map(|t| delta_at(t, n, |j| d[j])).collect();
    Ok((0..n).map(|t| stack(&c[t], &d[t], &dd[t])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delta_of_a_ramp_is_its_slope_and_clamps_at_the_edges() {
        let ramp = |j: usize| [2.0 * j as f64];
        assert!((delta_at(10, 20, ramp)[0] - 2.0).abs() < 1e-12);
        // t = 0 with clamping: sum_k k (2k - 0) / 60 = 2 * 30 / 60 = 1.
        assert!((delta_at(0, 20, ramp)[0] - 1.0).abs() < 1e-12);
        assert_eq!(delta_at(3, 7, |_| [5.0; 2]), [0.0; 2]);
    }

    #[test]
    fn dct_row_zero_is_the_scaled_mean() {
        let a = MfccAnalyzer::new(16000).unwrap();
        let s: f64 = a.dct[0].iter().sum();
        assert!((s - (MFCC_MELS as f64).sqrt()).abs() < 1e-12);
        let dot: f64 = a.dct[1].iter().zip(&a.dct[2]).map(|(x, y)| x * y).sum();
        assert!(dot.abs() < 1e-12, "DCT rows are orthogonal");
    }
}
