//! Speech features aligned to motion frames (SPEC 3.2, paper sec. 3.1 "Speech").
//!
//! WAV in ([`wav`]), 16 kHz mono ([`resample`]), one [`extractor::FeatureRow`] per motion
//! frame out: 27 log-mel bands, onset strength, an onset flag, the rhythm curve and a semantic
//! token. Frame `k` is centred on sample `round(k * sr / fps)` ([`stft::Framing`]).
//!
//! Files, one concept each: [`wav`] (decoding, validation), [`resample`] (rubato FFT
//! resampler), [`stft`] (framing, Hann power spectrum), [`mel`] (Slaney filterbank, log-mel),
//! [`onset`] (librosa onset strength), [`peaks`] (librosa peak picking), [`rhythm`] (RMS,
//! Gaussian smoothing, rhythm curve), [`mfcc`] (MFCC + deltas at 50 Hz), [`kmeans`] and
//! [`codebook`] (the built-in tokenizer), [`tokens`] (`.tokens.npy`, frame-to-token
//! alignment), [`extractor`] (the offline frame-aligned pipeline), [`streaming`] (the same
//! rows incrementally), [`clip`] (one WAV file to rows, as `dyad features` does), [`error`].
//!
//! ```no_run
//! use dyad_data::audio::{clip::clip_features, extractor::FeatureConfig};
//! let f = clip_features("talk.wav".as_ref(), &FeatureConfig::default(), None)?;
//! println!("{} rows of {} mel bands", f.rows.len(), f.rows[0].mel.len());
//! # Ok::<(), dyad_data::audio::AudioError>(())
//! ```
//!
//! # librosa functions versus the pipeline (the streaming decision)
//!
//! Two parts of librosa's recipe look at the whole clip, which a live microphone cannot:
//! `power_to_db(top_db=80)` floors the onset spectrogram at the clip's maximum minus 80 dB,
//! `onset_detect` scales the envelope by its clip maximum before peak picking, and the SPEC's
//! rhythm curve is scaled to [0, 1] by its clip maximum. So there are two layers:
//!
//! 1. **librosa-matching functions** ([`mel::log_mel`], [`onset::onset_strength`],
//!    [`onset::onset_detect`], [`rhythm::rhythm_curve_clip`]) with whole-clip semantics.
//!    They are what the golden tests compare against librosa 0.11, and what analysis code
//!    (e.g. the beat-align metric) should call.
//! 2. **the pipeline** ([`extractor`]), used by dataset preprocessing *and* the real-time
//!    runtime, so that training and live inputs are computed by one definition. It uses the
//!    same kernels with every clip-wide maximum replaced by a *running* maximum over what has
//!    been seen so far:
//!    - dB floor of onset frame `k`: `10 log10(max over mel powers of frames 0..=k) - 80`;
//!    - onset decision at frame `n`: the envelope is divided by `max(env[0..=n + L])`, where
//!      `L` is the peak picker's look-ahead (`post_avg - 1`, 2 frames at 16 kHz / 30 fps);
//!    - rhythm at frame `n`: the smoothed curve divided by its maximum over frames `0..=n`.
//!
//!    Everything else (mel, RMS, flux, windows, Gaussian with reflection at both clip ends) is
//!    exactly librosa's. From the frame on which all three running maxima have reached their
//!    clip values, the pipeline's dB floor, onset scale and rhythm scale equal librosa's; rows
//!    before it can differ (and, through the Gaussian, up to 8 frames after an onset that
//!    differed). The golden test `pipeline_rows_equal_librosa_once_the_running_maxima_have_settled`
//!    checks this against the librosa fixture.
//!
//! The offline pipeline ([`extractor::extract`]) computes whole arrays; the streaming one
//! ([`streaming::StreamingExtractor`]) keeps only the recent tail and emits row `n` once the
//! samples up to the centre of frame `n + D` plus `n_fft / 2` have arrived, `D` =
//! peak look-ahead + Gaussian radius (8) = 10 frames at 16 kHz / 30 fps: 333 ms + 64 ms, about
//! 0.4 s of latency. The built-in token of row `n` needs 50 Hz MFCC frame
//! `round(n * 50 / fps) + 8` plus 16 ms (two 4-frame delta windows), about 0.18 s, inside the
//! same latency. Both forms produce bit-identical rows (tested with random chunk sizes). The
//! real-time runtime keeps one [`streaming::StreamingExtractor`] per microphone at 16 kHz and
//! pulls the rows of each motion frame as they appear.

pub mod clip;
pub mod codebook;
pub mod error;
pub mod extractor;
pub mod kmeans;
pub mod mel;
pub mod mfcc;
pub mod onset;
pub mod peaks;
pub mod resample;
pub mod rhythm;
pub mod stft;
pub mod streaming;
pub mod tokens;
pub mod wav;

pub use error::AudioError;
