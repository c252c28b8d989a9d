//! Shapes of every forward and ablation, partner masking, and classifier-free guidance.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use dyad_model::{ConditionTokens, MotionDenoiserConfig, noise};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{bools, max_abs_diff, random_conditions, tiny_config, values};

#[test]
fn forward_shapes_and_token_counts_for_every_ablation() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let base = tiny_config();
    let variants = [
        (base.clone(), 1 + 3 + 3 + 3 * 4 + 4),
        (
            MotionDenoiserConfig {
                partner_motion: false,
                ..base.clone()
            },
            1 + 3 + 3 * 4 + 4,
        ),
        (
            MotionDenoiserConfig {
                trajectory: false,
                ..base.clone()
            },
            1 + 6 + 2 * 4 + 4,
        ),
        (
            MotionDenoiserConfig {
                partner_speech: false,
                ..base.clone()
            },
            1 + 6 + 2 * 4 + 4,
        ),
        (
            MotionDenoiserConfig {
                condition_tokens: ConditionTokens::Merged,
                ..base.clone()
            },
            1 + 3 + 4 + 4,
        ),
    ];
    let mut params = vec![];
    for (config, tokens) in variants {
        assert_eq!(config.tokens_per_sample(), tokens, "{config:?}");
        let model = config.init(&device).unwrap();
        let c = random_conditions(&mut rng, &config, 3, &device);
        let x_t = noise::gaussian(&mut rng, [3, 4, 395], &device);
        let t = noise::timesteps(&mut rng, 3, 8, &device);
        assert_eq!(
            model.forward(x_t.clone(), t.clone(), &c).unwrap().dims(),
            [3, 4, 395]
        );
        assert_eq!(
            model.forward_guided(x_t, t, &c, 2.5).unwrap().dims(),
            [3, 4, 395]
        );
        params.push(model.num_params());
        println!("{}", model.summary());
    }
    // Removing a group removes its parameters.
    assert!(params[1] < params[0] && params[2] < params[0] && params[3] < params[0]);
    // The paper network: 201 tokens (issue 5).
    assert_eq!(MotionDenoiserConfig::default().tokens_per_sample(), 201);
}

#[test]
fn wrong_input_shapes_are_errors_naming_the_input() {
    let device = Device::flex();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let config = tiny_config();
    let model = config.init(&device).unwrap();
    let mut c = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    c.speech = Tensor::zeros([2, 4, 28], &device);
    let err = model
        .forward(x_t.clone(), t.clone(), &c)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`speech`") && err.contains("[2, 4, 28]"),
        "{err}"
    );
    let c = random_conditions(&mut rng, &config, 2, &device);
    let err = model
        .forward(x_t.narrow(1, 0, 3), t, &c)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`x_t`"), "{err}");
    let bad = MotionDenoiserConfig {
        future_frames: 0,
        ..tiny_config()
    };
    assert!(
        bad.init(&device)
            .unwrap_err()
            .to_string()
            .contains("future_frames")
    );
}

#[test]
fn masked_partner_inputs_do_not_reach_the_output_and_unmasked_ones_do() {
    let device = Device::flex();
    for tokens in [ConditionTokens::Separate, ConditionTokens::Merged] {
        let config = MotionDenoiserConfig {
            condition_tokens: tokens,
            ..tiny_config()
        };
        let model = config.init(&device).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut c = random_conditions(&mut rng, &config, 2, &device);
        let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
        let t = noise::timesteps(&mut rng, 2, 8, &device);
        // Sample 0 masked, sample 1 not.
        c.partner_masked = Some(bools(&[true, false], &device));
        let before = values(model.forward(x_t.clone(), t.clone(), &c).unwrap());
        let mut changed = c.clone();
        changed.partner_motion = noise::gaussian(&mut rng, [2, 3, 395], &device);
        changed.partner_speech = noise::gaussian(&mut rng, [2, 4, 29], &device);
        let after = values(model.forward(x_t, t, &changed).unwrap());
        let half = before.len() / 2;
        assert_eq!(
            &before[..half],
            &after[..half],
            "{tokens:?}: masked sample changed"
        );
        let diff = max_abs_diff(&before[half..], &after[half..]);
        assert!(
            diff > 1e-3,
            "{tokens:?}: unmasked sample did not react ({diff})"
        );
    }
}

#[test]
fn guidance_with_gamma_one_equals_the_conditional_pass_and_other_gammas_follow_the_formula() {
    let device = Device::flex();
    let config = tiny_config();
    let model = config.init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let c = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 4, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let conditional = values(model.forward(x_t.clone(), t.clone(), &c).unwrap());
    let mut masked = c.clone();
    masked.partner_masked = Some(bools(&[true, true], &device));
    let unconditional = values(model.forward(x_t.clone(), t.clone(), &masked).unwrap());

    // Through the doubled batch, gamma = 1 is the conditional pass (up to float summation order).
    let doubled = values(
        model
            .forward_doubled(x_t.clone(), t.clone(), &c, 1.0)
            .unwrap(),
    );
    assert!(max_abs_diff(&doubled, &conditional) < 1e-5);
    let shortcut = values(
        model
            .forward_guided(x_t.clone(), t.clone(), &c, 1.0)
            .unwrap(),
    );
    assert_eq!(shortcut, conditional);

    let gamma = 2.5;
    let guided = values(model.forward_guided(x_t, t, &c, gamma).unwrap());
    let formula: Vec<f32> = unconditional
        .iter()
        .zip(&conditional)
        .map(|(u, c)| u + gamma * (c - u))
        .collect();
    assert!(max_abs_diff(&guided, &formula) < 1e-4);
    assert!(
        max_abs_diff(&guided, &conditional) > 1e-3,
        "guidance had no effect"
    );
}

#[test]
fn root_from_trajectory_needs_the_trajectory_and_the_autoregressive_model() {
    let ok = MotionDenoiserConfig {
        root_from_trajectory: true,
        ..tiny_config()
    };
    ok.validate().unwrap();
    for bad in [
        MotionDenoiserConfig {
            trajectory: false,
            ..ok.clone()
        },
        MotionDenoiserConfig {
            architecture: dyad_model::MotionArchitecture::SequenceDual,
            ..ok.clone()
        },
    ] {
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("`root_from_trajectory`"), "{e}");
    }
}

#[test]
fn the_motion_skip_gate_starts_closed_adds_its_share_of_x_t_and_is_autoregressive_only() {
    // Issue 24 (`model.skip_gate`, `Backbone::gated`): x0 = readout + g(t) * x_t, g a
    // zero-initialised Linear of the step token.
    use burn::module::Param;
    use burn::tensor::TensorData;
    let device = Device::flex();
    let config = MotionDenoiserConfig {
        transformer: dyad_model::TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        token_vocab: 16,
        skip_gate: true,
        ..Default::default()
    };
    let gated = config.init(&device).unwrap();
    let mut plain = gated.clone();
    plain.skip = None;
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let c = crate::random_conditions(&mut rng, &config, 2, &device);
    let x_t = dyad_model::noise::gaussian(&mut rng, [2, 45, 395], &device);
    let t = dyad_model::noise::timesteps(&mut rng, 2, 8, &device);
    let readout = crate::values(plain.forward(x_t.clone(), t.clone(), &c).unwrap());
    assert_eq!(
        crate::values(gated.forward(x_t.clone(), t.clone(), &c).unwrap()),
        readout
    );
    let bias: Vec<f32> = (0..395).map(|k| (k % 5) as f32 * 0.25).collect();
    let mut open = gated.clone();
    open.skip.as_mut().unwrap().bias = Some(Param::from_tensor(Tensor::<1>::from_data(
        TensorData::new(bias.clone(), [395]),
        &device,
    )));
    let got = crate::values(open.forward(x_t.clone(), t, &c).unwrap());
    let x = crate::values(x_t);
    let want: Vec<f32> = (0..got.len())
        .map(|k| readout[k] + bias[k % 395] * x[k])
        .collect();
    assert!(
        crate::max_abs_diff(&got, &want) < 1e-4,
        "{}",
        crate::max_abs_diff(&got, &want)
    );
    assert_eq!(gated.num_params(), plain.num_params() + 16 * 395 + 395);
    // Not for the sequence baselines; and a stored config without the key has no gate.
    let err = MotionDenoiserConfig {
        architecture: dyad_model::MotionArchitecture::SequenceSingle,
        trajectory: false,
        partner_motion: false,
        partner_speech: false,
        ..config
    }
    .init(&device)
    .unwrap_err()
    .to_string();
    assert!(err.contains("skip_gate"), "{err}");
    let mut map = serde_json::to_value(MotionDenoiserConfig::default()).unwrap();
    map.as_object_mut().unwrap().remove("skip_gate");
    let read: MotionDenoiserConfig = serde_json::from_value(map).unwrap();
    assert!(!read.skip_gate);
}
