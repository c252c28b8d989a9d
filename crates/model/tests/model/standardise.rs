//! Standardised models and the own-speech null token (issue 12): the model-space round trip
//! is exact to 1e-6, a standardised model reads raw conditions, the speech mask removes every
//! trace of both voices while the partner's motion still counts, and a model without the null
//! token refuses a speech mask.

use burn::tensor::{Device, Tensor};
use dyad_data::dataset::{ClipData, FeatureStats, PersonTrack, Split};
use dyad_model::{MotionDenoiserConfig, noise};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{bools, max_abs_diff, random_conditions, tiny_config, values};

/// Statistics of a made-up training clip whose columns have very different scales (root
/// height ~0.9, log-mel ~-8, barely moving 6D entries).
fn stats() -> FeatureStats {
    let frames = 50;
    let motion = (0..frames * 395)
        .map(|i| {
            let (f, k) = (i / 395, i % 395);
            let wiggle = ((f * 31 + k * 7) % 13) as f32 / 13.0 - 0.5;
            match k {
                391 => 0.9 + 0.05 * wiggle,
                k if k % 6 == 0 => 1.0 + 0.001 * wiggle,
                _ => 0.3 * wiggle,
            }
        })
        .collect();
    let speech = (0..frames * 29)
        .map(|i| -8.0 + 3.0 * (((i * 11) % 17) as f32 / 17.0 - 0.5))
        .collect();
    let clip = ClipData {
        name: "t".into(),
        split: Split::Train,
        persons: vec![PersonTrack {
            motion,
            speech,
            trajectory: vec![0.0; frames * 8],
        }],
    };
    FeatureStats::from_clips(&[clip]).unwrap()
}

fn standardised_config() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        standardise: Some(stats()),
        speech_null: true,
        ..tiny_config()
    }
}

#[test]
fn the_model_space_round_trip_is_exact_to_1e6_and_raw_models_are_the_identity() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let model = standardised_config().init(&device).unwrap();
    let x = noise::gaussian(&mut rng, [2, 5, 395], &device);
    let inside = model.to_model_space(x.clone());
    assert!(max_abs_diff(&values(inside.clone()), &values(x.clone())) > 1.0);
    let back = model.from_model_space(inside);
    assert!(max_abs_diff(&values(back), &values(x.clone())) <= 1e-6);
    let raw = tiny_config().init(&device).unwrap();
    assert_eq!(values(raw.to_model_space(x.clone())), values(x.clone()));
    assert_eq!(values(raw.from_model_space(x.clone())), values(x));
}

#[test]
fn the_speech_mask_removes_both_voices_and_keeps_the_partners_motion() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let config = standardised_config();
    let model = config.init(&device).unwrap();
    let mut a = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let heard = values(model.forward(x_t.clone(), t.clone(), &a).unwrap());
    a.speech_masked = Some(bools(&[true, false], &device));
    let muted = values(model.forward(x_t.clone(), t.clone(), &a).unwrap());
    let mut b = a.clone();
    b.speech = noise::gaussian(&mut rng, [2, 4, 29], &device).mul_scalar(5.0);
    b.partner_speech = noise::gaussian(&mut rng, [2, 4, 29], &device).add_scalar(-3.0);
    let other_voices = values(model.forward(x_t.clone(), t.clone(), &b).unwrap());
    let n = 4 * 395;
    assert_eq!(
        muted[..n],
        other_voices[..n],
        "sample 0 hears neither voice"
    );
    assert_ne!(muted[n..], other_voices[n..], "sample 1 still hears both");
    assert_eq!(muted[n..], heard[n..], "the mask is per sample");
    assert_ne!(muted[..n], heard[..n]);
    let mut c = b.clone();
    c.partner_motion = noise::gaussian(&mut rng, [2, 3, 395], &device);
    let other_partner = values(model.forward(x_t, t, &c).unwrap());
    assert_ne!(
        other_partner[..n],
        muted[..n],
        "the partner's motion still counts"
    );
}

#[test]
fn a_speech_mask_needs_the_null_token() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let config = tiny_config();
    let model = config.init(&device).unwrap();
    assert!(!model.has_speech_null());
    let mut c = random_conditions(&mut rng, &config, 1, &device);
    c.speech_masked = Some(bools(&[true], &device));
    let x_t: Tensor<3> = noise::gaussian(&mut rng, [1, 4, 395], &device);
    let err = model
        .forward(x_t, noise::timesteps(&mut rng, 1, 8, &device), &c)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no null token for its own speech"), "{err}");
}
