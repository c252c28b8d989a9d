//! The sampler's optional x0 projection ([`crate::DiffusionConfig::x0_smoothing`]): each
//! frame of an x0 prediction replaced by the value at that frame of a local quadratic fit with
//! Gaussian weights (a Savitzky-Golay filter with Gaussian instead of box weights; Cleveland
//! 1979, "Robust Locally Weighted Regression and Smoothing Scatterplots", degree 2).
//!
//! In: `[batch, frames, features]`. Out: the same shape, every feature column filtered along
//! the frames by one `[frames, frames]` matrix. Quadratic paths pass unchanged, also at the
//! window's edges (the fit is one-sided there, not padded), so the first frames still continue
//! from the past and a gesture's speed is not cut at the seam; frame-to-frame noise is cut
//! (white noise's third difference by about 40x at 2 frames). Why the sampler needs it:
//! `docs/training.md`.

use burn::tensor::{Tensor, TensorData};

/// The columns [`crate::DiffusionConfig::x0_smoothing_slow`] smooths: of a motion row
/// (`MOTION_DIM` wide, SPEC 2 layout) the 6D of every joint but the arms' and hands'
/// (Mixamo's `*Shoulder`, `*Arm`, `*ForeArm`, `*Hand*`: shoulders down to the finger tips) and
/// the root translation; the contact labels are left to `x0_smoothing`. Any other width is
/// the trajectory model's (both persons' paths): every column is slow.
pub struct SlowColumns;

impl SlowColumns {
    /// Per column of a `features`-wide x0: 1 = slow, 0 = not.
    pub fn mask(features: usize) -> Vec<f32> {
        use dyad_data::layout::{JOINTS, MOTION_DIM, ROOT};
        if features != MOTION_DIM {
            return vec![1.0; features];
        }
        let rig = dyad_data::skeleton::Skeleton::mixamo();
        debug_assert_eq!(rig.len(), JOINTS);
        let mut mask = vec![0.0; features];
        for (j, name) in rig.names().enumerate() {
            let arm = ["Shoulder", "Arm", "Hand"].iter().any(|k| name.contains(k));
            if !arm {
                mask[6 * j..6 * j + 6].fill(1.0);
            }
        }
        mask[ROOT].fill(1.0);
        mask
    }
}

/// Weights past this many sigmas are dropped.
const SUPPORT_SIGMAS: f64 = 4.0;

/// The smoothing operator for one Gaussian width.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSmoother {
    sigma: f64,
}

impl FrameSmoother {
    /// A smoother of `sigma` frames (> 0).
    pub fn new(sigma: f64) -> FrameSmoother {
        assert!(
            sigma > 0.0,
            "the smoothing width is checked > 0 by its config"
        );
        FrameSmoother { sigma }
    }

    /// The `[frames, frames]` matrix, row-major: row `f` holds the weights that give frame
    /// `f`'s fitted value from every frame.
    pub fn matrix(&self, frames: usize) -> Vec<f64> {
        let degree = frames.saturating_sub(1).min(2);
        let reach = (SUPPORT_SIGMAS * self.sigma).ceil() as i64;
        let mut m = vec![0.0; frames * frames];
        for f in 0..frames {
            let lo = (f as i64 - reach).max(0) as usize;
            let hi = ((f as i64 + reach) as usize).min(frames - 1);
            // Normal equations of the weighted fit in d = k - f: G = sum w a a^T, a = (1, d, d^2).
            let basis = |k: usize| {
                let d = k as f64 - f as f64;
                [1.0, d, d * d]
            };
            let weight = |k: usize| (-0.5 * ((k as f64 - f as f64) / self.sigma).powi(2)).exp();
            let n = degree + 1;
            let mut g = [[0.0; 3]; 3];
            for k in lo..=hi {
                let (a, w) = (basis(k), weight(k));
                for i in 0..n {
                    for j in 0..n {
                        g[i][j] += w * a[i] * a[j];
                    }
                }
            }
            let row0 = first_row_of_inverse(&g, n);
            for k in lo..=hi {
                let (a, w) = (basis(k), weight(k));
                m[f * frames + k] = w * (0..n).map(|i| row0[i] * a[i]).sum::<f64>();
            }
        }
        m
    }

    /// Smooths `x` along dim 1.
    ///
    /// # Shapes
    /// - x, output: `[batch, frames, features]`
    pub fn apply(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, frames, _] = x.dims();
        if frames < 2 {
            return x;
        }
        let m: Vec<f32> = self.matrix(frames).into_iter().map(|v| v as f32).collect();
        let m = Tensor::<3>::from_data(TensorData::new(m, [1, frames, frames]), &x.device());
        m.expand([b, frames, frames]).matmul(x)
    }
}

/// The first row of the inverse of the leading `n x n` block of `g` (n <= 3), by cofactors.
fn first_row_of_inverse(g: &[[f64; 3]; 3], n: usize) -> [f64; 3] {
    match n {
        1 => [1.0 / g[0][0], 0.0, 0.0],
        2 => {
            let det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
            [g[1][1] / det, -g[0][1] / det, 0.0]
        }
        _ => {
            let c = |i: usize, j: usize| {
                // Cofactor C_ij of the 3x3 matrix.
                let r: Vec<usize> = (0..3).filter(|&x| x != i).collect();
                let s: Vec<usize> = (0..3).filter(|&x| x != j).collect();
                let minor = g[r[0]][s[0]] * g[r[1]][s[1]] - g[r[0]][s[1]] * g[r[1]][s[0]];
                if (i + j).is_multiple_of(2) {
                    minor
                } else {
                    -minor
                }
            };
            let det = g[0][0] * c(0, 0) + g[0][1] * c(0, 1) + g[0][2] * c(0, 2);
            // (G^-1)_{0j} = C_j0 / det.
            [c(0, 0) / det, c(1, 0) / det, c(2, 0) / det]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::standard_normal;
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn quadratic_paths_pass_unchanged_also_at_the_edges() {
        let s = FrameSmoother::new(2.0);
        let frames = 45;
        let m = s.matrix(frames);
        for f in 0..frames {
            let got: f64 = (0..frames)
                .map(|k| m[f * frames + k] * (3.0 - 0.5 * k as f64 + 0.04 * (k * k) as f64))
                .sum();
            let want = 3.0 - 0.5 * f as f64 + 0.04 * (f * f) as f64;
            assert!((got - want).abs() < 1e-9, "frame {f}: {got} vs {want}");
        }
    }

    #[test]
    fn an_interior_row_is_the_closed_form_weights() {
        // Far from the edges the fit is symmetric, so the linear term drops out and row f is
        // w_d (c0 + c2 d^2) with the 2x2 system of (1, d^2): independent of the code above.
        let sigma = 1.5f64;
        let s = FrameSmoother::new(sigma);
        let frames = 41;
        let m = s.matrix(frames);
        let reach = (4.0 * sigma).ceil() as i64;
        let w = |d: i64| (-0.5 * (d as f64 / sigma).powi(2)).exp();
        let (mut s0, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for d in -reach..=reach {
            s0 += w(d);
            s2 += w(d) * (d * d) as f64;
            s4 += w(d) * (d * d * d * d) as f64;
        }
        let det = s0 * s4 - s2 * s2;
        let (c0, c2) = (s4 / det, -s2 / det);
        let f = 20usize;
        for d in -reach..=reach {
            let want = w(d) * (c0 + c2 * (d * d) as f64);
            let got = m[f * frames + (f as i64 + d) as usize];
            assert!((got - want).abs() < 1e-12, "d={d}: {got} vs {want}");
        }
    }

    #[test]
    fn white_noise_loses_most_of_its_third_difference() {
        let device = Device::flex();
        let (b, frames, width) = (4, 45, 16);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let noise = standard_normal(&mut rng, b * frames * width);
        let x = Tensor::<3>::from_data(TensorData::new(noise.clone(), [b, frames, width]), &device);
        let y: Vec<f32> = FrameSmoother::new(2.0)
            .apply(x)
            .into_data()
            .try_to_vec()
            .unwrap();
        let d3 = |v: &[f32]| {
            let mut sum = 0.0;
            for bb in 0..b {
                for f in 3..frames {
                    for c in 0..width {
                        let at = |k: usize| f64::from(v[(bb * frames + k) * width + c]);
                        let d = at(f) - 3.0 * at(f - 1) + 3.0 * at(f - 2) - at(f - 3);
                        sum += d * d;
                    }
                }
            }
            sum.sqrt()
        };
        let ratio = d3(&noise) / d3(&y);
        assert!(ratio > 10.0, "third difference only {ratio:.1}x smaller");
    }
}
