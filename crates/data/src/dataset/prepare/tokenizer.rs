//! Fitting the built-in tokenizer (SPEC 3.2 option 2) on the training split when some
//! persons have no `<clip>.tokens.npy`: MFCC(13) + deltas at 50 Hz of every training WAV,
//! an evenly spaced subset per clip so the total stays within `max_frames`, then seeded
//! k-means.

use crate::audio::codebook::Codebook;
use crate::audio::kmeans::{KMeansConfig, fit};
use crate::audio::mfcc::mfcc_features;
use crate::audio::resample::{PIPELINE_RATE, to_pipeline_rate};
use crate::audio::wav::load_wav;
use std::path::PathBuf;

/// Fits a codebook on the given WAV files.
pub(crate) fn fit_on_files(wavs: &[PathBuf], config: &KMeansConfig) -> Result<Codebook, String> {
    let per_clip = (config.max_frames / wavs.len().max(1)).max(1);
    let mut frames = Vec::new();
    for wav in wavs {
        let pcm = load_wav(wav).map_err(|e| e.to_string())?;
        let samples = to_pipeline_rate(&pcm.samples, pcm.sample_rate).map_err(|e| e.to_string())?;
        let all = mfcc_features(&samples, PIPELINE_RATE).map_err(|e| e.to_string())?;
        let step = all.len().div_ceil(per_clip).max(1);
        frames.extend(all.into_iter().step_by(step));
    }
    fit(&frames, config).map_err(|e| e.to_string())
}
