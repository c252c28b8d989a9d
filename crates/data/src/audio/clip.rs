//! One WAV file to feature rows, the way the dataset pipeline and `dyad features` do it:
//! a path in, 16 kHz rows plus where the tokens came from out.
//!
//! Steps: [`load_wav`] (mono, validated) -> [`to_pipeline_rate`] (16 kHz) -> token source ->
//! [`extract`]. The token source is, in order of preference: `<clip>.tokens.npy` next to the
//! WAV (SPEC 3.2 option 1; its length must match the audio within 100 ms), the given
//! codebook (option 2), or none (`token = None`, written as -1).

use std::path::{Path, PathBuf};

use super::codebook::Codebook;
use super::error::AudioError;
use super::extractor::{FeatureConfig, FeatureRow, extract};
use super::resample::{PIPELINE_RATE, to_pipeline_rate};
use super::tokens::{TokenSource, check_coverage, read_tokens, tokens_path};
use super::wav::load_wav;

/// Where a clip's token column came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenOrigin {
    /// Read from this `.tokens.npy`.
    File(PathBuf),
    /// Computed by the built-in tokenizer with a codebook.
    Codebook,
    /// No token source: every token is `None`.
    Absent,
}

/// Feature rows of one clip plus provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipFeatures {
    pub rows: Vec<FeatureRow>,
    pub token_origin: TokenOrigin,
    /// Sample rate of the WAV file before resampling.
    pub source_rate: u32,
    /// Duration in seconds.
    pub duration_s: f64,
}

/// Loads `path`, resamples to 16 kHz and extracts one row per motion frame.
pub fn clip_features(
    path: &Path,
    config: &FeatureConfig,
    codebook: Option<&Codebook>,
) -> Result<ClipFeatures, AudioError> {
    let pcm = load_wav(path)?;
    let samples = to_pipeline_rate(&pcm.samples, pcm.sample_rate)?;
    let duration_s = pcm.duration_s();
    let npy = tokens_path(path);
    let (source, token_origin) = if npy.is_file() {
        let tokens = read_tokens(&npy)?;
        check_coverage(&npy, tokens.len(), duration_s)?;
        (TokenSource::Precomputed(tokens), TokenOrigin::File(npy))
    } else if let Some(book) = codebook {
        (
            TokenSource::Codebook(Box::new(book.clone())),
            TokenOrigin::Codebook,
        )
    } else {
        (TokenSource::None, TokenOrigin::Absent)
    };
    let rows = extract(&samples, PIPELINE_RATE, config, &source)?;
    Ok(ClipFeatures {
        rows,
        token_origin,
        source_rate: pcm.sample_rate,
        duration_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_wav(path: &Path, rate: u32, seconds: f64) {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(path, spec).unwrap();
        for i in 0..(f64::from(rate) * seconds) as usize {
            let t = i as f64 / f64::from(rate);
            let v = 0.4
                * (2.0 * std::f64::consts::PI * 200.0 * t).sin()
                * (2.0 * std::f64::consts::PI * 2.0 * t).sin().abs();
            w.write_sample((v * 32767.0) as i16).unwrap();
        }
        w.finalize().unwrap();
    }

    #[test]
    fn a_48k_file_gives_one_row_per_motion_frame_and_uses_a_tokens_file_when_present() {
        let dir = tempfile::tempdir().unwrap();
        let wav = dir.path().join("clip.wav");
        write_wav(&wav, 48000, 1.0);
        let config = FeatureConfig::default();
        let f = clip_features(&wav, &config, None).unwrap();
        assert_eq!((f.rows.len(), f.source_rate), (31, 48000));
        assert_eq!(f.token_origin, TokenOrigin::Absent);
        assert!(f.rows.iter().all(|r| r.token.is_none()));

        let tokens: Vec<i64> = (0..51).collect();
        npyz::to_file_1d(tokens_path(&wav), tokens).unwrap();
        let f = clip_features(&wav, &config, None).unwrap();
        assert_eq!(
            f.token_origin,
            TokenOrigin::File(dir.path().join("clip.tokens.npy"))
        );
        assert_eq!(f.rows[1].token, Some(2));

        npyz::to_file_1d(tokens_path(&wav), vec![1i64; 10]).unwrap();
        let e = clip_features(&wav, &config, None).unwrap_err();
        assert!(e.to_string().contains("clip.tokens.npy"), "{e}");
    }
}
