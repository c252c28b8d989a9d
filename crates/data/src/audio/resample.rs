//! Sample-rate conversion of whole clips to the pipeline rate (16 kHz, SPEC 2).
//!
//! Mono samples at any rate in, mono samples at the target rate out, with rubato's synchronous
//! FFT resampler (`rubato::Fft`): a windowed-sinc anti-aliasing filter (Blackman-Harris²)
//! applied by FFT overlap-add, the quality option rubato recommends for fixed-ratio offline
//! work. `process_all` trims the resampler's delay, so output sample `i` is at time
//! `i / to` like input sample `i * from / to`; the output has `ceil(len * to / from)`
//! samples. Computation is in f64.
//!
//! [`StreamingResampler`] does the same for a live stream (e.g. a 48 kHz microphone feeding
//! the 16 kHz [`super::streaming::StreamingExtractor`]): chunks of any size in, resampled
//! samples out as soon as rubato has a full input chunk. It makes exactly the calls that
//! `process_all` makes, so its concatenated output equals [`resample`]'s bit for bit.

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Indexing, Resampler};

use super::error::AudioError;

/// The rate of the dataset and runtime pipelines (SPEC 2).
pub const PIPELINE_RATE: u32 = 16_000;

/// Input chunk size handed to rubato (a throughput knob; it does not change the result's
/// quality).
const CHUNK: usize = 1024;

/// Resamples `samples` from `from` Hz to `to` Hz; a copy when the rates are equal.
pub fn resample(samples: &[f32], from: u32, to: u32) -> Result<Vec<f32>, AudioError> {
    let fail = |reason: String| AudioError::Resample { from, to, reason };
    if from == 0 || to == 0 {
        return Err(fail("sample rates must be positive".into()));
    }
    if from == to || samples.is_empty() {
        return Ok(samples.to_vec());
    }
    let input: Vec<f64> = samples.iter().map(|&s| f64::from(s)).collect();
    let mut resampler = Fft::<f64>::new(from as usize, to as usize, CHUNK, 1, FixedSync::Input)
        .map_err(|e| fail(e.to_string()))?;
    let adapter = InterleavedSlice::new(&input, 1, input.len()).map_err(|e| fail(e.to_string()))?;
    let out = resampler
        .process_all(&adapter, input.len(), None)
        .map_err(|e| fail(e.to_string()))?;
    Ok(out.take_data().into_iter().map(|s| s as f32).collect())
}

/// Incremental [`resample`]: push chunks, get output; `finish` flushes the tail.
pub struct StreamingResampler {
    inner: Option<Fft<f64>>,
    from: u32,
    to: u32,
    pending: Vec<f64>,
    out: Vec<f64>,
    to_trim: usize,
    pushed: usize,
    emitted: usize,
    finished: bool,
}

impl std::fmt::Debug for StreamingResampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamingResampler")
            .field("from", &self.from)
            .field("to", &self.to)
            .finish()
    }
}

impl StreamingResampler {
    /// A resampler from `from` Hz to `to` Hz (a pass-through when they are equal).
    pub fn new(from: u32, to: u32) -> Result<Self, AudioError> {
        let fail = |reason: String| AudioError::Resample { from, to, reason };
        if from == 0 || to == 0 {
            return Err(fail("sample rates must be positive".into()));
        }
        let inner = if from == to {
            None
        } else {
            Some(
                Fft::<f64>::new(from as usize, to as usize, CHUNK, 1, FixedSync::Input)
                    .map_err(|e| fail(e.to_string()))?,
            )
        };
        let (out_len, to_trim) = inner
            .as_ref()
            .map_or((0, 0), |r| (r.output_frames_max(), r.output_delay()));
        Ok(Self {
            inner,
            from,
            to,
            pending: Vec::new(),
            out: vec![0.0; out_len],
            to_trim,
            pushed: 0,
            emitted: 0,
            finished: false,
        })
    }

    /// Appends input samples and returns the output samples that became ready.
    pub fn push(&mut self, chunk: &[f32]) -> Result<Vec<f32>, AudioError> {
        if self.finished {
            return Err(AudioError::StreamFinished);
        }
        self.pushed += chunk.len();
        let Some(r) = self.inner.as_ref() else {
            self.emitted += chunk.len();
            return Ok(chunk.to_vec());
        };
        let need = r.input_frames_next();
        self.pending.extend(chunk.iter().map(|&s| f64::from(s)));
        let mut ready = Vec::new();
        while self.pending.len() >= need {
            self.step(None, &mut ready)?;
        }
        Ok(ready)
    }

    /// Ends the stream: resamples what is left and returns the last samples. After this the
    /// total output length is `ceil(pushed * to / from)`, as [`resample`] gives.
    pub fn finish(&mut self) -> Result<Vec<f32>, AudioError> {
        if self.finished {
            return Err(AudioError::StreamFinished);
        }
        self.finished = true;
        let mut ready = Vec::new();
        let Some(r) = self.inner.as_ref() else {
            return Ok(ready);
        };
        let expected = (r.resample_ratio() * self.pushed as f64).ceil() as usize;
        if !self.pending.is_empty() {
            let partial = self.pending.len();
            self.step(Some(partial), &mut ready)?;
        }
        while self.emitted < expected {
            self.step(Some(0), &mut ready)?;
        }
        let surplus = self.emitted - expected;
        ready.truncate(ready.len() - surplus);
        self.emitted = expected;
        Ok(ready)
    }

    /// One rubato call on the front of `pending` (`partial`: how many pending frames are real).
    fn step(&mut self, partial: Option<usize>, ready: &mut Vec<f32>) -> Result<(), AudioError> {
        let (from, to) = (self.from, self.to);
        let fail = |reason: String| AudioError::Resample { from, to, reason };
        let r = self
            .inner
            .as_mut()
            .expect("step is only called when resampling");
        let need = r.input_frames_next();
        let mut input = std::mem::take(&mut self.pending);
        let real = partial.unwrap_or(need).min(input.len());
        let rest = input.split_off(real);
        input.resize(need, 0.0);
        let adapter_in = InterleavedSlice::new(&input, 1, need).map_err(|e| fail(e.to_string()))?;
        let frames_out = self.out.len();
        let mut adapter_out = InterleavedSlice::new_mut(&mut self.out, 1, frames_out)
            .map_err(|e| fail(e.to_string()))?;
        let indexing = partial.map(|p| Indexing::new().partial_len(p));
        let (_, produced) = r
            .process_into_buffer(&adapter_in, &mut adapter_out, indexing.as_ref())
            .map_err(|e| fail(e.to_string()))?;
        self.pending = rest;
        let skip = self.to_trim.min(produced);
        self.to_trim -= skip;
        ready.extend(self.out[skip..produced].iter().map(|&s| s as f32));
        self.emitted += produced - skip;
        Ok(())
    }
}

/// Resamples to [`PIPELINE_RATE`].
pub fn to_pipeline_rate(samples: &[f32], from: u32) -> Result<Vec<f32>, AudioError> {
    resample(samples, from, PIPELINE_RATE)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tone(freq: f64, rate: u32, seconds: f64) -> Vec<f32> {
        let n = (f64::from(rate) * seconds) as usize;
        (0..n)
            .map(|i| {
                (0.5 * (2.0 * std::f64::consts::PI * freq * i as f64 / f64::from(rate)).sin())
                    as f32
            })
            .collect()
    }

    /// RMS over the middle half (away from the clip edges).
    fn middle_rms(x: &[f32]) -> f64 {
        let mid = &x[x.len() / 4..3 * x.len() / 4];
        (mid.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / mid.len() as f64).sqrt()
    }

    /// Amplitude of the `freq` component over the middle half (quadrature correlation).
    fn amplitude_at(x: &[f32], rate: u32, freq: f64) -> f64 {
        let mid = &x[x.len() / 4..3 * x.len() / 4];
        let w = 2.0 * std::f64::consts::PI * freq / f64::from(rate);
        let (mut s, mut c) = (0.0, 0.0);
        for (i, &v) in mid.iter().enumerate() {
            s += f64::from(v) * (w * i as f64).sin();
            c += f64::from(v) * (w * i as f64).cos();
        }
        2.0 * (s * s + c * c).sqrt() / mid.len() as f64
    }

    #[test]
    fn a_1khz_tone_survives_48k_to_16k_within_a_tenth_of_a_db() {
        let x = tone(1000.0, 48000, 1.0);
        let y = resample(&x, 48000, 16000).unwrap();
        assert_eq!(y.len(), 16000);
        let change_db = 20.0 * (middle_rms(&y) / middle_rms(&x)).log10();
        assert!(
            change_db.abs() < 0.1,
            "1 kHz level changed by {change_db} dB"
        );
        // still at 1 kHz: the correlation at 1 kHz carries the whole amplitude, 990 Hz none of it
        assert!((amplitude_at(&y, 16000, 1000.0) - 0.5).abs() < 0.01);
        assert!(amplitude_at(&y, 16000, 990.0) < 0.01);
        // and aligned in time: the first samples of the output follow the input at t = i / 16k
        for i in 4000..4010 {
            assert!(
                (y[i] - x[3 * i]).abs() < 1e-3,
                "sample {i}: {} vs {}",
                y[i],
                x[3 * i]
            );
        }
    }

    #[test]
    fn a_10khz_tone_is_suppressed_by_more_than_60_db() {
        let x = tone(10_000.0, 48000, 1.0);
        let y = resample(&x, 48000, 16000).unwrap();
        let suppression_db = 20.0 * (middle_rms(&x) / middle_rms(&y).max(1e-30)).log10();
        assert!(
            suppression_db > 60.0,
            "10 kHz suppressed by only {suppression_db} dB"
        );
    }

    #[test]
    fn streaming_resampling_equals_whole_clip_resampling() {
        let x: Vec<f32> = (0..30_011)
            .map(|i| ((i as f32 * 0.013).sin() + 0.3 * (i as f32 * 0.41).cos()) * 0.4)
            .collect();
        for (from, chunks) in [
            (48000, [1usize, 700, 5000]),
            (44100, [333, 1024, 9000]),
            (16000, [5, 50, 500]),
        ] {
            let whole = resample(&x, from, 16000).unwrap();
            for chunk in chunks {
                let mut s = StreamingResampler::new(from, 16000).unwrap();
                let mut out = Vec::new();
                for c in x.chunks(chunk) {
                    out.extend(s.push(c).unwrap());
                }
                out.extend(s.finish().unwrap());
                assert_eq!(out, whole, "{from} Hz in chunks of {chunk}");
                assert!(s.push(&[0.0]).is_err());
            }
        }
    }

    #[test]
    fn odd_rates_and_identity() {
        let x = tone(440.0, 44100, 0.5);
        let y = resample(&x, 44100, 16000).unwrap();
        assert_eq!(y.len(), 8000);
        assert_eq!(resample(&x, 16000, 16000).unwrap(), x);
        assert!(resample(&x, 0, 16000).is_err());
    }
}
