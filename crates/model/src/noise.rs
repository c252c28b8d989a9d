//! Seeded randomness of the diffusion process: Gaussian noise and uniform step indices.
//!
//! In: a caller-owned RNG (the run's "noise" sub-stream) and a shape. Out: tensors on the
//! given device. Drawn on the CPU, so the same seed gives the same noise on every backend and
//! thread count (backend RNGs differ and are global, see BURN_NOTES "Pitfalls").

use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::{Rng, RngExt};

/// `n` standard normal samples by the Box-Muller transform (Box & Muller 1958, "A Note on the
/// Generation of Random Normal Deviates"): `sqrt(-2 ln u1) * (cos, sin)(2 pi u2)`.
pub fn standard_normal(rng: &mut impl Rng, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - rng.random::<f64>();
        let u2 = rng.random::<f64>();
        let radius = (-2.0 * u1.ln()).sqrt();
        let angle = std::f64::consts::TAU * u2;
        out.push((radius * angle.cos()) as f32);
        out.push((radius * angle.sin()) as f32);
    }
    out.truncate(n);
    out
}

/// Standard normal noise of the given shape.
///
/// # Shapes
/// - output: `shape`, e.g. `[batch, frames, features]`
pub fn gaussian<const D: usize>(
    rng: &mut impl Rng,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D> {
    let n = shape.iter().product();
    Tensor::from_data(TensorData::new(standard_normal(rng, n), shape), device)
}

/// Uniform step indices in `0..steps`, one per sample (uniform t in training, SPEC 4.2).
///
/// # Shapes
/// - output: `[batch]`
pub fn timesteps(
    rng: &mut impl Rng,
    batch: usize,
    steps: usize,
    device: &Device,
) -> Tensor<1, Int> {
    let t: Vec<i64> = (0..batch)
        .map(|_| rng.random_range(0..steps as i64))
        .collect();
    Tensor::from_data(TensorData::new(t, [batch]), device)
}

/// The same step index for every sample (sampling loops).
///
/// # Shapes
/// - output: `[batch]`
pub fn constant_timestep(t: usize, batch: usize, device: &Device) -> Tensor<1, Int> {
    Tensor::from_data(TensorData::new(vec![t as i64; batch], [batch]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn normal_samples_have_unit_moments_and_are_seeded() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let x = standard_normal(&mut rng, 200_001);
        let n = x.len() as f64;
        let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = x.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
        let kurtosis = x.iter().map(|&v| (v as f64 - mean).powi(4)).sum::<f64>() / n / var.powi(2);
        // Standard errors: mean 1/sqrt(n) = 0.0022, variance sqrt(2/n) = 0.0032.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert!((kurtosis - 3.0).abs() < 0.05, "kurtosis {kurtosis}");
        let again = standard_normal(&mut ChaCha8Rng::seed_from_u64(7), 5);
        assert_eq!(&x[..5], &again[..]);
    }

    #[test]
    fn timesteps_cover_the_range_and_nothing_else() {
        let device = Device::flex();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t: Vec<i64> = timesteps(&mut rng, 400, 8, &device)
            .into_data()
            .iter::<i64>()
            .collect();
        assert!(t.iter().all(|&t| (0..8).contains(&t)));
        for step in 0..8 {
            assert!(t.contains(&step), "step {step} never drawn");
        }
    }
}
