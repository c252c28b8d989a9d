//! Guidance over the own speech (`dyad_model::guidance`, `inference.speech_guidance`):
//! `x0 = G(c) + (gamma - 1) (G(c) - G(partner null)) + (gamma_s - 1) (G(c) - G(audio off))`.

use burn::tensor::Device;
use dyad_model::predictor::InferencePath;
use dyad_model::{MotionDenoiserConfig, noise};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{bools, max_abs_diff, random_conditions, tiny_config, values};

fn with_speech_null() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        speech_null: true,
        ..tiny_config()
    }
}

#[test]
fn speech_guidance_follows_the_formula_alone_and_beside_the_partner_guidance() {
    let device = Device::flex();
    let config = with_speech_null();
    let model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let c = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let pass = |c: &dyad_model::MotionConditions| {
        values(model.forward(x_t.clone(), t.clone(), c).unwrap())
    };
    let conditional = pass(&c);
    let mut partner_off = c.clone();
    partner_off.partner_masked = Some(bools(&[true, true], &device));
    let partner_off = pass(&partner_off);
    let mut audio_off = c.clone();
    audio_off.speech_masked = Some(bools(&[true, true], &device));
    let audio_off = pass(&audio_off);
    assert!(
        max_abs_diff(&conditional, &audio_off) > 1e-3,
        "the null token changes nothing"
    );

    let guided = |gamma: f32, speech: f32| {
        values(
            model
                .forward_speech_guided(x_t.clone(), t.clone(), &c, gamma, speech)
                .unwrap(),
        )
    };
    // 1 is exactly the partner guidance (the same code path).
    assert_eq!(
        guided(2.0, 1.0),
        values(
            model
                .forward_guided(x_t.clone(), t.clone(), &c, 2.0)
                .unwrap()
        )
    );
    for (gamma, speech) in [(1.0, 2.5), (2.0, 3.0), (0.5, 0.0)] {
        let want: Vec<f32> = (0..conditional.len())
            .map(|k| {
                let g = conditional[k];
                g + (gamma - 1.0) * (g - partner_off[k]) + (speech - 1.0) * (g - audio_off[k])
            })
            .collect();
        let got = guided(gamma, speech);
        assert!(
            max_abs_diff(&got, &want) < 1e-4,
            "gamma {gamma}, speech {speech}: {}",
            max_abs_diff(&got, &want)
        );
    }
    // The predictor runs the same formula.
    let mut predictor = model
        .predictor(&c, 2.0)
        .unwrap()
        .with_speech_guidance(3.0)
        .unwrap();
    let predicted = values(predictor.predict(x_t.clone(), t.clone()).unwrap());
    assert!(max_abs_diff(&predicted, &guided(2.0, 3.0)) < 1e-5);
}

#[test]
fn speech_guidance_needs_the_null_token_and_the_full_path() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let plain = tiny_config();
    let model = plain.init(&device).unwrap();
    let c = random_conditions(&mut rng, &plain, 1, &device);
    let x_t = noise::gaussian(&mut rng, [1, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 1, 8, &device);
    let err = model
        .forward_speech_guided(x_t, t, &c, 1.0, 2.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("speech_mask_probability"), "{err}");
    let guided = |model: &dyad_model::MotionDenoiser, c: &dyad_model::MotionConditions| {
        model
            .predictor(c, 1.0)
            .unwrap()
            .with_speech_guidance(2.0)
            .err()
            .unwrap()
            .to_string()
    };
    let err = guided(&model, &c);
    assert!(err.contains("speech_guidance"), "{err}");
    // 1 is always fine.
    model
        .predictor(&c, 1.0)
        .unwrap()
        .with_speech_guidance(1.0)
        .unwrap();
    // The condition cache holds no audio-off pass.
    let cacheable = MotionDenoiserConfig {
        cacheable_conditions: true,
        ..with_speech_null()
    };
    let model = cacheable.init(&device).unwrap();
    let c = random_conditions(&mut rng, &cacheable, 1, &device);
    assert_eq!(model.inference_path(), InferencePath::Cached);
    let err = guided(&model, &c);
    assert!(err.contains("full inference path"), "{err}");
}
