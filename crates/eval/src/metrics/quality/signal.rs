//! The signal arithmetic every figure of the battery shares: finite differences, Gaussian
//! smoothing, floor projections and percentiles, each with one definition.
//!
//! - Velocity: central differences `(p[f+1] - p[f-1]) * fps / 2`, one-sided at the ends (as
//!   `numpy.gradient`, and as BA's [`crate::metrics::beat_align::joint_speed`]).
//! - Acceleration at frame `f` (`1 <= f <= n-2`): the second central difference
//!   `(p[f+1] - 2 p[f] + p[f-1]) * fps^2`; exact for a quadratic.
//! - Jerk at `f` (`1 <= f <= n-3`): the third difference
//!   `(p[f+2] - 3 p[f+1] + 3 p[f] - p[f-1]) * fps^3`; exact for a cubic.
//! - Smoothing: [`dyad_data::dataset::trajectory::gaussian_smooth`] (weights
//!   `exp(-k^2 / (2 sigma^2))`, `|k| <= ceil(3 sigma)`, edge frames repeated), the centred
//!   kernel (the trajectory pipeline's before issue 23, which now smooths causally); the
//!   battery uses `sigma = 3` frames ([`SMOOTH_SIGMA`]).
//! - Percentiles: linear interpolation between order statistics (`numpy.percentile`'s
//!   default): `q` in [0, 1] reads position `q (n - 1)` of the sorted values.

use dyad_data::dataset::trajectory::gaussian_smooth;
use dyad_data::rotation::Vec3;

/// Gaussian sigma of the smoothed figures (hand speed, root speed), frames.
pub const SMOOTH_SIGMA: f64 = 3.0;

/// Velocity per frame by central differences (one-sided at the ends), units of `p` per second.
pub fn velocity(p: &[Vec3], fps: f64) -> Vec<Vec3> {
    let n = p.len();
    (0..n)
        .map(|f| match (f.checked_sub(1), (f + 1 < n).then_some(f + 1)) {
            (Some(a), Some(b)) => (p[b] - p[a]) * (fps / 2.0),
            (None, Some(b)) => (p[b] - p[f]) * fps,
            (Some(a), None) => (p[f] - p[a]) * fps,
            (None, None) => Vec3::ZERO,
        })
        .collect()
}

/// Magnitudes of the velocity ([`velocity`]).
pub fn speed(p: &[Vec3], fps: f64) -> Vec<f64> {
    velocity(p, fps).into_iter().map(Vec3::norm).collect()
}

/// `|p[f+1] - 2 p[f] + p[f-1]| * fps^2` for `f = 1..n-1` (empty below 3 frames).
pub fn acceleration_magnitudes(p: &[Vec3], fps: f64) -> Vec<f64> {
    p.windows(3)
        .map(|w| (w[2] - w[1] * 2.0 + w[0]).norm() * fps * fps)
        .collect()
}

/// `|p[f+2] - 3 p[f+1] + 3 p[f] - p[f-1]| * fps^3` for `f = 1..n-2` (empty below 4 frames).
pub fn jerk_magnitudes(p: &[Vec3], fps: f64) -> Vec<f64> {
    p.windows(4)
        .map(|w| (w[3] - w[2] * 3.0 + w[1] * 3.0 - w[0]).norm() * fps * fps * fps)
        .collect()
}

/// Gaussian smoothing with `sigma` frames (module docs).
pub fn smooth(p: &[Vec3], sigma: f64) -> Vec<Vec3> {
    gaussian_smooth(p, sigma)
}

/// The floor projection `(x, 0, z)`.
pub fn floor(p: Vec3) -> Vec3 {
    Vec3::new(p.x, 0.0, p.z)
}

/// The `q`-quantile (`q` in [0, 1]) of `values` by linear interpolation; `None` when empty.
/// Non-finite values must have been rejected before (the battery checks its clips).
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let t = pos - lo as f64;
    Some(sorted[lo] + (sorted[hi] - sorted[lo]) * t)
}

/// Mean of `values`; `None` when empty.
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(f: impl Fn(f64) -> f64, n: usize, fps: f64) -> Vec<Vec3> {
        (0..n)
            .map(|i| Vec3::new(f(i as f64 / fps), 0.0, 0.0))
            .collect()
    }

    #[test]
    fn differences_are_exact_on_polynomials() {
        let fps = 30.0;
        // x = 2 t^3: velocity 6 t^2, acceleration 12 t, jerk 12 everywhere.
        let p = line(|t| 2.0 * t * t * t, 40, fps);
        for j in jerk_magnitudes(&p, fps) {
            assert!((j - 12.0).abs() < 1e-6, "{j}");
        }
        // x = 1.5 t^2: acceleration 3 everywhere, jerk 0.
        let q = line(|t| 1.5 * t * t, 40, fps);
        for a in acceleration_magnitudes(&q, fps) {
            assert!((a - 3.0).abs() < 1e-9, "{a}");
        }
        assert!(jerk_magnitudes(&q, fps).iter().all(|j| j.abs() < 1e-6));
        // x = 0.4 t: speed 0.4 at every frame, ends included.
        for s in speed(&line(|t| 0.4 * t, 10, fps), fps) {
            assert!((s - 0.4).abs() < 1e-12);
        }
        assert_eq!(jerk_magnitudes(&p[..3], fps).len(), 0);
        assert_eq!(acceleration_magnitudes(&p[..3], fps).len(), 1);
    }

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(percentile(&v, 0.5), Some(2.5));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 1.0), Some(4.0));
        // numpy.percentile([1, 2, 3, 4], 95) = 3.85
        assert!((percentile(&v, 0.95).unwrap() - 3.85).abs() < 1e-12);
        assert_eq!(percentile(&[], 0.5), None);
        assert_eq!(mean(&[1.0, 2.0]), Some(1.5));
    }

    #[test]
    fn smoothing_keeps_a_line_and_damps_alternation() {
        let p = line(|t| t, 60, 30.0);
        let s = smooth(&p, SMOOTH_SIGMA);
        // Away from the ends a symmetric kernel keeps a straight line.
        assert!((s[30].x - p[30].x).abs() < 1e-12);
        let zigzag: Vec<Vec3> = (0..60)
            .map(|i| Vec3::new(if i % 2 == 0 { 0.01 } else { -0.01 }, 0.0, 0.0))
            .collect();
        let z = smooth(&zigzag, SMOOTH_SIGMA);
        // The kernel is cut at 3 sigma, so a trace of the +-1 cm alternation is left.
        assert!(z[30].x.abs() < 1e-4, "{}", z[30].x);
    }
}
