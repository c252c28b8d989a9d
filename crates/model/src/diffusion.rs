//! The DDPM process shared by both models (SPEC 4.2): cosine schedule, forward noising,
//! x0-objective, ancestral sampling with the fixed-small posterior variance.
//!
//! In: clean samples `[batch, frames, features]`, step indices `[batch]`, noise of the same
//! shape. Out: noisy samples (`q_sample`), one reverse step (`p_step`), or whole samples from
//! a caller-given x0 predictor (`sample`). Tables are computed in f64 and stored in f32
//! (lucidrains/denoising-diffusion-pytorch does the same); step index `t` in `0..steps` is the
//! paper's step `t + 1`.
//!
//! Formulas: Nichol & Dhariwal 2021, "Improved Denoising Diffusion Probabilistic Models",
//! eq. 17 (cosine `alpha_bar`, offset s, betas capped at 0.999); Ho et al. 2020, eq. 4 (q), eq. 7
//! (posterior mean and variance `beta_tilde`, the "fixed small" choice).

use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, ensure};
use crate::noise::{constant_timestep, gaussian};

/// Configuration of [`Diffusion`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiffusionConfig {
    /// Number of diffusion steps N (the paper: 8).
    pub steps: usize,
    /// Offset s of the cosine schedule (Nichol & Dhariwal: 0.008).
    pub cosine_offset: f64,
    /// Upper bound of every beta (Nichol & Dhariwal: 0.999).
    pub max_beta: f64,
}

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            steps: 8,
            cosine_offset: 0.008,
            max_beta: 0.999,
        }
    }
}

/// The most diffusion steps a config may ask for.
pub const MAX_STEPS: usize = 100_000;

impl DiffusionConfig {
    /// Checks the fields and computes the schedule tables.
    pub fn init(&self) -> Result<Diffusion, ModelError> {
        // The schedule tables hold `steps` values each: a typo such as 2147483648 must be an
        // error, not a 16 GiB allocation (found by the config fuzz target).
        ensure(
            (1..=MAX_STEPS).contains(&self.steps),
            "diffusion.steps",
            self.steps,
            "must be in 1..=100000 (the paper uses 8)",
        )?;
        let s = self.cosine_offset;
        ensure(
            s > 0.0 && s.is_finite(),
            "diffusion.cosine_offset",
            s,
            "must be > 0",
        )?;
        let m = self.max_beta;
        ensure(
            m > 0.0 && m < 1.0,
            "diffusion.max_beta",
            m,
            "must be in (0, 1)",
        )?;
        Ok(Diffusion::new(self.clone()))
    }
}

/// Schedule tables (f32, computed in f64) and the operations that use them.
#[derive(Debug, Clone)]
pub struct Diffusion {
    config: DiffusionConfig,
    betas: Vec<f32>,
    alpha_bar: Vec<f32>,
    sqrt_alpha_bar: Vec<f32>,
    sqrt_one_minus_alpha_bar: Vec<f32>,
    posterior_mean_coef1: Vec<f32>,
    posterior_mean_coef2: Vec<f32>,
    posterior_std: Vec<f32>,
}

impl Diffusion {
    fn new(config: DiffusionConfig) -> Self {
        let n = config.steps;
        let s = config.cosine_offset;
        let f = |t: f64| {
            (((t / n as f64) + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2)
                .cos()
                .powi(2)
        };
        let betas: Vec<f64> = (0..n)
            .map(|i| (1.0 - f(i as f64 + 1.0) / f(i as f64)).min(config.max_beta))
            .collect();
        let mut alpha_bar = Vec::with_capacity(n);
        let mut product = 1.0;
        for beta in &betas {
            product *= 1.0 - beta;
            alpha_bar.push(product);
        }
        let prev = |i: usize| if i == 0 { 1.0 } else { alpha_bar[i - 1] };
        let coef1: Vec<f64> = (0..n)
            .map(|i| betas[i] * prev(i).sqrt() / (1.0 - alpha_bar[i]))
            .collect();
        let coef2: Vec<f64> = (0..n)
            .map(|i| (1.0 - prev(i)) * (1.0 - betas[i]).sqrt() / (1.0 - alpha_bar[i]))
            .collect();
        let variance: Vec<f64> = (0..n)
            .map(|i| betas[i] * (1.0 - prev(i)) / (1.0 - alpha_bar[i]))
            .collect();
        let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
        let sqrt = |v: &[f64]| v.iter().map(|&x| x.sqrt() as f32).collect::<Vec<_>>();
        let one_minus: Vec<f64> = alpha_bar.iter().map(|a| 1.0 - a).collect();
        Self {
            betas: to_f32(&betas),
            sqrt_alpha_bar: sqrt(&alpha_bar),
            sqrt_one_minus_alpha_bar: sqrt(&one_minus),
            alpha_bar: to_f32(&alpha_bar),
            posterior_mean_coef1: to_f32(&coef1),
            posterior_mean_coef2: to_f32(&coef2),
            posterior_std: sqrt(&variance),
            config,
        }
    }

    /// Number of steps N.
    pub fn steps(&self) -> usize {
        self.config.steps
    }

    /// The config it was built from.
    pub fn config(&self) -> &DiffusionConfig {
        &self.config
    }

    /// `beta_t` for `t` in `0..N`.
    pub fn betas(&self) -> &[f32] {
        &self.betas
    }

    /// `alpha_bar_t = prod_{s <= t} (1 - beta_s)`.
    pub fn alpha_bar(&self) -> &[f32] {
        &self.alpha_bar
    }

    /// Posterior mean coefficient of x0 (Ho et al. eq. 7).
    pub fn posterior_mean_coef1(&self) -> &[f32] {
        &self.posterior_mean_coef1
    }

    /// Posterior mean coefficient of x_t (Ho et al. eq. 7).
    pub fn posterior_mean_coef2(&self) -> &[f32] {
        &self.posterior_mean_coef2
    }

    /// Standard deviation of the fixed-small posterior, `sqrt(beta_tilde_t)` (0 at t = 0).
    pub fn posterior_std(&self) -> &[f32] {
        &self.posterior_std
    }

    /// `table[t]` per sample, as `[batch, 1, 1]` for broadcasting.
    fn gather(table: &[f32], t: Tensor<1, Int>) -> Tensor<3> {
        let device = t.device();
        let [b] = t.dims();
        let table = Tensor::<1>::from_data(TensorData::new(table.to_vec(), [table.len()]), &device);
        table.select(0, t).reshape([b, 1, 1])
    }

    /// Forward noising `x_t = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) noise` (Ho eq. 4).
    ///
    /// # Shapes
    /// - x0, noise: `[batch, frames, features]`
    /// - t: `[batch]`
    /// - output: `[batch, frames, features]`
    pub fn q_sample(&self, x0: Tensor<3>, t: Tensor<1, Int>, noise: Tensor<3>) -> Tensor<3> {
        let a = Self::gather(&self.sqrt_alpha_bar, t.clone());
        let b = Self::gather(&self.sqrt_one_minus_alpha_bar, t);
        x0 * a + noise * b
    }

    /// One ancestral step from `x_t` to `x_{t-1}` given the predicted x0: the posterior mean
    /// plus `sqrt(beta_tilde_t) * noise` (no noise at t = 0, where the mean is x0).
    ///
    /// # Shapes
    /// - x_t, x0, noise: `[batch, frames, features]`
    /// - output: `[batch, frames, features]`
    pub fn p_step(&self, x_t: Tensor<3>, x0: Tensor<3>, t: usize, noise: Tensor<3>) -> Tensor<3> {
        let mean = x0.mul_scalar(self.posterior_mean_coef1[t])
            + x_t.mul_scalar(self.posterior_mean_coef2[t]);
        if t == 0 {
            mean
        } else {
            mean + noise.mul_scalar(self.posterior_std[t])
        }
    }

    /// Ancestral sampling: `x_{N-1} ~ N(0, I)`, then N reverse steps with `predict_x0`, which
    /// gets `(x_t, t)` (steps `[batch]`). All noise comes from `rng`, so a seed fixes the
    /// sample. Run it on a model's `valid()` copy: autodiff graphs of forwards that are never
    /// backpropagated are kept (BURN_NOTES).
    ///
    /// # Shapes
    /// - shape: `[batch, frames, features]`
    /// - output: `[batch, frames, features]`
    pub fn sample<F>(
        &self,
        shape: [usize; 3],
        rng: &mut impl Rng,
        device: &Device,
        mut predict_x0: F,
    ) -> Result<Tensor<3>, ModelError>
    where
        F: FnMut(Tensor<3>, Tensor<1, Int>) -> Result<Tensor<3>, ModelError>,
    {
        let mut x = gaussian(rng, shape, device);
        for t in (0..self.steps()).rev() {
            let x0 = predict_x0(x.clone(), constant_timestep(t, shape[0], device))?;
            let noise = if t == 0 {
                Tensor::zeros(shape, device)
            } else {
                gaussian(rng, shape, device)
            };
            x = self.p_step(x, x0, t, noise);
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn assert_close(got: &[f32], want: &[f64], tol: f64, what: &str) {
        assert_eq!(got.len(), want.len(), "{what}");
        for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
            assert!((g as f64 - w).abs() <= tol, "{what}[{i}]: {g} vs {w}");
        }
    }

    #[test]
    fn schedule_is_pinned_to_the_spec_values() {
        let d = DiffusionConfig::default().init().unwrap();
        assert_eq!(d.steps(), 8);
        // SPEC 4.2, printed to 6 decimals.
        let alpha_bar = [
            0.957805, 0.847012, 0.684227, 0.493844, 0.304395, 0.144272, 0.037472,
        ];
        assert_close(&d.alpha_bar()[..7], &alpha_bar, 1e-6, "alpha_bar");
        assert!(
            (d.alpha_bar()[7] as f64 - 3.7e-5).abs() < 5e-7,
            "{}",
            d.alpha_bar()[7]
        );
        assert_eq!(d.betas()[7], 0.999, "the last beta is capped");
        let coef1 = [
            1.0, 0.739971, 0.560139, 0.454719, 0.387556, 0.339155, 0.292124, 0.193390,
        ];
        let coef2 = [
            0.0, 0.259367, 0.435448, 0.530012, 0.571276, 0.559628, 0.453090, 0.030439,
        ];
        assert_close(d.posterior_mean_coef1(), &coef1, 1e-6, "coef1");
        assert_close(d.posterior_mean_coef2(), &coef2, 1e-6, "coef2");
        assert_eq!(d.posterior_std()[0], 0.0);
    }

    #[test]
    fn invalid_configs_name_the_key() {
        let bad = DiffusionConfig {
            steps: 0,
            ..Default::default()
        };
        assert!(
            bad.init()
                .unwrap_err()
                .to_string()
                .contains("diffusion.steps")
        );
        let bad = DiffusionConfig {
            max_beta: 1.0,
            ..Default::default()
        };
        assert!(
            bad.init()
                .unwrap_err()
                .to_string()
                .contains("diffusion.max_beta")
        );
    }

    #[test]
    fn q_sample_uses_each_samples_own_step() {
        let device = Device::flex();
        let d = DiffusionConfig::default().init().unwrap();
        let x0 = Tensor::<3>::ones([2, 1, 1], &device);
        let noise = Tensor::<3>::ones([2, 1, 1], &device).mul_scalar(2.0);
        let t = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 7], [2]), &device);
        let x: Vec<f32> = d.q_sample(x0, t, noise).into_data().try_to_vec().unwrap();
        for (got, step) in x.iter().zip([0usize, 7]) {
            let a = d.alpha_bar()[step] as f64;
            let want = a.sqrt() + 2.0 * (1.0 - a).sqrt();
            assert!(
                (*got as f64 - want).abs() < 1e-6,
                "t={step}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn sampling_with_an_oracle_returns_the_data_and_is_seeded() {
        let device = Device::flex();
        let d = DiffusionConfig::default().init().unwrap();
        let target = gaussian(&mut ChaCha8Rng::seed_from_u64(3), [2, 3, 4], &device);
        let oracle = |_x: Tensor<3>, _t: Tensor<1, Int>| Ok(target.clone());
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let x = d.sample([2, 3, 4], &mut rng, &device, oracle).unwrap();
        x.into_data()
            .assert_approx_eq::<f32>(&target.clone().into_data(), Default::default());

        // A predictor that depends on x_t: the result depends on the seed, reproducibly.
        let damp = |x: Tensor<3>, _t: Tensor<1, Int>| Ok(x.mul_scalar(0.5));
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x = d.sample([1, 2, 3], &mut rng, &device, damp).unwrap();
            x.into_data().try_to_vec::<f32>().unwrap()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
    }
}
