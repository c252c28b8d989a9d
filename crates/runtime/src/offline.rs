//! Two WAV files in, two generated motions out: the stream fed whole clips (so offline equals
//! streaming), with progress, padding of the shorter voice and the latency report.

use std::path::Path;

use dyad_data::audio::resample::PIPELINE_RATE;
use dyad_data::audio::tokens::{TokenSource, read_tokens, tokens_path};
use dyad_data::audio::wav::{Pcm, read_wav};

use crate::error::RuntimeError;
use crate::latency::LatencyReport;
use crate::session::{GenerationOptions, Runtime};
use crate::stream::feature_delay_seconds;

/// One person's audio for generation.
#[derive(Debug, Clone, PartialEq)]
pub struct Voice {
    pub pcm: Pcm,
    /// Precomputed 50 Hz tokens (a `.tokens.npy` next to the WAV), else the model's tokenizer.
    pub tokens: Option<Vec<u32>>,
    /// Where it came from (for messages).
    pub name: String,
}

impl Voice {
    /// Reads a WAV file (any rate, stereo mixed down; silence accepted) and its
    /// `.tokens.npy` when present.
    pub fn read(path: &Path) -> Result<Voice, RuntimeError> {
        if !path.is_file() {
            return Err(RuntimeError::File {
                path: path.to_path_buf(),
                reason: "no such file".into(),
            });
        }
        let pcm = read_wav(path)?;
        let npy = tokens_path(path);
        let tokens = npy.is_file().then(|| read_tokens(&npy)).transpose()?;
        Ok(Voice {
            pcm,
            tokens,
            name: path.display().to_string(),
        })
    }

    /// Whether the audio is silent (peak at or below -100 dBFS, as the WAV reader defines it).
    pub fn is_silent(&self) -> bool {
        let peak = dyad_data::audio::wav::SILENCE_PEAK;
        self.pcm.samples.iter().all(|s| s.abs() <= peak)
    }
}

/// What [`generate`] made.
#[derive(Debug, Clone)]
pub struct Generated {
    /// Both persons' frames, world space, `[frames][395]`.
    pub frames: [Vec<Vec<f32>>; 2],
    /// Both persons' speech rows the model read, `[frames * 29]`.
    pub speech: [Vec<f32>; 2],
    /// Both persons' audio at 16 kHz, the shorter padded with silence to the common length.
    pub audio: [Vec<f32>; 2],
    pub latency: LatencyReport,
    pub timings: Vec<crate::latency::StepTiming>,
    /// Things the user should know (padding, silence, resampling).
    pub notes: Vec<String>,
}

/// Generates both persons over the whole of both voices. `progress(done, total)` is called
/// after every window with frames.
pub fn generate(
    runtime: &Runtime,
    voices: [&Voice; 2],
    options: &GenerationOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Generated, RuntimeError> {
    let fps = runtime.models.manifest.fps;
    let mut notes = Vec::new();
    let tokens: [TokenSource; 2] = std::array::from_fn(|i| match &voices[i].tokens {
        Some(t) => TokenSource::Precomputed(t.clone()),
        None => runtime.tokens(),
    });
    let rates = [voices[0].pcm.sample_rate, voices[1].pcm.sample_rate];
    for (i, v) in voices.iter().enumerate() {
        if v.pcm.sample_rate != PIPELINE_RATE {
            notes.push(format!(
                "{}: resampled from {} Hz to {PIPELINE_RATE} Hz",
                v.name, v.pcm.sample_rate
            ));
        }
        if v.is_silent() {
            notes.push(format!(
                "{}: the audio is silent; person {} only listens",
                v.name,
                ["A", "B"][i]
            ));
        }
    }
    let durations = [voices[0].pcm.duration_s(), voices[1].pcm.duration_s()];
    if (durations[0] - durations[1]).abs() > 0.5 / fps {
        let short = usize::from(durations[1] < durations[0]);
        notes.push(format!(
            "{} is {:.2} s shorter than {}: padded with silence to {:.2} s",
            voices[short].name,
            (durations[0] - durations[1]).abs(),
            voices[1 - short].name,
            durations[0].max(durations[1])
        ));
    }
    let delay = feature_delay_seconds(&runtime.models.manifest.features, &tokens[0])?;
    let mut stream = runtime.stream(options, rates, tokens)?.keep_speech(true);
    for (i, v) in voices.iter().enumerate() {
        stream.push(i, &v.pcm.samples)?;
        stream.finish(i)?;
    }
    let total = stream.total_frames().unwrap_or(0);
    if total == 0 {
        return Err(RuntimeError::Input(
            "the audio is shorter than one motion frame".into(),
        ));
    }
    let mut frames: [Vec<Vec<f32>>; 2] = [Vec::new(), Vec::new()];
    while let Some(played) = stream.pull_window()? {
        for (f, p) in frames.iter_mut().zip(played) {
            f.extend(p);
        }
        progress(frames[0].len(), total);
    }
    let audio: [Vec<f32>; 2] = std::array::from_fn(|i| {
        let pcm = &voices[i].pcm;
        let mut s = if pcm.sample_rate == PIPELINE_RATE {
            pcm.samples.clone()
        } else {
            dyad_data::audio::resample::resample(&pcm.samples, pcm.sample_rate, PIPELINE_RATE)
                .unwrap_or_default()
        };
        let want = (total as f64 / fps * f64::from(PIPELINE_RATE)).round() as usize;
        s.resize(want.max(s.len()), 0.0);
        s
    });
    let timings = stream.generator().timings().to_vec();
    let latency = LatencyReport::new(
        &timings,
        stream.generator().future_frames() as f64 / fps,
        delay,
        &runtime.backend,
    );
    Ok(Generated {
        speech: stream.speech().clone(),
        frames,
        audio,
        latency,
        timings,
        notes,
    })
}
