//! librosa's onset peak picking (`util.peak_pick` as called by `onset.onset_detect`).
//!
//! An onset envelope in, one `bool` per frame out. Frame `n` is a peak when
//! (librosa 0.11 `util.utils.__peak_pick`):
//! - `x[n] == max(x[n - pre_max .. n + post_max])` (frame 0: `>=`, window `x[0 .. post_max]`),
//! - `x[n] >= mean(x[n - pre_avg .. n + post_avg]) + delta`, windows truncated at the ends,
//! - and `n` is more than `wait` frames after the previous peak (frames inside the wait are
//!   not examined at all).
//!
//! `onset_detect` first scales the envelope to [0, 1] (`(x - min) / (max + tiny)`), with
//! `tiny = f32::MIN_POSITIVE` because librosa's envelope is float32, and skips detection on an
//! all-zero envelope. Its default windows are `pre_max = 0.03 sr // hop`,
//! `post_max = 0.00 sr // hop + 1`, `pre_avg = 0.10 sr // hop`, `post_avg = 0.10 sr // hop + 1`,
//! `wait = 0.03 sr // hop`, `delta = 0.07`, with Python's float floor division.

use super::stft::Framing;

/// Window sizes (frames) and threshold of the peak picker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakParams {
    pub pre_max: usize,
    pub post_max: usize,
    pub pre_avg: usize,
    pub post_avg: usize,
    pub wait: usize,
    pub delta: f64,
}

impl PeakParams {
    /// `onset_detect`'s defaults for a framing with hop `sr / fps` (fractional hops use the
    /// same formulas with the fractional hop).
    pub fn librosa_defaults(framing: Framing) -> Self {
        Self::librosa_defaults_at(f64::from(framing.sample_rate), framing.hop())
    }

    /// `onset_detect`'s defaults for sample rate `sr` and hop `hop` samples.
    pub fn librosa_defaults_at(sr: f64, hop: f64) -> Self {
        let frames = |seconds: f64| py_floordiv(seconds * sr, hop).max(0.0).ceil() as usize;
        Self {
            pre_max: frames(0.03),
            post_max: frames(0.0) + 1,
            pre_avg: frames(0.10),
            post_avg: frames(0.10) + 1,
            wait: frames(0.03),
            delta: 0.07,
        }
    }

    /// Frames after `n` that the decision at `n` reads.
    pub fn look_ahead(&self) -> usize {
        self.post_max.max(self.post_avg).saturating_sub(1)
    }
}

/// Python's `a // b` for floats (CPython `float_floor_div`: `(a - fmod(a, b)) / b`, rounded).
pub fn py_floordiv(a: f64, b: f64) -> f64 {
    let m = a % b;
    let mut div = (a - m) / b;
    if m != 0.0 && ((b < 0.0) != (m < 0.0)) {
        div -= 1.0;
    }
    if div == 0.0 {
        return 0.0;
    }
    let floor = div.floor();
    if div - floor > 0.5 {
        floor + 1.0
    } else {
        floor
    }
}

/// Sequential peak decisions with librosa's greedy `wait` skip. Decisions must be asked for
/// in frame order `0, 1, 2, ...`; `x(j)` may be asked for any `j` in the decision's windows.
#[derive(Debug, Clone)]
pub struct PeakPicker {
    params: PeakParams,
    next_examined: usize,
}

impl PeakPicker {
    pub fn new(params: PeakParams) -> Self {
        Self {
            params,
            next_examined: 0,
        }
    }

    /// Whether frame `n` of a `len`-frame envelope is a peak; `x(j)` reads the envelope.
    pub fn decide(&mut self, n: usize, len: usize, x: impl Fn(usize) -> f64) -> bool {
        let p = &self.params;
        if n < self.next_examined {
            return false;
        }
        let xn = x(n);
        let max_lo = n.saturating_sub(p.pre_max);
        let max_hi = (n + p.post_max).min(len);
        let max = (max_lo..max_hi).map(&x).fold(f64::NEG_INFINITY, f64::max);
        let is_max = if n == 0 { xn >= max } else { xn == max };
        let peak = is_max && {
            let lo = n.saturating_sub(p.pre_avg);
            let hi = (n + p.post_avg).min(len);
            let mean = (lo..hi).map(&x).sum::<f64>() / (hi - lo) as f64;
            xn >= mean + p.delta
        };
        self.next_examined = if peak { n + p.wait + 1 } else { n + 1 };
        peak
    }
}

/// librosa `util.peak_pick(x, ...)` over a whole envelope.
pub fn peak_pick(x: &[f64], params: PeakParams) -> Vec<bool> {
    let mut picker = PeakPicker::new(params);
    (0..x.len())
        .map(|n| picker.decide(n, x.len(), |j| x[j]))
        .collect()
}

/// librosa's `onset_detect` scaling denominator: the maximum plus float32's `tiny`.
pub fn normaliser(max: f64) -> f64 {
    max + f64::from(f32::MIN_POSITIVE)
}

/// librosa `onset.onset_detect(onset_envelope=env, sparse=False)` with whole-clip scaling.
pub fn onset_detect_clip(env: &[f64], params: PeakParams) -> Vec<bool> {
    if env.is_empty() {
        return Vec::new();
    }
    let min = env.iter().copied().fold(f64::INFINITY, f64::min);
    let shifted: Vec<f64> = env.iter().map(|v| v - min).collect();
    let max = shifted.iter().copied().fold(0.0, f64::max);
    if max == 0.0 {
        return vec![false; env.len()];
    }
    let scaled: Vec<f64> = shifted.iter().map(|v| v / normaliser(max)).collect();
    peak_pick(&scaled, params)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_floor_division_matches_cpython_on_awkward_cases() {
        // Values printed by CPython 3.11.
        assert_eq!(py_floordiv(0.1 * 16000.0, 16000.0 / 30.0), 2.0);
        assert_eq!(py_floordiv(0.03 * 48000.0, 1600.0), 0.0);
        assert_eq!(py_floordiv(0.1 * 48000.0, 1600.0), 3.0);
        assert_eq!(py_floordiv(7.0, 2.0), 3.0);
        assert_eq!(py_floordiv(-7.0, 2.0), -4.0);
    }

    #[test]
    fn defaults_at_motion_rates() {
        let p = PeakParams::librosa_defaults(Framing::new(16000, 25).unwrap());
        assert_eq!(
            (p.pre_max, p.post_max, p.pre_avg, p.post_avg, p.wait),
            (0, 1, 2, 3, 0)
        );
        let p = PeakParams::librosa_defaults(Framing::new(48000, 30).unwrap());
        assert_eq!(
            (p.pre_max, p.post_max, p.pre_avg, p.post_avg, p.wait),
            (0, 1, 3, 4, 0)
        );
        // librosa's own default hop at 16 kHz: 480 // 512 = 0, 1600 // 512 = 3.
        let p = PeakParams::librosa_defaults_at(16000.0, 512.0);
        assert_eq!(
            (p.pre_max, p.post_max, p.pre_avg, p.post_avg, p.wait),
            (0, 1, 3, 4, 0)
        );
        // At a 10 ms hop the windows are what their seconds say.
        let p = PeakParams::librosa_defaults_at(16000.0, 160.0);
        assert_eq!(
            (p.pre_max, p.post_max, p.pre_avg, p.post_avg, p.wait),
            (3, 1, 10, 11, 3)
        );
    }

    #[test]
    fn hand_worked_envelope() {
        let params = PeakParams {
            pre_max: 1,
            post_max: 2,
            pre_avg: 1,
            post_avg: 2,
            wait: 1,
            delta: 0.1,
        };
        // n=1: max(x[0..3]) = 1.0 = x1, mean(x[0..3]) = 0.5 -> peak; n=2 skipped (wait);
        // n=3: max(x[2..5]) = 0.9 = x3, mean(x[2..5]) = 0.6 -> peak; n=4: 0.5 < 0.9 no.
        let x = [0.0, 1.0, 0.5, 0.9, 0.4];
        assert_eq!(peak_pick(&x, params), [false, true, false, true, false]);
        assert_eq!(onset_detect_clip(&[0.0; 4], params), [false; 4]);
    }
}
