//! WAV loading: a path in, mono `f32` samples in [-1, 1] and the file's sample rate out.
//!
//! Accepted layouts: 8/16/24/32-bit integer PCM and 32-bit IEEE float, any number of channels
//! (stereo and more are averaged to mono, SPEC 2), any sample rate. Integer samples are scaled
//! by `2^(bits-1)` (8-bit WAV is unsigned on disk; hound recentres it). Empty, silent,
//! NaN/inf-bearing and unreadable files are typed [`AudioError`]s naming the file.

use std::path::Path;

use super::error::AudioError;

/// A peak amplitude at or below this (about -100 dBFS) counts as a silent file.
pub const SILENCE_PEAK: f32 = 1e-5;

/// Mono PCM at its original rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Pcm {
    /// Samples in [-1, 1] (float files may exceed it; they are kept as they are).
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
}

impl Pcm {
    /// Duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / f64::from(self.sample_rate)
    }
}

/// Reads a WAV file, averages channels to mono and validates the samples (empty, non-finite
/// and silent files are refused: a dataset clip must carry speech).
pub fn load_wav(path: &Path) -> Result<Pcm, AudioError> {
    let pcm = read_wav(path)?;
    validate_samples(path, &pcm.samples)?;
    Ok(pcm)
}

/// Reads a WAV file and averages channels to mono; refuses empty and non-finite audio but
/// accepts silence (a person who never speaks is valid input for generation).
pub fn read_wav(path: &Path) -> Result<Pcm, AudioError> {
    let unreadable = |e: String| AudioError::Unreadable {
        path: path.to_path_buf(),
        reason: e,
    };
    let len = std::fs::metadata(path)
        .map_err(|e| unreadable(e.to_string()))?
        .len();
    let reader = hound::WavReader::open(path).map_err(|e| unreadable(e.to_string()))?;
    decode(reader, len, path)
}

/// [`load_wav`] of a file's bytes (`path` only names it in errors).
pub fn decode_wav(bytes: &[u8], path: &Path) -> Result<Pcm, AudioError> {
    let reader =
        hound::WavReader::new(std::io::Cursor::new(bytes)).map_err(|e| AudioError::Unreadable {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    let pcm = decode(reader, bytes.len() as u64, path)?;
    validate_samples(path, &pcm.samples)?;
    Ok(pcm)
}

/// Samples are reserved up front for at most what the file's bytes can hold: a header's sample
/// count is a claim (a hostile or truncated file may claim billions), the data is what counts.
fn collect_samples<T, E>(
    samples: impl Iterator<Item = Result<T, E>>,
    claimed: usize,
) -> Result<Vec<T>, E> {
    let mut out = Vec::with_capacity(claimed);
    for s in samples {
        out.push(s?);
    }
    Ok(out)
}

fn decode<R: std::io::Read>(
    reader: hound::WavReader<R>,
    file_len: u64,
    path: &Path,
) -> Result<Pcm, AudioError> {
    let unreadable = |e: hound::Error| AudioError::Unreadable {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let spec = reader.spec();
    let bytes_per_sample = u64::from(spec.bits_per_sample.div_ceil(8).max(1));
    let claimed = (u64::from(reader.len())).min(file_len / bytes_per_sample) as usize;
    let unsupported = |format: String| AudioError::UnsupportedFormat {
        path: path.to_path_buf(),
        format,
    };
    if spec.channels == 0 {
        return Err(unsupported("0 channels".into()));
    }
    if spec.sample_rate == 0 {
        return Err(unsupported("sample rate 0 Hz".into()));
    }
    let interleaved: Vec<f32> = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, bits @ (8 | 16 | 24 | 32)) => {
            let scale = 1.0 / f64::from(1u32 << (bits - 1));
            collect_samples(
                reader
                    .into_samples::<i32>()
                    .map(|s| s.map(|v| (f64::from(v) * scale) as f32)),
                claimed,
            )
            .map_err(unreadable)?
        }
        (hound::SampleFormat::Float, 32) => {
            collect_samples(reader.into_samples::<f32>(), claimed).map_err(unreadable)?
        }
        (format, bits) => return Err(unsupported(format!("{format:?} with {bits} bits"))),
    };
    let samples = downmix(&interleaved, usize::from(spec.channels));
    match validate_samples(path, &samples) {
        Ok(()) | Err(AudioError::Silent { .. }) => {}
        Err(e) => return Err(e),
    }
    Ok(Pcm {
        samples,
        sample_rate: spec.sample_rate,
    })
}

/// Mean over channels of interleaved samples (a trailing partial frame is dropped).
pub fn downmix(interleaved: &[f32], channels: usize) -> Vec<f32> {
    if channels == 1 {
        return interleaved.to_vec();
    }
    interleaved
        .chunks_exact(channels)
        .map(|frame| (frame.iter().map(|&s| f64::from(s)).sum::<f64>() / channels as f64) as f32)
        .collect()
}

/// Rejects empty, non-finite and silent sample vectors; `path` names the source in errors.
pub fn validate_samples(path: &Path, samples: &[f32]) -> Result<(), AudioError> {
    if samples.is_empty() {
        return Err(AudioError::Empty {
            path: path.to_path_buf(),
        });
    }
    if let Some((index, &value)) = samples.iter().enumerate().find(|(_, s)| !s.is_finite()) {
        return Err(AudioError::NonFinite {
            path: path.to_path_buf(),
            index,
            value,
        });
    }
    let peak = samples.iter().fold(0.0f32, |m, s| m.max(s.abs()));
    if peak <= SILENCE_PEAK {
        return Err(AudioError::Silent {
            path: path.to_path_buf(),
            peak,
            threshold: SILENCE_PEAK,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(path: &Path, spec: hound::WavSpec, frames: &[Vec<f64>]) {
        let mut w = hound::WavWriter::create(path, spec).unwrap();
        for frame in frames {
            for &v in frame {
                match spec.sample_format {
                    hound::SampleFormat::Float => w.write_sample(v as f32).unwrap(),
                    hound::SampleFormat::Int => {
                        let max = f64::from(1u32 << (spec.bits_per_sample - 1)) - 1.0;
                        let q = (v * max).round() as i32;
                        if spec.bits_per_sample == 8 {
                            w.write_sample(q as i8).unwrap();
                        } else {
                            w.write_sample(q).unwrap();
                        }
                    }
                }
            }
        }
        w.finalize().unwrap();
    }

    fn spec(channels: u16, bits: u16, format: hound::SampleFormat) -> hound::WavSpec {
        hound::WavSpec {
            channels,
            sample_rate: 22050,
            bits_per_sample: bits,
            sample_format: format,
        }
    }

    #[test]
    fn every_supported_layout_decodes_to_the_same_mono_signal() {
        let dir = tempfile::tempdir().unwrap();
        let left: Vec<f64> = (0..500).map(|i| 0.5 * (i as f64 * 0.05).sin()).collect();
        let right: Vec<f64> = (0..500).map(|i| 0.25 * (i as f64 * 0.11).cos()).collect();
        let expected: Vec<f64> = left
            .iter()
            .zip(&right)
            .map(|(l, r)| (l + r) / 2.0)
            .collect();
        let cases = [
            (8, hound::SampleFormat::Int, 2.0 / 128.0),
            (16, hound::SampleFormat::Int, 1e-4),
            (24, hound::SampleFormat::Int, 1e-6),
            (32, hound::SampleFormat::Int, 1e-6),
            (32, hound::SampleFormat::Float, 1e-6),
        ];
        for (bits, format, tol) in cases {
            let path = dir.path().join(format!("s{bits}{format:?}.wav"));
            let frames: Vec<Vec<f64>> =
                left.iter().zip(&right).map(|(&l, &r)| vec![l, r]).collect();
            write(&path, spec(2, bits, format), &frames);
            let pcm = load_wav(&path).unwrap();
            assert_eq!(pcm.sample_rate, 22050);
            assert_eq!(pcm.samples.len(), 500);
            for (got, want) in pcm.samples.iter().zip(&expected) {
                assert!(
                    (f64::from(*got) - want).abs() < tol,
                    "{bits} {format:?}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn bad_files_get_errors_that_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let empty = dir.path().join("empty.wav");
        write(&empty, spec(1, 16, hound::SampleFormat::Int), &[]);
        let e = load_wav(&empty).unwrap_err();
        assert!(
            matches!(e, AudioError::Empty { .. }) && e.to_string().contains("empty.wav"),
            "{e}"
        );

        let silent = dir.path().join("silent.wav");
        write(
            &silent,
            spec(1, 16, hound::SampleFormat::Int),
            &vec![vec![0.0]; 100],
        );
        assert!(matches!(
            load_wav(&silent).unwrap_err(),
            AudioError::Silent { .. }
        ));

        let nan = dir.path().join("nan.wav");
        let mut frames = vec![vec![0.1]; 10];
        frames[7] = vec![f64::NAN];
        write(&nan, spec(1, 32, hound::SampleFormat::Float), &frames);
        match load_wav(&nan).unwrap_err() {
            AudioError::NonFinite { index, .. } => assert_eq!(index, 7),
            e => panic!("expected NonFinite, got {e}"),
        }

        let junk = dir.path().join("junk.wav");
        std::fs::write(&junk, b"this is not a riff file").unwrap();
        let e = load_wav(&junk).unwrap_err();
        assert!(matches!(e, AudioError::Unreadable { .. }) && e.to_string().contains("junk.wav"));

        let missing = dir.path().join("missing.wav");
        assert!(matches!(
            load_wav(&missing).unwrap_err(),
            AudioError::Unreadable { .. }
        ));
    }
}
