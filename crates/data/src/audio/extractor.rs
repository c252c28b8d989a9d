//! The frame-aligned feature pipeline, offline form: a whole clip in, one [`FeatureRow`] per
//! motion frame out (SPEC 3.2). The definition (running maxima instead of clip maxima) and
//! why are in the docs of [`super`]; [`super::streaming::StreamingExtractor`] computes the
//! same rows incrementally, bit for bit.
//!
//! Row `k` (frame centred on sample `round(k * sr / fps)`, `n_fft` window):
//! - `mel`: 27 Slaney log-mel bands, fmax 8 kHz ([`super::mel`]);
//! - `onset_strength`: librosa's spectral flux on a 128-band dB mel spectrogram, floored at
//!   `10 log10(max mel power over frames 0..=k) - 80` ([`super::onset`]);
//! - `onset`: librosa's peak picking on the envelope scaled by `max(env[0..=k + L])`
//!   ([`super::peaks`]);
//! - `rhythm`: Gaussian-smoothed RMS-weighted onsets over their running maximum
//!   ([`super::rhythm`]);
//! - `token`: the 50 Hz token nearest the frame centre ([`super::tokens`]).

use serde::{Deserialize, Serialize};

use super::error::AudioError;
use super::mel::{LOG_FLOOR, MelFilterbank};
use super::mfcc::{N_MFCC, delta_at, mfcc, stack};
use super::onset::{ONSET_MELS, TOP_DB, flux, onset_filterbank, power_to_db};
use super::peaks::{PeakParams, PeakPicker, normaliser};
use super::rhythm::{GaussianKernel, SIGMA, rms};
use super::stft::{Framing, PowerSpectrum, copy_frame};
use super::tokens::{TokenSource, token_index};

/// Log-mel bands per row (SPEC 3.2).
pub const N_MELS: usize = 27;

/// Settings of the pipeline. The defaults are the SPEC's; a config file names only what differs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureConfig {
    /// Motion frames per second: one row per motion frame.
    pub fps: u32,
    /// FFT size (2048 at 16 kHz, SPEC 3.2), also the RMS frame length.
    pub n_fft: usize,
    /// Highest mel frequency of the 27 bands.
    pub fmax: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            fps: 30,
            n_fft: 2048,
            fmax: 8000.0,
        }
    }
}

/// The features of one motion frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureRow {
    /// Natural-log mel band energies (floor 1e-6).
    pub mel: [f32; N_MELS],
    /// Onset strength (mean positive dB flux).
    pub onset_strength: f32,
    /// Whether the frame is an onset.
    pub onset: bool,
    /// Rhythm curve in [0, 1].
    pub rhythm: f32,
    /// Semantic token, when the clip has a token source.
    pub token: Option<u32>,
}

impl FeatureRow {
    /// The row in the model's speech layout (`crate::layout`, `[29]`): mel, rhythm, token
    /// index (-1 without a token source). Prepare and the runtime both build their rows here.
    pub fn speech_row(&self) -> [f32; crate::layout::SPEECH_DIM] {
        let mut out = [0.0; crate::layout::SPEECH_DIM];
        out[crate::layout::MEL].copy_from_slice(&self.mel);
        out[crate::layout::RHYTHM] = self.rhythm;
        out[crate::layout::TOKEN] = self.token.map_or(-1.0, |t| t as f32);
        out
    }
}

/// Per-frame measurements shared by the offline and streaming forms.
#[derive(Debug, Clone)]
pub(crate) struct FrameStats {
    pub mel: [f32; N_MELS],
    pub onset_db: Vec<f64>,
    pub max_power: f64,
    pub rms: f64,
}

/// Everything fixed for a (sample rate, config) pair.
#[derive(Debug)]
pub(crate) struct Analyzer {
    pub framing: Framing,
    pub n_fft: usize,
    pub shift: usize,
    pub peaks: PeakParams,
    pub kernel: GaussianKernel,
    spectrum: PowerSpectrum,
    mel_bank: MelFilterbank,
    onset_bank: MelFilterbank,
    frame: Vec<f64>,
    power: Vec<f64>,
    band: Vec<f64>,
}

impl Analyzer {
    pub fn new(sample_rate: u32, config: &FeatureConfig) -> Result<Self, AudioError> {
        let framing = Framing::new(sample_rate, config.fps)?;
        let spectrum = PowerSpectrum::new(config.n_fft)?;
        Ok(Self {
            framing,
            n_fft: config.n_fft,
            shift: framing.centre_shift(config.n_fft),
            peaks: PeakParams::librosa_defaults(framing),
            kernel: GaussianKernel::new(SIGMA),
            mel_bank: MelFilterbank::slaney(sample_rate, config.n_fft, N_MELS, 0.0, config.fmax)?,
            onset_bank: onset_filterbank(sample_rate, config.n_fft)?,
            frame: vec![0.0; config.n_fft],
            power: vec![0.0; spectrum.bins()],
            band: vec![0.0; ONSET_MELS],
            spectrum,
        })
    }

    /// Measures frame `k`; `signal[0]` is absolute sample `offset`.
    pub fn frame(&mut self, signal: &[f32], offset: usize, k: usize) -> FrameStats {
        copy_frame(signal, offset, self.framing.centre(k), &mut self.frame);
        self.spectrum.compute(&self.frame, &mut self.power);
        let mut mel = [0.0; N_MELS];
        self.mel_bank.apply(&self.power, &mut mel);
        self.onset_bank.apply(&self.power, &mut self.band);
        FrameStats {
            mel: mel.map(|m| m.max(LOG_FLOOR).ln() as f32),
            max_power: self.band.iter().copied().fold(0.0, f64::max),
            onset_db: self.band.iter().map(|&p| power_to_db(p)).collect(),
            rms: rms(&self.frame),
        }
    }

    /// Onset strength of frame `k` given the dB frames `k - shift - 1`, `k - shift` and the
    /// running maximum mel power over frames `0..=k`.
    pub fn onset_strength<'a>(
        &self,
        k: usize,
        db: impl Fn(usize) -> &'a [f64],
        running_max_power: f64,
    ) -> f64 {
        if k <= self.shift {
            return 0.0;
        }
        let floor = power_to_db(running_max_power) - TOP_DB;
        flux(db(k - self.shift - 1), db(k - self.shift), floor)
    }
}

/// Rhythm value from a smoothed value and the running maximum of smoothed values.
pub(crate) fn scaled_rhythm(smoothed: f64, running_max: f64) -> f32 {
    if running_max > 0.0 {
        (smoothed / running_max) as f32
    } else {
        0.0
    }
}

/// The 50 Hz tokens of a clip from its source (`None` when there is no source).
pub(crate) fn tokens_50hz(
    samples: &[f32],
    sample_rate: u32,
    source: &TokenSource,
) -> Result<Option<Vec<u32>>, AudioError> {
    Ok(match source {
        TokenSource::None => None,
        TokenSource::Precomputed(t) => Some(t.clone()),
        TokenSource::Codebook(book) => {
            let c = mfcc(samples, sample_rate)?;
            let n = c.len();
            let d: Vec<[f64; N_MFCC]> = (0..n).map(|t| delta_at(t, n, |j| c[j])).collect();
            let dd: Vec<[f64; N_MFCC]> = (0..n).map(|t| delta_at(t, n, |j| d[j])).collect();
            Some(
                (0..n)
                    .map(|t| book.assign(&stack(&c[t], &d[t], &dd[t])))
                    .collect::<Vec<_>>(),
            )
        }
    })
}

/// Token of motion frame `k` from 50 Hz tokens (nearest in time, clamped to the last).
pub(crate) fn token_for(tokens: &[u32], k: usize, fps: u32) -> Option<u32> {
    tokens.last()?;
    Some(tokens[token_index(k, fps).min(tokens.len() - 1)])
}

/// Feature rows of a whole clip at `sample_rate` (the pipelines pass 16 kHz audio).
pub fn extract(
    samples: &[f32],
    sample_rate: u32,
    config: &FeatureConfig,
    tokens: &TokenSource,
) -> Result<Vec<FeatureRow>, AudioError> {
    let mut a = Analyzer::new(sample_rate, config)?;
    let n = a.framing.frame_count(samples.len());
    let stats: Vec<FrameStats> = (0..n).map(|k| a.frame(samples, 0, k)).collect();

    let mut running_power = 0.0f64;
    let env: Vec<f64> = (0..n)
        .map(|k| {
            running_power = running_power.max(stats[k].max_power);
            a.onset_strength(k, |j| &stats[j].onset_db, running_power)
        })
        .collect();
    let mut prefix_max = Vec::with_capacity(n);
    let mut m = 0.0f64;
    for &e in &env {
        m = m.max(e);
        prefix_max.push(m);
    }

    let look_ahead = a.peaks.look_ahead();
    let mut picker = PeakPicker::new(a.peaks);
    let onsets: Vec<bool> = (0..n)
        .map(|k| {
            let scale = normaliser(prefix_max[(k + look_ahead).min(n - 1)]);
            picker.decide(k, n, |j| env[j] / scale)
        })
        .collect();

    let impulses: Vec<f64> = (0..n)
        .map(|k| if onsets[k] { stats[k].rms } else { 0.0 })
        .collect();
    let mut running_smooth = 0.0f64;
    let rhythm: Vec<f32> = (0..n)
        .map(|k| {
            let s = a.kernel.at(k, n, |j| impulses[j]);
            running_smooth = running_smooth.max(s);
            scaled_rhythm(s, running_smooth)
        })
        .collect();

    let tokens = tokens_50hz(samples, sample_rate, tokens)?;
    Ok((0..n)
        .map(|k| FeatureRow {
            mel: stats[k].mel,
            onset_strength: env[k] as f32,
            onset: onsets[k],
            rhythm: rhythm[k],
            token: tokens.as_deref().and_then(|t| token_for(t, k, config.fps)),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::mel::log_mel;
    use crate::audio::onset::onset_strength;

    fn speechy(n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 16000.0;
                let env = (2.0 * std::f64::consts::PI * 3.0 * t)
                    .sin()
                    .max(0.0)
                    .powi(2);
                (0.3 * env
                    * ((2.0 * std::f64::consts::PI * 220.0 * t).sin()
                        + 0.3 * (2.0 * std::f64::consts::PI * 1300.0 * t).sin()))
                    as f32
            })
            .collect()
    }

    #[test]
    fn rows_match_the_librosa_functions_where_the_running_maxima_have_settled() {
        // A signal whose loudest frame comes first: the running dB floor equals the clip's from
        // frame 0, so onset strength equals the whole-clip librosa function everywhere.
        let mut x = speechy(32000);
        x[0..200].iter_mut().for_each(|v| *v = 0.9);
        let config = FeatureConfig::default();
        let framing = Framing::new(16000, 30).unwrap();
        let rows = extract(&x, 16000, &config, &TokenSource::None).unwrap();
        let mel = log_mel(&x, framing, 2048, 27, 8000.0).unwrap();
        let env = onset_strength(&x, framing, 2048).unwrap();
        assert_eq!(rows.len(), framing.frame_count(x.len()));
        for (k, row) in rows.iter().enumerate() {
            for (ours, theirs) in row.mel.iter().zip(&mel[k]) {
                assert!((f64::from(*ours) - theirs).abs() < 1e-5);
            }
            assert!(
                (f64::from(row.onset_strength) - env[k]).abs() < 1e-4,
                "frame {k}"
            );
            assert!((0.0..=1.0).contains(&row.rhythm));
            assert_eq!(row.token, None);
        }
        assert!(
            rows.iter().any(|r| r.onset),
            "a 3 Hz syllable rhythm has onsets"
        );
    }

    #[test]
    fn precomputed_tokens_are_sampled_at_frame_centres() {
        let x = speechy(16000);
        let tokens: Vec<u32> = (0..51).collect();
        let rows = extract(
            &x,
            16000,
            &FeatureConfig::default(),
            &TokenSource::Precomputed(tokens),
        )
        .unwrap();
        let got: Vec<u32> = rows.iter().map(|r| r.token.unwrap()).collect();
        assert_eq!(&got[..4], &[0, 2, 3, 5]);
        assert_eq!(*got.last().unwrap(), 50);
    }
}
