//! Typed errors of the audio pipeline. Every variant that comes from a file names the file and
//! says what to do about it; none of them panics on user input.

use std::path::PathBuf;

/// Everything that can go wrong between a WAV / `.npy` / codebook file and feature rows.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// The file could not be opened or parsed as WAV.
    #[error("{path}: cannot read as a WAV file ({reason}); convert it to PCM or IEEE-float WAV")]
    Unreadable { path: PathBuf, reason: String },

    /// The WAV header names a sample layout we do not decode.
    #[error(
        "{path}: unsupported WAV format ({format}); use 8/16/24/32-bit integer or 32-bit float PCM"
    )]
    UnsupportedFormat { path: PathBuf, format: String },

    /// The file holds no samples.
    #[error("{path}: the WAV file holds no samples")]
    Empty { path: PathBuf },

    /// Every sample is (numerically) zero, so there is no speech to featurise.
    #[error("{path}: the audio is silent (peak {peak:e} <= {threshold:e}); check the recording")]
    Silent {
        path: PathBuf,
        peak: f32,
        threshold: f32,
    },

    /// A NaN or infinite sample (only possible in float WAV files).
    #[error("{path}: sample {index} is not finite ({value}); repair or re-export the file")]
    NonFinite {
        path: PathBuf,
        index: usize,
        value: f32,
    },

    /// A sample rate of zero, or a rate the resampler cannot construct.
    #[error("cannot resample from {from} Hz to {to} Hz: {reason}")]
    Resample { from: u32, to: u32, reason: String },

    /// A feature parameter outside its valid range (names the parameter).
    #[error("invalid audio feature setting `{name}` = {value}: {reason}")]
    InvalidConfig {
        name: &'static str,
        value: String,
        reason: String,
    },

    /// A `.tokens.npy` file that is not a 1-D integer array.
    #[error("{path}: not a token file ({reason}); expected a 1-D integer .npy at 50 Hz")]
    BadTokens { path: PathBuf, reason: String },

    /// A codebook file that could not be read, parsed or validated.
    #[error("{path}: bad codebook ({reason}); refit it with the same feature settings")]
    BadCodebook { path: PathBuf, reason: String },

    /// Too little data to fit a k-means codebook of the requested size.
    #[error(
        "cannot fit a codebook of {k} centroids from {points} MFCC frames; use more audio or a smaller K"
    )]
    TooFewFrames { k: usize, points: usize },

    /// `push` after `finish` on a streaming extractor.
    #[error("the audio stream was already finished; create a new extractor for new audio")]
    StreamFinished,

    /// Writing an output file failed.
    #[error("{path}: cannot write ({source})")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
