//! The frame-aligned pipeline, streaming form: PCM chunks of any size in, [`FeatureRow`]s out
//! as soon as everything they depend on has arrived. The rows equal [`extract`]'s bit for bit
//! (same kernels, same operation order; tested with random chunk sizes).
//!
//! Row `n` is ready once samples up to `centre(n + D) + n_fft / 2` have been pushed, with
//! `D = L + R`: `L` the peak picker's look-ahead (`post_avg - 1`, 2 frames at 16 kHz / 30 fps)
//! and `R` the Gaussian radius (8 frames). With the built-in tokenizer, the token of row `n`
//! also waits for 50 Hz MFCC frame `round(n * 50 / fps) + 8` (two 4-frame delta windows) plus
//! 256 samples. [`StreamingExtractor::finish`] declares the end of the clip: the remaining
//! rows are computed with the clip-end rules (zero padding, reflection, clamping), exactly as
//! offline. Memory stays bounded: only the samples and per-frame values still to be read are
//! kept.
//!
//! [`extract`]: super::extractor::extract

use std::collections::VecDeque;
use std::path::PathBuf;

use super::codebook::Codebook;
use super::error::AudioError;
use super::extractor::{Analyzer, FeatureConfig, FeatureRow, FrameStats, scaled_rhythm, token_for};
use super::mfcc::{DELTA_RADIUS, MfccAnalyzer, N_MFCC, delta_at, stack};
use super::peaks::{PeakPicker, normaliser};
use super::tokens::{TokenSource, token_index};

/// Values indexed by absolute frame number, of which only a recent window is kept.
#[derive(Debug, Clone)]
struct Track<T> {
    base: usize,
    items: VecDeque<T>,
}

impl<T> Track<T> {
    fn new() -> Self {
        Self {
            base: 0,
            items: VecDeque::new(),
        }
    }
    fn end(&self) -> usize {
        self.base + self.items.len()
    }
    fn push(&mut self, v: T) {
        self.items.push_back(v);
    }
    fn get(&self, i: usize) -> &T {
        &self.items[i - self.base]
    }
    fn last(&self) -> Option<&T> {
        self.items.back()
    }
    fn drop_before(&mut self, i: usize) {
        while self.base < i && !self.items.is_empty() {
            self.items.pop_front();
            self.base += 1;
        }
    }
}

/// The built-in tokenizer's incremental state.
#[derive(Debug)]
struct TokenStream {
    book: Codebook,
    mfcc: MfccAnalyzer,
    c: Track<[f64; N_MFCC]>,
    d: Track<[f64; N_MFCC]>,
    tokens: Track<u32>,
}

#[derive(Debug)]
enum Tokens {
    None,
    Precomputed(Vec<u32>),
    Built(Box<TokenStream>),
}

/// Incremental feature extraction for one audio stream (e.g. one microphone at 16 kHz).
#[derive(Debug)]
pub struct StreamingExtractor {
    a: Analyzer,
    fps: u32,
    tokens: Tokens,
    buf: Vec<f32>,
    offset: usize,
    total: usize,
    finished: bool,
    stats: Track<FrameStats>,
    env: Track<f64>,
    prefix_max: Track<f64>,
    running_power: f64,
    picker: PeakPicker,
    onsets: Track<bool>,
    impulses: Track<f64>,
    rhythm: Track<f32>,
    running_smooth: f64,
    rows_done: usize,
    ready: VecDeque<FeatureRow>,
}

impl StreamingExtractor {
    /// An extractor for audio at `sample_rate` Hz.
    pub fn new(
        sample_rate: u32,
        config: &FeatureConfig,
        tokens: TokenSource,
    ) -> Result<Self, AudioError> {
        let a = Analyzer::new(sample_rate, config)?;
        let tokens = match tokens {
            TokenSource::None => Tokens::None,
            TokenSource::Precomputed(t) => Tokens::Precomputed(t),
            TokenSource::Codebook(book) => Tokens::Built(Box::new(TokenStream {
                book: *book,
                mfcc: MfccAnalyzer::new(sample_rate)?,
                c: Track::new(),
                d: Track::new(),
                tokens: Track::new(),
            })),
        };
        Ok(Self {
            picker: PeakPicker::new(a.peaks),
            a,
            fps: config.fps,
            tokens,
            buf: Vec::new(),
            offset: 0,
            total: 0,
            finished: false,
            stats: Track::new(),
            env: Track::new(),
            prefix_max: Track::new(),
            running_power: 0.0,
            onsets: Track::new(),
            impulses: Track::new(),
            rhythm: Track::new(),
            running_smooth: 0.0,
            rows_done: 0,
            ready: VecDeque::new(),
        })
    }

    /// Appends samples (any count, including zero) and computes every row that became ready.
    pub fn push(&mut self, chunk: &[f32]) -> Result<(), AudioError> {
        if self.finished {
            return Err(AudioError::StreamFinished);
        }
        if let Some((i, &value)) = chunk.iter().enumerate().find(|(_, s)| !s.is_finite()) {
            return Err(AudioError::NonFinite {
                path: PathBuf::from("<audio stream>"),
                index: self.total + i,
                value,
            });
        }
        self.buf.extend_from_slice(chunk);
        self.total += chunk.len();
        self.advance();
        Ok(())
    }

    /// Declares the end of the clip and computes the remaining rows.
    pub fn finish(&mut self) {
        self.finished = true;
        self.advance();
    }

    /// The next finished row, in frame order.
    pub fn pop(&mut self) -> Option<FeatureRow> {
        self.ready.pop_front()
    }

    /// Rows computed so far (popped or not).
    pub fn rows_done(&self) -> usize {
        self.rows_done
    }

    /// Samples pushed so far.
    pub fn samples_pushed(&self) -> usize {
        self.total
    }

    fn advance(&mut self) {
        let half = self.a.n_fft / 2;
        let n_final = self
            .finished
            .then(|| self.a.framing.frame_count(self.total));
        // STFT-rate measurements and the onset envelope.
        loop {
            let k = self.stats.end();
            let ready = match n_final {
                Some(n) => k < n,
                None => self.a.framing.centre(k) + half <= self.total,
            };
            if !ready {
                break;
            }
            let s = self.a.frame(&self.buf, self.offset, k);
            self.running_power = self.running_power.max(s.max_power);
            self.stats.push(s);
            let stats = &self.stats;
            let e = self
                .a
                .onset_strength(k, |j| &stats.get(j).onset_db, self.running_power);
            let m = self.prefix_max.last().copied().unwrap_or(0.0).max(e);
            self.env.push(e);
            self.prefix_max.push(m);
        }
        let frames = self.stats.end();
        let all_frames = n_final == Some(frames);
        // Onset decisions.
        let look_ahead = self.a.peaks.look_ahead();
        loop {
            let n = self.onsets.end();
            if n >= frames {
                break;
            }
            let e = if n + look_ahead < frames {
                n + look_ahead
            } else if all_frames {
                frames - 1
            } else {
                break;
            };
            let scale = normaliser(*self.prefix_max.get(e));
            let env = &self.env;
            let onset = self.picker.decide(n, frames, |j| env.get(j) / scale);
            self.onsets.push(onset);
            self.impulses
                .push(if onset { self.stats.get(n).rms } else { 0.0 });
        }
        // Rhythm.
        let decided = self.onsets.end();
        let all_decided = all_frames && decided == frames;
        let radius = self.a.kernel.radius();
        loop {
            let n = self.rhythm.end();
            if n >= decided || (!all_decided && n + radius >= decided) {
                break;
            }
            let impulses = &self.impulses;
            let s = self.a.kernel.at(n, decided, |j| *impulses.get(j));
            self.running_smooth = self.running_smooth.max(s);
            self.rhythm.push(scaled_rhythm(s, self.running_smooth));
        }
        self.advance_tokens();
        self.emit_rows();
        self.trim();
    }

    fn advance_tokens(&mut self) {
        let Tokens::Built(t) = &mut self.tokens else {
            return;
        };
        let half = t.mfcc.half_window();
        let j_final = self
            .finished
            .then(|| t.mfcc.framing().frame_count(self.total));
        loop {
            let j = t.c.end();
            let ready = match j_final {
                Some(n) => j < n,
                None => t.mfcc.framing().centre(j) + half <= self.total,
            };
            if !ready {
                break;
            }
            let c = t.mfcc.frame(&self.buf, self.offset, j);
            t.c.push(c);
        }
        let all_c = j_final == Some(t.c.end());
        loop {
            let i = t.d.end();
            let len = t.c.end();
            if i >= len || (!all_c && i + DELTA_RADIUS >= len) {
                break;
            }
            let c = &t.c;
            let d = delta_at(i, len, |j| *c.get(j));
            t.d.push(d);
        }
        let all_d = all_c && t.d.end() == t.c.end();
        loop {
            let i = t.tokens.end();
            let len = t.d.end();
            if i >= len || (!all_d && i + DELTA_RADIUS >= len) {
                break;
            }
            let d = &t.d;
            let dd = delta_at(i, len, |j| *d.get(j));
            let token = t.book.assign(&stack(t.c.get(i), t.d.get(i), &dd));
            t.tokens.push(token);
        }
    }

    fn emit_rows(&mut self) {
        while self.rows_done < self.rhythm.end() {
            let n = self.rows_done;
            let token = match &self.tokens {
                Tokens::None => None,
                Tokens::Precomputed(t) => token_for(t, n, self.fps),
                Tokens::Built(t) => {
                    let done = t.tokens.end();
                    let all = self.finished
                        && done > 0
                        && done == t.mfcc.framing().frame_count(self.total);
                    let j = token_index(n, self.fps);
                    if j < done {
                        Some(*t.tokens.get(j))
                    } else if all {
                        Some(*t.tokens.get(done - 1))
                    } else {
                        break;
                    }
                }
            };
            self.ready.push_back(FeatureRow {
                mel: self.stats.get(n).mel,
                onset_strength: *self.env.get(n) as f32,
                onset: *self.onsets.get(n),
                rhythm: *self.rhythm.get(n),
                token,
            });
            self.rows_done += 1;
        }
    }

    /// Drops samples and per-frame values that no future computation reads.
    fn trim(&mut self) {
        let p = self.a.peaks;
        let rows = self.rows_done;
        let frames = self.stats.end();
        let decided = self.onsets.end();
        self.stats.drop_before(
            rows.min(decided)
                .min(frames.saturating_sub(self.a.shift + 1)),
        );
        self.env
            .drop_before(rows.min(decided.saturating_sub(p.pre_max.max(p.pre_avg))));
        self.prefix_max.drop_before(decided);
        self.impulses
            .drop_before(self.rhythm.end().saturating_sub(self.a.kernel.radius()));
        self.onsets.drop_before(rows);
        self.rhythm.drop_before(rows);
        let mut keep_from = self
            .a
            .framing
            .centre(frames)
            .saturating_sub(self.a.n_fft / 2);
        if let Tokens::Built(t) = &mut self.tokens {
            t.c.drop_before(t.d.end().saturating_sub(DELTA_RADIUS));
            let tokens_done = t.tokens.end();
            t.d.drop_before(tokens_done.saturating_sub(DELTA_RADIUS));
            t.tokens
                .drop_before(token_index(rows, self.fps).min(tokens_done.saturating_sub(1)));
            let next = t.c.end();
            keep_from = keep_from.min(
                t.mfcc
                    .framing()
                    .centre(next)
                    .saturating_sub(t.mfcc.half_window()),
            );
        }
        let drop = keep_from.saturating_sub(self.offset).min(self.buf.len());
        if drop > 0 && drop * 2 >= self.buf.len() {
            self.buf.drain(..drop);
            self.offset += drop;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::extractor::extract;

    #[test]
    fn one_push_plus_finish_equals_offline_and_pushing_after_finish_fails() {
        let x: Vec<f32> = (0..20000)
            .map(|i| ((i as f32 * 0.01).sin() * (i as f32 * 0.0007).sin()) * 0.5)
            .collect();
        let config = FeatureConfig::default();
        let mut s = StreamingExtractor::new(16000, &config, TokenSource::None).unwrap();
        s.push(&x).unwrap();
        s.finish();
        let rows: Vec<FeatureRow> = std::iter::from_fn(|| s.pop()).collect();
        assert_eq!(
            rows,
            extract(&x, 16000, &config, &TokenSource::None).unwrap()
        );
        assert!(matches!(s.push(&[0.0]), Err(AudioError::StreamFinished)));
        let mut t = StreamingExtractor::new(16000, &config, TokenSource::None).unwrap();
        assert!(matches!(
            t.push(&[0.0, f32::NAN]),
            Err(AudioError::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn memory_stays_bounded_on_a_long_stream() {
        use crate::audio::mfcc::MFCC_DIM;
        let book = Codebook {
            mean: [0.0; MFCC_DIM],
            std: [1.0; MFCC_DIM],
            centroids: vec![[0.0; MFCC_DIM]; 2],
            seed: 0,
        };
        let config = FeatureConfig::default();
        let mut s =
            StreamingExtractor::new(16000, &config, TokenSource::Codebook(Box::new(book))).unwrap();
        let chunk: Vec<f32> = (0..533).map(|i| (i as f32 * 0.05).sin() * 0.3).collect();
        let mut rows = 0;
        for _ in 0..1800 {
            s.push(&chunk).unwrap();
            while s.pop().is_some() {
                rows += 1;
            }
            // samples: one window plus the look-ahead, at most doubled by the drain policy
            assert!(
                s.buf.len() <= 2 * (2048 + 12 * 534) + 533,
                "{} samples kept",
                s.buf.len()
            );
            assert!(
                s.stats.items.len() <= 16
                    && s.env.items.len() <= 16
                    && s.impulses.items.len() <= 32
            );
            let Tokens::Built(t) = &s.tokens else {
                unreachable!("built-in tokens were requested")
            };
            assert!(t.c.items.len() <= 16 && t.d.items.len() <= 16 && t.tokens.items.len() <= 32);
        }
        assert!(rows > 1780, "rows keep flowing: {rows}");
    }
}
