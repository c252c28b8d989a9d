//! The rhythm curve (paper sec. 3.1 "Speech", after GestureDiffuCLIP; SPEC 3.2): onsets
//! weighted by the local amplitude, Gaussian-smoothed, scaled to [0, 1].
//!
//! Flow: per-frame onset flags and per-frame RMS in, one value per frame out.
//! - amplitude: RMS of the frame's `n_fft` raw samples (librosa
//!   `feature.rms(y, frame_length=n_fft, hop_length, center=True)`, zero padded);
//! - impulses `a[k] = rms[k]` where frame `k` is an onset, else 0;
//! - smoothing: `scipy.ndimage.gaussian_filter1d(a, sigma=2, mode="reflect", truncate=4.0)`,
//!   i.e. weights `exp(-j^2 / (2 sigma^2))`, `|j| <= round(4 sigma)`, normalised to sum 1,
//!   with half-sample symmetric reflection at both ends;
//! - scaling: divided by the maximum ([`rhythm_curve_clip`]: whole clip, as the SPEC states;
//!   the pipeline uses a running maximum, see [`super`]). An onset-free clip is all zeros.

/// Gaussian sigma in frames (SPEC 3.2).
pub const SIGMA: f64 = 2.0;
/// scipy's default `truncate`.
pub const TRUNCATE: f64 = 4.0;

/// RMS of one frame.
pub fn rms(frame: &[f64]) -> f64 {
    (frame.iter().map(|v| v * v).sum::<f64>() / frame.len() as f64).sqrt()
}

/// Normalised Gaussian weights `w[0..=2r]`, `r = int(truncate * sigma + 0.5)` (scipy).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianKernel {
    weights: Vec<f64>,
}

impl GaussianKernel {
    pub fn new(sigma: f64) -> Self {
        let radius = (TRUNCATE * sigma + 0.5) as i64;
        let raw: Vec<f64> = (-radius..=radius)
            .map(|j| (-0.5 * (j * j) as f64 / (sigma * sigma)).exp())
            .collect();
        let sum: f64 = raw.iter().sum();
        Self {
            weights: raw.iter().map(|w| w / sum).collect(),
        }
    }

    /// Frames read on each side.
    pub fn radius(&self) -> usize {
        self.weights.len() / 2
    }

    /// Smoothed value at frame `n` of a `len`-frame signal read through `x`, with scipy's
    /// `mode="reflect"` boundary. `x` is only asked for indices in `[0, len)`.
    pub fn at(&self, n: usize, len: usize, x: impl Fn(usize) -> f64) -> f64 {
        let r = self.radius() as i64;
        self.weights
            .iter()
            .enumerate()
            .map(|(i, w)| w * x(reflect(n as i64 + i as i64 - r, len)))
            .sum()
    }
}

/// scipy `mode="reflect"` index (`d c b a | a b c d | d c b a`), period `2 len`.
pub fn reflect(i: i64, len: usize) -> usize {
    let n = len as i64;
    let m = i.rem_euclid(2 * n);
    (if m < n { m } else { 2 * n - 1 - m }) as usize
}

/// Onset impulses weighted by amplitude: `rms[k]` where `onsets[k]`, else 0.
pub fn impulses(onsets: &[bool], rms: &[f64]) -> Vec<f64> {
    onsets
        .iter()
        .zip(rms)
        .map(|(&o, &r)| if o { r } else { 0.0 })
        .collect()
}

/// The SPEC's rhythm curve with whole-clip scaling to [0, 1].
pub fn rhythm_curve_clip(onsets: &[bool], rms: &[f64]) -> Vec<f64> {
    let a = impulses(onsets, rms);
    let kernel = GaussianKernel::new(SIGMA);
    let smooth: Vec<f64> = (0..a.len())
        .map(|n| kernel.at(n, a.len(), |j| a[j]))
        .collect();
    let max = smooth.iter().copied().fold(0.0, f64::max);
    smooth
        .iter()
        .map(|&s| if max > 0.0 { s / max } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_is_half_sample_symmetric() {
        let idx: Vec<usize> = (-3..7).map(|i| reflect(i, 4)).collect();
        assert_eq!(idx, [2, 1, 0, 0, 1, 2, 3, 3, 2, 1]);
        assert_eq!(reflect(-5, 2), 0);
    }

    #[test]
    fn one_onset_gives_a_unit_peak_gaussian() {
        let kernel = GaussianKernel::new(SIGMA);
        assert_eq!(kernel.radius(), 8);
        let mut onsets = vec![false; 40];
        onsets[20] = true;
        let curve = rhythm_curve_clip(&onsets, &vec![0.3; 40]);
        assert!((curve[20] - 1.0).abs() < 1e-12);
        // exp(-1/(2*4)) and exp(-4/8): hand-computed Gaussian ratios at 1 and 2 frames.
        assert!((curve[21] - (-0.125f64).exp()).abs() < 1e-12);
        assert!((curve[18] - (-0.5f64).exp()).abs() < 1e-12);
        assert_eq!(curve[11], 0.0);
        assert!(
            rhythm_curve_clip(&[false; 5], &[1.0; 5])
                .iter()
                .all(|&v| v == 0.0)
        );
    }

    #[test]
    fn rms_of_a_constant() {
        assert!((rms(&[0.5, -0.5, 0.5, -0.5]) - 0.5).abs() < 1e-15);
    }
}
