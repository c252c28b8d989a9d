//! The band-limited x0 output ([`crate::DiffusionConfig::x0_dct_bases`]): every x0 estimate,
//! in training and in sampling, projected onto the first K bases of the orthonormal DCT-II
//! along the frames (Ahmed, Natarajan & Rao 1974), so the denoiser cannot put frame-to-frame
//! noise into its output at all and its loss is computed on what the sampler will use.
//!
//! In: `[batch, frames, features]`. Out: the same shape, every feature column multiplied by
//! the `[frames, frames]` projector `P = B^T B` with `B[k][n] = s_k cos(pi (n + 1/2) k / F)`,
//! `s_0 = sqrt(1/F)`, `s_k = sqrt(2/F)`, `k < K`. `P` is symmetric and idempotent; constants
//! pass unchanged, and with K bases the shortest period kept is `2F / (K - 1)` frames. Unlike
//! the sampler's local quadratic fit ([`crate::smoothing`]), the projection is linear in the
//! network's output and differentiable, so the network learns through it (`docs/training.md`).

use burn::tensor::{Tensor, TensorData};

/// The projector onto the first `bases` DCT-II bases.
#[derive(Debug, Clone, PartialEq)]
pub struct BandLimit {
    bases: usize,
}

impl BandLimit {
    /// A projector onto `bases` (> 0) low-frequency bases; windows of at most `bases` frames
    /// pass unchanged.
    pub fn new(bases: usize) -> BandLimit {
        assert!(
            bases > 0,
            "the number of DCT bases is checked > 0 by its config"
        );
        BandLimit { bases }
    }

    /// The `[frames, frames]` projector, row-major.
    pub fn matrix(&self, frames: usize) -> Vec<f64> {
        let k_max = self.bases.min(frames);
        let f = frames as f64;
        let basis = |k: usize, n: usize| {
            let s = if k == 0 {
                (1.0 / f).sqrt()
            } else {
                (2.0 / f).sqrt()
            };
            s * (std::f64::consts::PI * (n as f64 + 0.5) * k as f64 / f).cos()
        };
        let mut m = vec![0.0; frames * frames];
        for i in 0..frames {
            for j in 0..frames {
                m[i * frames + j] = (0..k_max).map(|k| basis(k, i) * basis(k, j)).sum();
            }
        }
        m
    }

    /// Projects `x` along dim 1.
    ///
    /// # Shapes
    /// - x, output: `[batch, frames, features]`
    pub fn apply(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, frames, _] = x.dims();
        if frames <= self.bases {
            return x;
        }
        let m: Vec<f32> = self.matrix(frames).into_iter().map(|v| v as f32).collect();
        let m = Tensor::<3>::from_data(TensorData::new(m, [1, frames, frames]), &x.device());
        m.expand([b, frames, frames]).matmul(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;

    #[test]
    fn the_projector_is_symmetric_idempotent_and_keeps_slow_cosines_only() {
        let (frames, bases) = (30, 8);
        let m = BandLimit::new(bases).matrix(frames);
        for i in 0..frames {
            for j in 0..frames {
                assert!((m[i * frames + j] - m[j * frames + i]).abs() < 1e-12);
                let mm: f64 = (0..frames)
                    .map(|k| m[i * frames + k] * m[k * frames + j])
                    .sum();
                assert!(
                    (mm - m[i * frames + j]).abs() < 1e-10,
                    "P^2 != P at {i},{j}"
                );
            }
        }
        // The trace of a projector is its rank: the number of bases kept.
        let trace: f64 = (0..frames).map(|i| m[i * frames + i]).sum();
        assert!((trace - bases as f64).abs() < 1e-9, "{trace}");
        // A cosine of a kept frequency passes unchanged; one above the band vanishes;
        // the alternating (Nyquist) pattern of per-frame jitter vanishes too.
        let wave = |k: usize| -> Vec<f64> {
            (0..frames)
                .map(|n| (std::f64::consts::PI * (n as f64 + 0.5) * k as f64 / frames as f64).cos())
                .collect()
        };
        let project = |v: &[f64]| -> Vec<f64> {
            (0..frames)
                .map(|i| (0..frames).map(|k| m[i * frames + k] * v[k]).sum())
                .collect()
        };
        let (kept, cut) = (wave(bases - 1), wave(bases));
        for (a, b) in project(&kept).iter().zip(&kept) {
            assert!((a - b).abs() < 1e-10);
        }
        assert!(project(&cut).iter().all(|v| v.abs() < 1e-10));
        let alternating: Vec<f64> = (0..frames)
            .map(|n| if n % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let rest: f64 = project(&alternating)
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        // (0.53 of its norm 5.5 is left at 30 frames and 8 bases: its spectrum leaks to low k.)
        assert!(rest < 0.15 * (frames as f64).sqrt(), "{rest}");
    }

    #[test]
    fn apply_projects_every_column_and_leaves_short_windows_alone() {
        let device = Device::flex();
        let (frames, width) = (12, 3);
        // Column 0: a constant; 1: alternating; 2: a ramp.
        let values: Vec<f32> = (0..frames)
            .flat_map(|n| [2.0, if n % 2 == 0 { 1.0 } else { -1.0 }, n as f32])
            .collect();
        let x =
            Tensor::<3>::from_data(TensorData::new(values.clone(), [1, frames, width]), &device);
        let y: Vec<f32> = BandLimit::new(4)
            .apply(x.clone())
            .into_data()
            .try_to_vec()
            .unwrap();
        for n in 0..frames {
            assert!((y[n * width] - 2.0).abs() < 1e-5, "the constant changed");
            assert!(
                y[n * width + 1].abs() < 0.4,
                "frame {n}: {}",
                y[n * width + 1]
            );
        }
        // The ramp keeps its mean and stays increasing.
        let ramp: Vec<f32> = (0..frames).map(|n| y[n * width + 2]).collect();
        let mean = ramp.iter().sum::<f32>() / frames as f32;
        assert!(
            (mean - 5.5).abs() < 1e-4 && ramp.windows(2).all(|w| w[1] > w[0]),
            "{ramp:?}"
        );
        let same: Vec<f32> = BandLimit::new(frames)
            .apply(x)
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(same, values);
    }
}
