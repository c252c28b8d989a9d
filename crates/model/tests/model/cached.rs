//! Cacheable conditions (SPEC 4.1 "Option", issue 11): the cached inference path equals the
//! masked model's full-sequence forward over a whole guided window; the mask really cuts the
//! condition tokens off the step and `x_t` tokens; models without the option keep their
//! numbers and their checkpoints.

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use dyad_model::{
    ConditionTokens, DiffusionConfig, InferencePath, MotionDenoiser, MotionDenoiserConfig,
    TrajectoryModelConfig, TransformerConfig, noise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{bools, max_abs_diff, random_conditions, trajectory_window_conditions, values};

/// Real frame counts (201 tokens), a narrow encoder: the token layout is the paper's.
fn masked_config() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 32,
            n_heads: 4,
            n_layers: 2,
            d_ff: 64,
            dropout: 0.2,
        },
        token_vocab: 16,
        cacheable_conditions: true,
        ..Default::default()
    }
}

fn max_abs(x: &[f32]) -> f32 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Checks the bound `max |a - b| <= 1e-4 max |a|`.
fn assert_same(a: &[f32], b: &[f32], what: &str) {
    let (diff, scale) = (max_abs_diff(a, b), max_abs(a));
    assert!(scale > 0.0, "{what}: all zero");
    assert!(diff <= 1e-4 * scale, "{what}: {diff} vs max |x0| {scale}");
}

#[test]
fn cached_window_equals_the_masked_full_forward_at_every_step_with_guidance() {
    let device = Device::flex();
    for tokens in [ConditionTokens::Separate, ConditionTokens::Merged] {
        device.seed(11);
        // With the skip gate open (issue 24), so the cached path must add its share of x_t
        // as the full forward does, before the guidance.
        let config = MotionDenoiserConfig {
            condition_tokens: tokens,
            skip_gate: true,
            ..masked_config()
        };
        let mut model = config.init(&device).unwrap();
        model.skip.as_mut().unwrap().bias =
            Some(burn::module::Param::from_tensor(Tensor::<1>::from_data(
                TensorData::new(
                    (0..395).map(|k| (k % 7) as f32 / 7.0).collect::<Vec<f32>>(),
                    [395],
                ),
                &device,
            )));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Persons A and B; B's partner is additionally masked by the caller.
        let mut c = random_conditions(&mut rng, &config, 2, &device);
        c.partner_masked = Some(bools(&[false, true], &device));
        let gamma = 2.5;
        let diffusion = DiffusionConfig::default().init().unwrap();
        let mut cached = model.predictor(&c, gamma).unwrap();
        assert_eq!(cached.path(), InferencePath::Cached);

        // The full forward drives the sampler; the cached path must agree at every step.
        let mut steps = 0;
        let full_sample = diffusion
            .sample(
                [2, 45, 395],
                &mut ChaCha8Rng::seed_from_u64(4),
                &device,
                |x_t, t| {
                    let full = model.forward_guided(x_t.clone(), t.clone(), &c, gamma)?;
                    let fast = cached.predict(x_t, t)?;
                    let full_values = values(full.clone());
                    assert_same(
                        &full_values,
                        &values(fast),
                        &format!("{tokens:?} step {steps}"),
                    );
                    steps += 1;
                    Ok(full)
                },
            )
            .unwrap();
        assert_eq!(steps, 8);
        // And the whole window sampled on the cached path alone.
        let mut cached = model.predictor(&c, gamma).unwrap();
        let cached_sample = diffusion
            .sample(
                [2, 45, 395],
                &mut ChaCha8Rng::seed_from_u64(4),
                &device,
                |x_t, t| cached.predict(x_t, t),
            )
            .unwrap();
        assert_same(
            &values(full_sample),
            &values(cached_sample),
            &format!("{tokens:?} window"),
        );
    }
}

#[test]
fn the_mask_makes_condition_states_independent_of_the_noisy_tokens() {
    let device = Device::flex();
    device.seed(12);
    let masked = masked_config().init(&device).unwrap();
    // The same parameters without the mask.
    let mut unmasked = masked.clone();
    unmasked.config.cacheable_conditions = false;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let c = random_conditions(&mut rng, &masked.config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 45, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    // Perturb one x_t token (frame 7 of sample 1).
    let bump = Tensor::<3>::zeros([2, 45, 395], &device)
        .slice_assign([1..2, 7..8, 0..395], Tensor::ones([1, 1, 395], &device));
    let n = masked.config.tokens_per_sample();
    let conditions = 1..n - 45;
    let states = |model: &MotionDenoiser, x_t: Tensor<3>| {
        let encoded = model.encode(x_t, t.clone(), &c).unwrap();
        assert_eq!(encoded.dims(), [2, n, 32]);
        let condition_rows = encoded.clone().narrow(1, 1, conditions.len());
        (
            values(condition_rows),
            values(encoded.narrow(1, n - 45, 45)),
        )
    };
    let (before, noisy_before) = states(&unmasked, x_t.clone());
    let (after, noisy_after) = states(&unmasked, x_t.clone() + bump.clone());
    assert!(
        max_abs_diff(&before, &after) > 1e-3,
        "without the mask the condition states react to x_t"
    );
    let (before, noisy_before_masked) = states(&masked, x_t.clone());
    let (after, noisy_after_masked) = states(&masked, x_t + bump);
    assert_eq!(before, after, "with the mask they do not move at all");
    // The noisy tokens still see the perturbation either way.
    assert!(max_abs_diff(&noisy_before, &noisy_after) > 1e-3);
    assert!(max_abs_diff(&noisy_before_masked, &noisy_after_masked) > 1e-3);
}

#[test]
fn without_the_option_the_predictor_is_forward_guided_and_refuses_the_cache() {
    let device = Device::flex();
    device.seed(13);
    let config = MotionDenoiserConfig {
        cacheable_conditions: false,
        ..masked_config()
    };
    let model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let c = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 45, 395], &device);
    let t = noise::constant_timestep(5, 2, &device);
    for gamma in [1.0, 2.0] {
        let mut predictor = model.predictor(&c, gamma).unwrap();
        assert_eq!(predictor.path(), InferencePath::Full);
        let want = values(
            model
                .forward_guided(x_t.clone(), t.clone(), &c, gamma)
                .unwrap(),
        );
        assert_eq!(
            values(predictor.predict(x_t.clone(), t.clone()).unwrap()),
            want
        );
    }
    let err = model
        .predictor_on(&c, 2.0, InferencePath::Cached)
        .unwrap_err()
        .to_string();
    assert!(err.contains("cacheable_conditions"), "{err}");
    // A masked model may still run the full path, and it gives the cached numbers, with and
    // without the doubled guidance batch.
    let mut masked = model.clone();
    masked.config.cacheable_conditions = true;
    for gamma in [1.0, 2.0] {
        let full = values(
            masked
                .predictor_on(&c, gamma, InferencePath::Full)
                .unwrap()
                .predict(x_t.clone(), t.clone())
                .unwrap(),
        );
        let mut predictor = masked.predictor(&c, gamma).unwrap();
        assert_eq!(predictor.path(), InferencePath::Cached);
        let cached = values(predictor.predict(x_t.clone(), t.clone()).unwrap());
        assert_same(
            &full,
            &cached,
            &format!("masked full vs cached, gamma {gamma}"),
        );
    }
    // Wrong shapes are errors naming the input on the cached path too.
    let err = masked
        .predictor(&c, 2.0)
        .unwrap()
        .predict(
            Tensor::zeros([3, 45, 395], &device),
            noise::constant_timestep(0, 3, &device),
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("`x_t`"), "{err}");
}

#[test]
fn an_unmasked_checkpoint_loads_into_a_masked_model_and_configs_default_to_off() {
    let device = Device::flex();
    device.seed(14);
    let unmasked = MotionDenoiserConfig {
        cacheable_conditions: false,
        ..masked_config()
    }
    .init(&device)
    .unwrap();
    device.seed(15);
    let masked = masked_config().init(&device).unwrap();
    let loaded = masked.load_record(unmasked.clone().into_record());
    assert!(loaded.config.cacheable_conditions);
    let a = values(loaded.backbone.output.weight.val());
    let b = values(unmasked.backbone.output.weight.val());
    assert_eq!(a, b, "the mask adds and removes no parameter");
    assert_eq!(loaded.num_params(), unmasked.num_params());

    // Configs written before the option existed load with it off.
    let old: MotionDenoiserConfig = toml::from_str("partner_motion = true").unwrap();
    assert!(!old.cacheable_conditions);
    let old: TrajectoryModelConfig = toml::from_str("past_frames = 10").unwrap();
    assert!(!old.cacheable_conditions);
    let json = serde_json::to_string(&MotionDenoiserConfig::default()).unwrap();
    let json = json.replace(",\"cacheable_conditions\":false", "");
    assert!(!json.contains("cacheable"), "{json}");
    let old: MotionDenoiserConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(old, MotionDenoiserConfig::default());
    let on: MotionDenoiserConfig = toml::from_str("cacheable_conditions = true").unwrap();
    assert!(on.cacheable_conditions);
}

#[test]
fn cached_trajectory_window_equals_the_masked_full_forward() {
    let device = Device::flex();
    device.seed(16);
    let config = TrajectoryModelConfig {
        transformer: TransformerConfig {
            d_model: 32,
            n_heads: 4,
            n_layers: 2,
            d_ff: 64,
            dropout: 0.1,
        },
        token_vocab: 16,
        cacheable_conditions: true,
        skip_gate: true,
        ..Default::default()
    };
    let mut model = config.init(&device).unwrap();
    // A gate away from its zero start, so both paths must add their share of x_t.
    let gate = model.skip.as_mut().unwrap();
    gate.bias = Some(burn::module::Param::from_tensor(Tensor::<1>::from_data(
        TensorData::new((0..16).map(|k| 0.1 * k as f32).collect::<Vec<f32>>(), [16]),
        &device,
    )));
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let c =
        trajectory_window_conditions(&mut rng, &[4.0, 4.0], &[false, true, true, false], &device);
    let mut cached = model.predictor(&c).unwrap();
    assert_eq!(cached.path(), InferencePath::Cached);
    let diffusion = DiffusionConfig::default().init().unwrap();
    let mut steps = 0;
    diffusion
        .sample(
            [2, 45, 16],
            &mut ChaCha8Rng::seed_from_u64(8),
            &device,
            |x_t: Tensor<3>, t: Tensor<1, Int>| {
                let full = model.forward(x_t.clone(), t.clone(), &c)?;
                let fast = cached.predict(x_t, t)?;
                assert_same(
                    &values(full.clone()),
                    &values(fast),
                    &format!("step {steps}"),
                );
                steps += 1;
                Ok(full)
            },
        )
        .unwrap();
    assert_eq!(steps, 8);
    // Without the option the same parameters give other numbers, and no cache.
    let mut unmasked = model.clone();
    unmasked.config.cacheable_conditions = false;
    assert!(unmasked.predictor_on(&c, InferencePath::Cached).is_err());
    let x_t = noise::gaussian(&mut rng, [2, 45, 16], &device);
    let t = noise::constant_timestep(3, 2, &device);
    let a = values(unmasked.forward(x_t.clone(), t.clone(), &c).unwrap());
    let b = values(model.forward(x_t, t, &c).unwrap());
    assert!(max_abs_diff(&a, &b) > 1e-4);
}
