//! A tiny denoiser learns a fixed small batch (x0 loss falls 100x), and sampling from it with
//! the same conditions reproduces the batch: the training path (q_sample, forward, backward,
//! AdamW) and the sampling path (ancestral steps on `valid()`) fit together.
//!
//! One future frame: every `x_t` token's target is then named by its sample's conditions. With
//! several future frames, the two noisiest steps (alpha_bar 0.037 and 3.7e-5, `x_t` almost pure
//! noise) must tell the frames apart through their sinusoidal positions alone, which this tiny
//! model learns about ten times more slowly (measured: F = 2 stalled at a 35x fall after 300
//! steps, all of the remaining error at t = 6, 7) than a CPU test can afford.
//!
//! Parameter init draws from the backend's global RNG, which parallel tests share, so the
//! init differs from run to run; the fixed 150-step schedule leaves a wide margin (measured:
//! x0 loss falls 4000-6000x, sample MSE about 7e-5 against the 1e-2 bound).

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use dyad_model::{
    Diffusion, DiffusionConfig, MotionConditions, MotionDenoiser, MotionDenoiserConfig,
    TransformerConfig, noise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{random_conditions, values};

const BATCH: usize = 4;
/// Copies of the batch per optimiser step, each with its own steps and noise.
const COPIES: usize = 8;
const STEPS: usize = 150;
const PEAK_LR: f64 = 3e-3;
const WARMUP: usize = 30;

/// Mean x0 loss over every diffusion step, with fixed noise (a deterministic measurement).
fn x0_loss(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    x0: &Tensor<3>,
    c: &MotionConditions,
) -> f32 {
    let device = x0.device();
    let mut rng = ChaCha8Rng::seed_from_u64(100);
    let mut total = 0.0;
    for t in 0..diffusion.steps() {
        let eps = noise::gaussian(&mut rng, x0.dims(), &device);
        let steps = noise::constant_timestep(t, x0.dims()[0], &device);
        let x_t = diffusion.q_sample(x0.clone(), steps.clone(), eps);
        let pred = model.forward(x_t, steps, c).unwrap();
        total += (pred - x0.clone()).square().mean().into_scalar::<f32>();
    }
    total / diffusion.steps() as f32
}

/// Linear warm-up, then cosine decay to 0 (step counted from 1).
fn lr_at(step: usize) -> f64 {
    let warm = (step as f64 / WARMUP as f64).min(1.0);
    warm * PEAK_LR * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / STEPS as f64).cos())
}

fn repeat(c: &MotionConditions, n: usize) -> MotionConditions {
    let rep = |x: &Tensor<3>| Tensor::cat(vec![x.clone(); n], 0);
    MotionConditions {
        past_motion: rep(&c.past_motion),
        trajectory: rep(&c.trajectory),
        speech: rep(&c.speech),
        partner_motion: rep(&c.partner_motion),
        partner_speech: rep(&c.partner_speech),
        partner_masked: None,
        speech_masked: None,
    }
}

#[test]
fn tiny_denoiser_overfits_a_fixed_batch_and_sampling_reproduces_it() {
    let plain = Device::flex();
    plain.seed(1);
    let device = plain.clone().autodiff();
    let config = MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 64,
            n_heads: 4,
            n_layers: 2,
            d_ff: 128,
            dropout: 0.0,
        },
        past_frames: 2,
        future_frames: 1,
        ..Default::default()
    };
    let shape = [BATCH, config.future_frames, 395];
    let diffusion = DiffusionConfig::default().init().unwrap();
    let mut model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let c = random_conditions(&mut rng, &config, BATCH, &plain);
    let x0 = noise::gaussian(&mut rng, shape, &plain);

    let train_c = repeat(&c, COPIES);
    let train_x0 = Tensor::cat(vec![x0.clone(); COPIES], 0).autodiff();
    let rows = BATCH * COPIES;
    let initial = x0_loss(&model.valid(), &diffusion, &x0, &c);
    let mut optim = AdamWConfig::new()
        .with_epsilon(1e-8)
        .with_weight_decay(0.0)
        .init();
    for step in 1..=STEPS {
        let t = noise::timesteps(&mut rng, rows, diffusion.steps(), &device);
        let eps = noise::gaussian(&mut rng, [rows, config.future_frames, 395], &device);
        let x_t = diffusion.q_sample(train_x0.clone(), t.clone(), eps);
        let loss = (model.forward(x_t, t, &train_c).unwrap() - train_x0.clone())
            .square()
            .mean();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lr_at(step), model, grads);
    }
    let loss_now = x0_loss(&model.valid(), &diffusion, &x0, &c);
    println!("x0 loss {initial} -> {loss_now} after {STEPS} steps");
    assert!(
        loss_now * 100.0 <= initial,
        "x0 loss only fell from {initial} to {loss_now}"
    );

    let valid = model.valid();
    let mut sample_rng = ChaCha8Rng::seed_from_u64(7);
    let sample = diffusion
        .sample(shape, &mut sample_rng, &plain, |x_t, t| {
            valid.forward(x_t, t, &c)
        })
        .unwrap();
    let error = (sample - x0.clone()).square().mean().into_scalar::<f32>();
    let variance = values(x0.square()).iter().sum::<f32>() / (BATCH * 395) as f32;
    println!("sample MSE {error} (data mean square {variance})");
    assert!(
        error < 0.01 * variance,
        "sampling does not reproduce the batch: MSE {error}"
    );
}
