//! Speech features aligned to motion frames (SPEC 3.2, paper sec. 3.1 "Speech").
//!
//! WAV in ([`wav`]), 16 kHz mono ([`resample`]), one [`extractor::FeatureRow`] per motion
//! frame out: 27 log-mel bands, onset strength, an onset flag, the rhythm curve and a semantic
//! token. Frame `k` is centred on sample `round(k * sr / fps)` ([`stft::Framing`]).
//!
//! Files, one concept each: [`wav`] (decoding), [`resample`] (rubato FFT resampler),
//! [`stft`] (framing, Hann power spectrum), [`mel`] (Slaney filterbank, log-mel),
//! [`onset`] (librosa onset strength), [`peaks`] (librosa peak picking), [`rhythm`] (RMS,
//! Gaussian smoothing, rhythm curve), [`extractor`] (the offline frame-aligned pipeline),
//! [`error`].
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
//!    exactly librosa's. Where a clip starts with its loudest material the two layers agree;
//!    otherwise they differ only while the running maxima are still rising.
//!
//! The offline pipeline ([`extractor::extract`]) computes whole arrays; the streaming one
//! ([`streaming::StreamingExtractor`]) keeps only the recent tail and emits row `n` once the
//! samples up to the centre of frame `n + D` plus `n_fft / 2` have arrived, `D` =
//! peak look-ahead + Gaussian radius (8) = 10 frames at 30 fps, about 0.4 s of latency; with
//! built-in tokens, up to 8 more 50 Hz MFCC frames for the deltas. Both produce bit-identical
//! rows (tested with random chunk sizes).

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
