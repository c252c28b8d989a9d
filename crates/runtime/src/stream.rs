//! The streaming API (SPEC 6): push audio for A and B in chunks of any size, pull generated
//! frames of both.
//!
//! Each voice runs dyad-data's streaming resampler (any input rate to 16 kHz) and streaming
//! feature extractor, whose rows equal the offline pipeline's bit for bit. A window at frame
//! `t` runs as soon as both voices have feature rows up to `t + F` (or have finished: rows past
//! a voice's end are silence rows, so the shorter voice is padded with silence). Offline
//! generation is this stream fed whole files; with the same seed the frames are the same
//! whatever the chunk sizes (bit for bit on one thread).

use dyad_data::audio::extractor::{FeatureConfig, FeatureRow};
use dyad_data::audio::resample::{PIPELINE_RATE, StreamingResampler};
use dyad_data::audio::streaming::StreamingExtractor;
use dyad_data::audio::tokens::TokenSource;
use dyad_data::layout::SPEECH_DIM;

use crate::error::RuntimeError;
use crate::generator::Generator;

/// The speech row of silence for a feature config and token source: the middle row of one
/// second of zeros.
pub fn silence_row(
    features: &FeatureConfig,
    tokens: &TokenSource,
) -> Result<[f32; SPEECH_DIM], RuntimeError> {
    let mut ex = StreamingExtractor::new(PIPELINE_RATE, features, tokens.clone())?;
    ex.push(&vec![0.0; PIPELINE_RATE as usize])?;
    ex.finish();
    let rows: Vec<FeatureRow> = std::iter::from_fn(|| ex.pop()).collect();
    let mid = rows.get(rows.len() / 2).ok_or_else(|| {
        RuntimeError::Input("the feature extractor produced no rows for silence".into())
    })?;
    Ok(mid.speech_row())
}

/// Seconds of audio the extractor needs past a frame's centre before the frame is final,
/// measured on 3 s of audio pushed in 10 ms chunks (steady state, after the first second).
pub fn feature_delay_seconds(
    features: &FeatureConfig,
    tokens: &TokenSource,
) -> Result<f64, RuntimeError> {
    let mut ex = StreamingExtractor::new(PIPELINE_RATE, features, tokens.clone())?;
    let rate = f64::from(PIPELINE_RATE);
    let chunk = (PIPELINE_RATE / 100) as usize;
    let signal: Vec<f32> = (0..3 * PIPELINE_RATE as usize)
        .map(|i| (0.3 * (i as f64 * 0.05).sin()) as f32)
        .collect();
    let (mut worst, mut rows) = (0.0f64, 0usize);
    for block in signal.chunks(chunk) {
        ex.push(block)?;
        while ex.pop().is_some() {
            let centre = rows as f64 / f64::from(features.fps);
            if centre >= 1.0 {
                worst = worst.max(ex.samples_pushed() as f64 / rate - centre);
            }
            rows += 1;
        }
    }
    Ok(worst)
}

/// One person's audio path: resampler, extractor and the rows not yet used.
struct Voice {
    resampler: Option<StreamingResampler>,
    extractor: StreamingExtractor,
    /// Speech rows from frame `base` on, flattened.
    rows: Vec<f32>,
    base: usize,
    finished: bool,
}

impl Voice {
    fn end(&self) -> usize {
        self.base + self.rows.len() / SPEECH_DIM
    }

    fn collect(&mut self) {
        while let Some(row) = self.extractor.pop() {
            self.rows.extend_from_slice(&row.speech_row());
        }
    }

    fn push(&mut self, samples: &[f32]) -> Result<(), RuntimeError> {
        if self.finished {
            return Err(RuntimeError::Input(
                "audio pushed after the voice was finished".into(),
            ));
        }
        match &mut self.resampler {
            Some(r) => {
                let out = r.push(samples)?;
                self.extractor.push(&out)?;
            }
            None => self.extractor.push(samples)?,
        }
        self.collect();
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RuntimeError> {
        if self.finished {
            return Ok(());
        }
        if let Some(r) = &mut self.resampler {
            let out = r.finish()?;
            self.extractor.push(&out)?;
        }
        self.extractor.finish();
        self.collect();
        self.finished = true;
        Ok(())
    }

    /// Rows `t .. t + n` (silence past the end), flattened.
    fn window(&self, t: usize, n: usize, silence: &[f32; SPEECH_DIM]) -> Vec<f32> {
        (t..t + n)
            .flat_map(|k| {
                if k >= self.base && k < self.end() {
                    let i = (k - self.base) * SPEECH_DIM;
                    self.rows[i..i + SPEECH_DIM].to_vec()
                } else {
                    silence.to_vec()
                }
            })
            .collect()
    }

    fn drop_before(&mut self, t: usize) {
        if t > self.base {
            let n = (t - self.base).min(self.rows.len() / SPEECH_DIM);
            self.rows.drain(..n * SPEECH_DIM);
            self.base += n;
        }
    }
}

/// Frames played by one call of [`TwoPersonStream::pull`], world space, per person.
pub type Played = [Vec<Vec<f32>>; 2];

/// A live two-person generation from two audio streams.
pub struct TwoPersonStream {
    generator: Generator,
    voices: [Voice; 2],
    silence: [[f32; SPEECH_DIM]; 2],
    /// Speech rows consumed per person so far (for callers that keep the features).
    speech_log: [Vec<f32>; 2],
    keep_speech: bool,
}

impl TwoPersonStream {
    /// A stream over `generator` with audio at `sample_rates` (per person) and each person's
    /// token source (the model's codebook, precomputed tokens, or none).
    pub fn new(
        generator: Generator,
        features: &FeatureConfig,
        sample_rates: [u32; 2],
        tokens: [TokenSource; 2],
    ) -> Result<Self, RuntimeError> {
        let silence = [
            silence_row(features, &tokens[0])?,
            silence_row(features, &tokens[1])?,
        ];
        let mut voices = Vec::with_capacity(2);
        for (rate, tokens) in sample_rates.into_iter().zip(tokens) {
            let resampler = if rate == PIPELINE_RATE {
                None
            } else {
                Some(StreamingResampler::new(rate, PIPELINE_RATE)?)
            };
            voices.push(Voice {
                resampler,
                extractor: StreamingExtractor::new(PIPELINE_RATE, features, tokens)?,
                rows: Vec::new(),
                base: 0,
                finished: false,
            });
        }
        let [a, b]: [Voice; 2] = voices.try_into().ok().expect("two voices");
        Ok(TwoPersonStream {
            generator,
            voices: [a, b],
            silence,
            speech_log: [Vec::new(), Vec::new()],
            keep_speech: false,
        })
    }

    /// Keep every speech row the windows consumed (for previews and `motion.npz`).
    pub fn keep_speech(mut self, keep: bool) -> Self {
        self.keep_speech = keep;
        self
    }

    /// Appends mono samples of person `person` (0 = A, 1 = B) at its declared rate.
    pub fn push(&mut self, person: usize, samples: &[f32]) -> Result<(), RuntimeError> {
        self.voices[person].push(samples)
    }

    /// Declares the end of person `person`'s audio.
    pub fn finish(&mut self, person: usize) -> Result<(), RuntimeError> {
        self.voices[person].finish()
    }

    /// Frames of audio both voices cover (the longer one when both finished).
    pub fn total_frames(&self) -> Option<usize> {
        self.voices
            .iter()
            .all(|v| v.finished)
            .then(|| self.voices.iter().map(Voice::end).max().unwrap_or(0))
    }

    /// Runs every window whose speech has arrived and returns the frames they played.
    pub fn pull(&mut self) -> Result<Played, RuntimeError> {
        let mut out: Played = [Vec::new(), Vec::new()];
        while let Some(played) = self.pull_window()? {
            for (o, p) in out.iter_mut().zip(played) {
                o.extend(p);
            }
        }
        Ok(out)
    }

    /// Runs the next window if its speech has arrived; `None` when it has not (or the audio
    /// is done).
    pub fn pull_window(&mut self) -> Result<Option<Played>, RuntimeError> {
        let f = self.generator.future_frames();
        let play = self.generator.config().play;
        let t = self.generator.played();
        let total = self.total_frames();
        if total.is_some_and(|n| t >= n) {
            return Ok(None);
        }
        if !self.voices.iter().all(|v| v.finished || v.end() >= t + f) {
            return Ok(None);
        }
        let frames = total.map_or(play, |n| play.min(n - t));
        let speech = [
            self.voices[0].window(t, f, &self.silence[0]),
            self.voices[1].window(t, f, &self.silence[1]),
        ];
        let played = self.generator.step([&speech[0], &speech[1]], frames)?;
        for (i, voice) in self.voices.iter_mut().enumerate() {
            if self.keep_speech {
                self.speech_log[i].extend_from_slice(&speech[i][..frames * SPEECH_DIM]);
            }
            voice.drop_before(t + frames);
        }
        Ok(Some(played))
    }

    /// The generator (timings, frames played).
    pub fn generator(&self) -> &Generator {
        &self.generator
    }

    /// The speech rows consumed per person (when [`TwoPersonStream::keep_speech`] is on),
    /// flattened `[frames * 29]`.
    pub fn speech(&self) -> &[Vec<f32>; 2] {
        &self.speech_log
    }
}
