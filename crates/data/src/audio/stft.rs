//! Frame-centred framing and the power spectrum of one frame.
//!
//! Frame `k` of a signal at `sr` Hz for a feature rate of `fps` frames per second is centred on
//! sample `round(k * sr / fps)` (SPEC 3.2) and covers `[centre - n_fft/2, centre + n_fft/2)`,
//! with zeros outside the signal. A clip of `len` samples has `floor(len * fps / sr) + 1`
//! frames. Where `sr / fps` is an integer hop this is exactly librosa 0.11's
//! `stft(center=True, pad_mode="constant")` framing (`1 + len // hop` frames, zero padding; the
//! default `pad_mode` became `"constant"` in librosa 0.10).
//!
//! The window is the periodic Hann window (`scipy.signal.get_window("hann", n_fft)`), and the
//! power spectrum is `|rfft(window * frame)|^2` over `n_fft / 2 + 1` bins, as librosa's
//! `melspectrogram(power=2.0)` computes it.

use std::sync::Arc;

use realfft::{RealFftPlanner, RealToComplex};

use super::error::AudioError;

/// Integer framing of a clip: where frames are centred and how many there are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Framing {
    /// Sample rate of the signal, Hz.
    pub sample_rate: u32,
    /// Frames per second (the motion frame rate, or 50 for tokens).
    pub fps: u32,
}

impl Framing {
    /// Validates that both rates are positive.
    pub fn new(sample_rate: u32, fps: u32) -> Result<Self, AudioError> {
        if sample_rate == 0 || fps == 0 {
            return Err(AudioError::InvalidConfig {
                name: "sample_rate/fps",
                value: format!("{sample_rate}/{fps}"),
                reason: "both must be positive".into(),
            });
        }
        Ok(Self { sample_rate, fps })
    }

    /// `round(k * sr / fps)`, half up, in exact integer arithmetic.
    pub fn centre(&self, k: usize) -> usize {
        let num = 2 * k as u128 * u128::from(self.sample_rate) + u128::from(self.fps);
        (num / (2 * u128::from(self.fps))) as usize
    }

    /// `floor(len * fps / sr) + 1` frames for a clip of `len` samples.
    pub fn frame_count(&self, len: usize) -> usize {
        (len as u128 * u128::from(self.fps) / u128::from(self.sample_rate)) as usize + 1
    }

    /// Hop in samples, `sr / fps` (fractional where it does not divide).
    pub fn hop(&self) -> f64 {
        f64::from(self.sample_rate) / f64::from(self.fps)
    }

    /// `floor(n_fft / (2 * hop))` in integers: librosa's `n_fft // (2 * hop_length)` frame
    /// shift of the onset envelope (`onset_strength_multi`, `center=True`).
    pub fn centre_shift(&self, n_fft: usize) -> usize {
        (n_fft as u128 * u128::from(self.fps) / (2 * u128::from(self.sample_rate))) as usize
    }
}

/// Copies frame `[centre - n/2, centre + n/2)` of `signal` into `out`, zero outside.
/// `offset` is the absolute index of `signal[0]` (streaming keeps only a tail of the signal).
pub fn copy_frame(signal: &[f32], offset: usize, centre: usize, out: &mut [f64]) {
    let half = out.len() / 2;
    for (i, o) in out.iter_mut().enumerate() {
        let abs = (centre + i).checked_sub(half);
        *o = match abs.and_then(|a| a.checked_sub(offset)) {
            Some(j) if j < signal.len() => f64::from(signal[j]),
            _ => 0.0,
        };
    }
}

/// Power spectrum of one windowed frame, `n_fft / 2 + 1` bins.
pub struct PowerSpectrum {
    n_fft: usize,
    window: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
    input: Vec<f64>,
    spectrum: Vec<realfft::num_complex::Complex<f64>>,
    scratch: Vec<realfft::num_complex::Complex<f64>>,
}

impl std::fmt::Debug for PowerSpectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PowerSpectrum")
            .field("n_fft", &self.n_fft)
            .finish()
    }
}

impl PowerSpectrum {
    /// Plans an FFT of `n_fft` points (even, >= 2).
    pub fn new(n_fft: usize) -> Result<Self, AudioError> {
        if n_fft < 2 || !n_fft.is_multiple_of(2) {
            return Err(AudioError::InvalidConfig {
                name: "n_fft",
                value: n_fft.to_string(),
                reason: "must be even and at least 2".into(),
            });
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n_fft);
        Ok(Self {
            n_fft,
            window: hann_periodic(n_fft),
            input: fft.make_input_vec(),
            spectrum: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
        })
    }

    /// FFT size.
    pub fn n_fft(&self) -> usize {
        self.n_fft
    }

    /// Number of bins, `n_fft / 2 + 1`.
    pub fn bins(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// `|rfft(hann * frame)|^2` into `out` (`bins()` values); `frame` has `n_fft` samples.
    pub fn compute(&mut self, frame: &[f64], out: &mut [f64]) {
        debug_assert_eq!(frame.len(), self.n_fft);
        for ((i, &x), &w) in self.input.iter_mut().zip(frame).zip(&self.window) {
            *i = x * w;
        }
        self.fft
            .process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
            .expect("buffers come from the same FFT plan, so their sizes match");
        for (o, c) in out.iter_mut().zip(&self.spectrum) {
            *o = c.norm_sqr();
        }
    }
}

/// Power spectra of every frame of a whole clip, `[frames][n_fft / 2 + 1]`.
pub fn power_spectrogram(
    samples: &[f32],
    framing: Framing,
    n_fft: usize,
) -> Result<Vec<Vec<f64>>, AudioError> {
    let mut ps = PowerSpectrum::new(n_fft)?;
    let mut frame = vec![0.0; n_fft];
    Ok((0..framing.frame_count(samples.len()))
        .map(|k| {
            copy_frame(samples, 0, framing.centre(k), &mut frame);
            let mut out = vec![0.0; ps.bins()];
            ps.compute(&frame, &mut out);
            out
        })
        .collect())
}

/// Periodic Hann window `0.5 - 0.5 cos(2 pi n / N)`, `n = 0..N` (scipy `get_window("hann")`).
pub fn hann_periodic(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_are_exact_when_the_hop_is_fractional() {
        let f = Framing::new(16000, 30).unwrap();
        // 16000/30 = 533.33..: k=1 -> 533, k=2 -> 1066.67 -> 1067, k=3 -> 1600 exactly.
        assert_eq!(
            [f.centre(0), f.centre(1), f.centre(2), f.centre(3)],
            [0, 533, 1067, 1600]
        );
        assert_eq!(f.centre(30_000), 16_000_000);
        assert_eq!(f.frame_count(16000), 31);
        assert_eq!(f.centre_shift(2048), 1);
        let g = Framing::new(48000, 30).unwrap();
        assert_eq!(
            (g.centre(7), g.frame_count(1599), g.frame_count(1600)),
            (11200, 1, 2)
        );
        assert_eq!(g.centre_shift(2048), 0);
    }

    #[test]
    fn frames_are_zero_padded_at_both_ends() {
        let signal: Vec<f32> = (1..=6).map(|v| v as f32).collect();
        let mut out = vec![0.0; 4];
        copy_frame(&signal, 0, 0, &mut out);
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0]);
        copy_frame(&signal, 0, 5, &mut out);
        assert_eq!(out, [4.0, 5.0, 6.0, 0.0]);
        copy_frame(&signal[2..], 2, 4, &mut out);
        assert_eq!(out, [3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn a_bin_centred_sine_puts_its_power_in_one_bin() {
        // Periodic Hann on a bin-centred sine of amplitude A: |X[m]| = A * N / 4 (hand-computed:
        // the window's DC gain is N/2 and a real sine splits its amplitude over +-m).
        let n = 64;
        let frame: Vec<f64> = (0..n)
            .map(|i| (2.0 * std::f64::consts::PI * 8.0 * i as f64 / n as f64).sin())
            .collect();
        let mut ps = PowerSpectrum::new(n).unwrap();
        let mut out = vec![0.0; ps.bins()];
        ps.compute(&frame, &mut out);
        assert!((out[8] - (n as f64 / 4.0).powi(2)).abs() < 1e-9);
        assert!((out[7] - (n as f64 / 8.0).powi(2)).abs() < 1e-9);
        assert!(out[12] < 1e-20);
        assert!(PowerSpectrum::new(7).is_err());
    }
}
