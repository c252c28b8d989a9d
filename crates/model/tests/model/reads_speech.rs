//! With `aligned_speech` the motion denoiser learns motion that only its speech rows explain
//! (issue 24: the trained benchmark models did not read their speech, `docs/training.md`,
//! "The speech is not read").
//!
//! Measured with this test's set-up (2026-12-22): with the speech only as condition tokens
//! (the paper's separate tokens) the noisy-step error stays at the zero predictor's after 400
//! steps at 10 future frames (0.997 against 0.905) and after 600 at 45 (0.934 against 0.955):
//! each `x_t` row has to find its frame's speech token by the sinusoidal positions alone.
//! With the speech also added to the `x_t` row of its frame: 0.014 after 400 steps at 10
//! frames, 0.0025 after 600 at 45.
//!
//! Every training batch is fresh: random conditions, and an x0 whose every frame is a fixed
//! linear map of the own speech row of the same frame (the other conditions say nothing
//! about it). After training, on a held-out batch at the noisy steps (where `x_t` tells
//! little), the x0 error must be far below the error of predicting zero, and it must rise
//! when the speech rows are shuffled across the batch.

use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use dyad_model::{
    Diffusion, DiffusionConfig, MotionConditions, MotionDenoiser, MotionDenoiserConfig,
    TransformerConfig, noise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::random_conditions;

const BATCH: usize = 16;
const STEPS: usize = 400;
const LR: f64 = 2e-3;
/// Motion columns the speech drives (the rest of x0 is zero).
const DRIVEN: usize = 16;

/// x0 `[batch, F, 395]`: the first [`DRIVEN`] columns `speech[.., ..28] map`, the rest 0.
fn target(speech: &Tensor<3>, map: &Tensor<2>) -> Tensor<3> {
    let [b, f, _] = speech.dims();
    let driven = speech
        .clone()
        .narrow(2, 0, 28)
        .reshape([b * f, 28])
        .matmul(map.clone())
        .reshape([b, f, DRIVEN]);
    Tensor::cat(
        vec![
            driven,
            Tensor::zeros([b, f, 395 - DRIVEN], &speech.device()),
        ],
        2,
    )
}

/// Mean x0 error of the driven columns over the noisiest steps, with fixed noise.
fn noisy_error(
    model: &MotionDenoiser,
    diffusion: &Diffusion,
    x0: &Tensor<3>,
    c: &MotionConditions,
) -> f32 {
    let device = x0.device();
    let mut rng = ChaCha8Rng::seed_from_u64(100);
    let steps = diffusion.steps();
    let mut total = 0.0;
    for t in steps - 3..steps {
        let eps = noise::gaussian(&mut rng, x0.dims(), &device);
        let tt = noise::constant_timestep(t, x0.dims()[0], &device);
        let x_t = diffusion.q_sample(x0.clone(), tt.clone(), eps);
        let pred = model.forward(x_t, tt, c).unwrap();
        let err = (pred - x0.clone()).narrow(2, 0, DRIVEN);
        total += err.square().mean().into_scalar::<f32>();
    }
    total / 3.0
}

#[test]
fn the_denoiser_learns_motion_that_only_its_speech_explains() {
    let plain = Device::flex();
    plain.seed(2);
    let device = plain.clone().autodiff();
    let config = MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 64,
            n_heads: 2,
            n_layers: 2,
            d_ff: 128,
            dropout: 0.0,
        },
        past_frames: 4,
        future_frames: 10,
        aligned_speech: true,
        ..Default::default()
    };
    let diffusion = DiffusionConfig::default().init().unwrap();
    let mut model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let map = noise::gaussian(&mut rng, [28, DRIVEN], &plain).div_scalar(28f32.sqrt());
    let mut optim = AdamWConfig::new().with_weight_decay(0.0).init();
    for _ in 0..STEPS {
        let c = random_conditions(&mut rng, &config, BATCH, &device);
        let x0 = target(&c.speech, &map.clone().autodiff());
        let t = noise::timesteps(&mut rng, BATCH, diffusion.steps(), &device);
        let eps = noise::gaussian(&mut rng, x0.dims(), &device);
        let x_t = diffusion.q_sample(x0.clone(), t.clone(), eps);
        let loss = (model.forward(x_t, t, &c).unwrap() - x0).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(LR, model, grads);
    }
    let model = model.valid();
    let c = random_conditions(&mut rng, &config, BATCH, &plain);
    let x0 = target(&c.speech, &map);
    let zero = x0
        .clone()
        .narrow(2, 0, DRIVEN)
        .square()
        .mean()
        .into_scalar::<f32>();
    let read = noisy_error(&model, &diffusion, &x0, &c);
    // The same motion, each sample given another sample's speech.
    let order: Vec<i64> = (0..BATCH as i64).map(|i| (i + 1) % BATCH as i64).collect();
    let order = Tensor::from_data(TensorData::new(order, [BATCH]), &plain);
    let shuffled = MotionConditions {
        speech: c.speech.clone().select(0, order),
        ..c.clone()
    };
    let wrong = noisy_error(&model, &diffusion, &x0, &shuffled);
    println!("noisy-step x0 error: {read} with the speech, {wrong} shuffled, {zero} for zero");
    assert!(
        read < 0.3 * zero,
        "the speech is not read: {read} against {zero}"
    );
    assert!(
        wrong > 2.0 * read,
        "shuffled speech errs as little: {wrong} against {read}"
    );
}
