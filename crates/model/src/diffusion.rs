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
//! (posterior mean and variance `beta_tilde`, the "fixed small" choice); Karras et al. 2022,
//! "Elucidating the Design Space of Diffusion-Based Generative Models", eq. 5 (the `karras`
//! schedule's noise levels, in VP form `alpha_bar = 1 / (1 + sigma^2)`).
//!
//! **Why the schedule and the smoothing are options** (`docs/training.md`, issue 24): the
//! trained denoisers of the synthetic benchmark do not learn to read the content of `x_t` (the
//! x0 error is the same at every step), but `x_t`'s noise still reaches the prediction through
//! the `x_t` token embedding, so the final sample's per-frame jitter scales with the noise
//! level of the last step's input. The cosine schedule with 8 steps puts that level at 0.205
//! (per feature, on features that mostly move by less than 0.05); the `karras` schedule with
//! `sigma_min` puts it where the config says. What remains is per-frame error of the per-frame
//! readout: [`DiffusionConfig::x0_smoothing`] projects every x0 prediction of the sampler onto
//! locally quadratic paths ([`FrameSmoother`]).

use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::band_limit::BandLimit;
use crate::error::{ModelError, ensure};
use crate::noise::{constant_timestep, gaussian};
use crate::smoothing::{FrameSmoother, SlowColumns};
use dyad_data::layout::MOTION_DIM;

/// The noise levels of the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Nichol & Dhariwal's cosine `alpha_bar` (the paper's; SPEC 4.2).
    #[default]
    Cosine,
    /// Karras et al.'s noise levels from `sigma_min` to `sigma_max` spaced by `rho`.
    Karras,
}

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
    /// The noise levels: `cosine` (the paper's) or `karras`.
    #[serde(skip_serializing_if = "is_cosine")]
    pub schedule: Schedule,
    /// `karras`: the smallest noise level sigma (step 1, the last step's input), as a ratio of
    /// noise to signal: `alpha_bar = 1 / (1 + sigma^2)`.
    #[serde(skip_serializing_if = "is_default_sigma_min")]
    pub sigma_min: f64,
    /// `karras`: the largest noise level sigma (step N).
    #[serde(skip_serializing_if = "is_default_sigma_max")]
    pub sigma_max: f64,
    /// `karras`: the spacing exponent rho (Karras et al.: 7; larger puts more steps at small noise).
    #[serde(skip_serializing_if = "is_default_rho")]
    pub rho: f64,
    /// Sampling only: every x0 prediction of the sampler is replaced by its local quadratic
    /// fit along the frames with Gaussian weights of this many frames ([`FrameSmoother`]);
    /// 0 = off (the paper's sampler). Training is unchanged.
    #[serde(skip_serializing_if = "is_zero")]
    pub x0_smoothing: f64,
    /// Sampling only: the x0 smoothing width of the **slow columns** instead of
    /// `x0_smoothing` ([`SlowColumns`]: every motion column but the arms' and hands', and
    /// every column of the trajectory model), frames; 0 = the same as `x0_smoothing`. The
    /// data moves the torso, head, legs and root slowly and the hands fast: one width either
    /// leaves the torso shaking (the median upper-body jerk) or cuts the gestures.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub x0_smoothing_slow: f64,
    /// Karras et al.'s preconditioning of the output with `sigma_data = 1` (standardised
    /// features): the network's output `F` is read as `x0 = sqrt(alpha_bar_t) x_t +
    /// sqrt(1 - alpha_bar_t) F` (their `c_skip x + c_out F` in VP form; the x0 of
    /// v-prediction), in training and in sampling ([`Diffusion::x0_from_output`]); false = the
    /// paper's direct x0 output. The loss stays the paper's loss on x0 (Karras et al. weight
    /// `F`'s error by `1 / c_out^2` instead).
    #[serde(skip_serializing_if = "is_false")]
    pub precondition: bool,
    /// Every x0 estimate, in training and in sampling, projected onto the first this many
    /// DCT-II bases along the frames ([`BandLimit`]); 0 = off (the paper's per-frame output).
    #[serde(skip_serializing_if = "is_zero_usize")]
    pub x0_dct_bases: usize,
}

fn is_false(v: &bool) -> bool {
    !*v
}
fn is_zero_usize(v: &usize) -> bool {
    *v == 0
}

fn is_cosine(s: &Schedule) -> bool {
    *s == Schedule::Cosine
}
fn is_default_sigma_min(v: &f64) -> bool {
    *v == DEFAULT_SIGMA_MIN
}
fn is_default_sigma_max(v: &f64) -> bool {
    *v == DEFAULT_SIGMA_MAX
}
fn is_default_rho(v: &f64) -> bool {
    *v == DEFAULT_RHO
}
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Karras et al.'s defaults (their Table 1, "EDM").
const DEFAULT_SIGMA_MIN: f64 = 0.002;
const DEFAULT_SIGMA_MAX: f64 = 80.0;
const DEFAULT_RHO: f64 = 7.0;

impl Default for DiffusionConfig {
    fn default() -> Self {
        Self {
            steps: 8,
            cosine_offset: 0.008,
            max_beta: 0.999,
            schedule: Schedule::Cosine,
            sigma_min: DEFAULT_SIGMA_MIN,
            sigma_max: DEFAULT_SIGMA_MAX,
            rho: DEFAULT_RHO,
            x0_smoothing: 0.0,
            x0_smoothing_slow: 0.0,
            precondition: false,
            x0_dct_bases: 0,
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
        if self.schedule == Schedule::Karras {
            let (lo, hi) = (self.sigma_min, self.sigma_max);
            ensure(
                lo > 0.0 && lo.is_finite(),
                "diffusion.sigma_min",
                lo,
                "must be > 0",
            )?;
            ensure(
                hi > lo && hi.is_finite(),
                "diffusion.sigma_max",
                hi,
                "must be larger than diffusion.sigma_min",
            )?;
            ensure(
                self.rho > 0.0 && self.rho.is_finite(),
                "diffusion.rho",
                self.rho,
                "must be > 0 (Karras et al. use 7)",
            )?;
        }
        ensure(
            self.x0_smoothing >= 0.0 && self.x0_smoothing <= 100.0,
            "diffusion.x0_smoothing",
            self.x0_smoothing,
            "must be in 0..=100 frames (0 = off)",
        )?;
        ensure(
            self.x0_smoothing_slow >= 0.0 && self.x0_smoothing_slow <= 100.0,
            "diffusion.x0_smoothing_slow",
            self.x0_smoothing_slow,
            "must be in 0..=100 frames (0 = the same as diffusion.x0_smoothing)",
        )?;
        ensure(
            self.x0_dct_bases <= 10_000,
            "diffusion.x0_dct_bases",
            self.x0_dct_bases,
            "must be in 0..=10000 (0 = off; a window of at most this many frames is unchanged)",
        )?;
        Ok(Diffusion::new(self.clone()))
    }

    /// `alpha_bar` of the schedule before the beta cap, one per step.
    fn alpha_bar_uncapped(&self) -> Vec<f64> {
        let n = self.steps;
        match self.schedule {
            Schedule::Cosine => {
                let s = self.cosine_offset;
                let f = |t: f64| {
                    (((t / n as f64) + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2)
                        .cos()
                        .powi(2)
                };
                (0..n).map(|i| f(i as f64 + 1.0) / f(0.0)).collect()
            }
            Schedule::Karras => {
                let inv = 1.0 / self.rho;
                let (lo, hi) = (self.sigma_min.powf(inv), self.sigma_max.powf(inv));
                (0..n)
                    .map(|i| {
                        let frac = if n == 1 {
                            1.0
                        } else {
                            i as f64 / (n - 1) as f64
                        };
                        let sigma = (lo + frac * (hi - lo)).powf(self.rho);
                        1.0 / (1.0 + sigma * sigma)
                    })
                    .collect()
            }
        }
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
    smoother: Option<FrameSmoother>,
    /// With `x0_smoothing_slow`: its smoother and the motion layout's slow-column mask
    /// (made once: [`SlowColumns::mask`] reads the rig).
    slow: Option<(FrameSmoother, Vec<f32>)>,
    band_limit: Option<BandLimit>,
}

impl Diffusion {
    fn new(config: DiffusionConfig) -> Self {
        let n = config.steps;
        let uncapped = config.alpha_bar_uncapped();
        let betas: Vec<f64> = (0..n)
            .map(|i| {
                let prev = if i == 0 { 1.0 } else { uncapped[i - 1] };
                (1.0 - uncapped[i] / prev).min(config.max_beta)
            })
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
            smoother: (config.x0_smoothing > 0.0).then(|| FrameSmoother::new(config.x0_smoothing)),
            slow: (config.x0_smoothing_slow > 0.0).then(|| {
                (
                    FrameSmoother::new(config.x0_smoothing_slow),
                    SlowColumns::mask(MOTION_DIM),
                )
            }),
            band_limit: (config.x0_dct_bases > 0).then(|| BandLimit::new(config.x0_dct_bases)),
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

    /// The x0 estimate from the network's output at per-sample steps `t`: with
    /// [`DiffusionConfig::precondition`] `sqrt(alpha_bar_t) x_t + sqrt(1 - alpha_bar_t) output`,
    /// otherwise the output itself; then, with [`DiffusionConfig::x0_dct_bases`], projected
    /// onto the low DCT bases along the frames. The trainer's objectives and [`Diffusion::p_step`]
    /// both read the network through it, so training and sampling see the same x0.
    ///
    /// # Shapes
    /// - x_t, output: `[batch, frames, features]`
    /// - t: `[batch]`
    /// - result: `[batch, frames, features]`
    pub fn x0_from_output(
        &self,
        x_t: Tensor<3>,
        output: Tensor<3>,
        t: Tensor<1, Int>,
    ) -> Tensor<3> {
        let x0 = if self.config.precondition {
            let skip = Self::gather(&self.sqrt_alpha_bar, t.clone());
            let out = Self::gather(&self.sqrt_one_minus_alpha_bar, t);
            x_t * skip + output * out
        } else {
            output
        };
        match &self.band_limit {
            Some(p) => p.apply(x0),
            None => x0,
        }
    }

    /// [`Diffusion::x0_from_output`] at one step `t` for the whole batch.
    fn x0_at(&self, x_t: Tensor<3>, output: Tensor<3>, t: usize) -> Tensor<3> {
        let x0 = if self.config.precondition {
            x_t.mul_scalar(self.sqrt_alpha_bar[t])
                + output.mul_scalar(self.sqrt_one_minus_alpha_bar[t])
        } else {
            output
        };
        match &self.band_limit {
            Some(p) => p.apply(x0),
            None => x0,
        }
    }

    /// One ancestral step from `x_t` to `x_{t-1}` given the network's output at step `t`
    /// (the predicted x0 unless [`DiffusionConfig::precondition`]; read through
    /// [`Diffusion::x0_from_output`]): the posterior mean plus `sqrt(beta_tilde_t) * noise`.
    /// The last step (t = 0) adds no noise whatever `noise` holds: its posterior mean is x0
    /// (`coef1 = 1`, `coef2 = 0`), so the sample is the final x0 estimate itself.
    ///
    /// # Shapes
    /// - x_t, output, noise: `[batch, frames, features]`
    /// - output: `[batch, frames, features]`
    ///
    /// With [`DiffusionConfig::x0_smoothing`] the x0 estimate is then smoothed along the
    /// frames ([`Diffusion::smooth_x0`]), so the sample at t = 0 is the smoothed estimate.
    pub fn p_step(
        &self,
        x_t: Tensor<3>,
        output: Tensor<3>,
        t: usize,
        noise: Tensor<3>,
    ) -> Tensor<3> {
        let x0 = self.smooth_x0(self.x0_at(x_t.clone(), output, t));
        if t == 0 {
            return x0;
        }
        x0.mul_scalar(self.posterior_mean_coef1[t])
            + x_t.mul_scalar(self.posterior_mean_coef2[t])
            + noise.mul_scalar(self.posterior_std[t])
    }

    /// The sampler's x0 projection: the local quadratic fit along the frames (dim 1) with
    /// [`DiffusionConfig::x0_smoothing`] frames of Gaussian weight, and with
    /// [`DiffusionConfig::x0_smoothing_slow`] on the slow columns ([`SlowColumns`]) when that
    /// is set; unchanged when both are 0.
    ///
    /// # Shapes
    /// - x0, output: `[batch, frames, features]`
    pub fn smooth_x0(&self, x0: Tensor<3>) -> Tensor<3> {
        let fast = |x: Tensor<3>| match &self.smoother {
            Some(s) => s.apply(x),
            None => x,
        };
        let Some((slow, mask)) = &self.slow else {
            return fast(x0);
        };
        let features = x0.dims()[2];
        // Any width but the motion layout's is the trajectory model's: every column is slow.
        if features != MOTION_DIM {
            return slow.apply(x0);
        }
        let mask = Tensor::<3>::from_data(
            burn::tensor::TensorData::new(mask.clone(), [1, 1, features]),
            &x0.device(),
        );
        let fast = fast(x0.clone());
        let slowed = slow.apply(x0);
        fast.clone() + (slowed - fast) * mask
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
mod tests;
