//! The trajectory model: shapes, target masking, gradients, and the loss.

use burn::module::Module;
use burn::tensor::{Bool, Device, Tensor, TensorData};
use dyad_model::{
    TrajectoryConditions, TrajectoryModelConfig, TransformerConfig, noise, trajectory_loss,
};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::losses::DeadParameters;
use crate::{max_abs_diff, values};

fn tiny() -> TrajectoryModelConfig {
    TrajectoryModelConfig {
        transformer: TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        past_frames: 3,
        future_frames: 5,
        token_vocab: 16,
        cacheable_conditions: false,
        anchor: true,
        standardise: None,
        skip_gate: false,
        dct_bases: 0,
    }
}

fn conditions(rng: &mut impl Rng, batch: usize, device: &Device) -> TrajectoryConditions {
    TrajectoryConditions {
        past: [
            noise::gaussian(rng, [batch, 3, 8], device),
            noise::gaussian(rng, [batch, 3, 8], device),
        ],
        speech: [
            noise::gaussian(rng, [batch, 5, 29], device),
            noise::gaussian(rng, [batch, 5, 29], device),
        ],
        activity: Tensor::from_data(TensorData::new(vec![2.5f32; batch], [batch]), device),
        target: noise::gaussian(rng, [batch, 2, 2], device),
        target_masked: None,
        anchor: Some([
            noise::gaussian(rng, [batch, 1, 8], device),
            noise::gaussian(rng, [batch, 1, 8], device),
        ]),
    }
}

#[test]
fn forward_shape_tokens_and_shape_errors() {
    let device = Device::flex();
    let config = tiny();
    // step, 2 x 3 past, 2 x 5 speech, activity + 2 targets, 2 anchors, 5 x_t.
    assert_eq!(config.tokens_per_sample(), 1 + 6 + 10 + 3 + 2 + 5);
    let model = config.init(&device).unwrap();
    println!("{}", model.summary());
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let mut c = conditions(&mut rng, 3, &device);
    let x_t = noise::gaussian(&mut rng, [3, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 3, 8, &device);
    assert_eq!(
        model.forward(x_t.clone(), t.clone(), &c).unwrap().dims(),
        [3, 5, 16]
    );
    let mut no_anchor = c.clone();
    no_anchor.anchor = None;
    let err = model
        .forward(x_t.clone(), t.clone(), &no_anchor)
        .unwrap_err()
        .to_string();
    assert!(err.contains("trajectory.anchor"), "{err}");
    c.target = Tensor::<2>::zeros([3, 2], &device).unsqueeze_dim(2);
    let err = model.forward(x_t, t, &c).unwrap_err().to_string();
    assert!(err.contains("`target`"), "{err}");
}

#[test]
fn the_anchor_reaches_the_output_and_a_model_without_it_ignores_it() {
    // Issue 23: the anchor (where each person's conversation started) is a condition group.
    let device = Device::flex();
    let model = tiny().init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let c = conditions(&mut rng, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let before = values(model.forward(x_t.clone(), t.clone(), &c).unwrap());
    let mut moved = c.clone();
    let anchor = c.anchor.clone().unwrap();
    moved.anchor = Some([anchor[0].clone().add_scalar(2.0), anchor[1].clone()]);
    let after = values(model.forward(x_t.clone(), t.clone(), &moved).unwrap());
    assert!(max_abs_diff(&before, &after) > 1e-4);
    // A model before issue 23 (no anchor groups; old checkpoints load as it) reads none.
    let old = TrajectoryModelConfig {
        anchor: false,
        ..tiny()
    };
    assert_eq!(old.tokens_per_sample(), 1 + 6 + 10 + 3 + 5);
    let old = old.init(&device).unwrap();
    assert!(!old.has_anchor());
    let with = values(old.forward(x_t.clone(), t.clone(), &c).unwrap());
    let mut none = c.clone();
    none.anchor = None;
    assert_eq!(values(old.forward(x_t, t, &none).unwrap()), with);
    // A stored config without the key is such a model.
    let json = serde_json::to_value(tiny()).unwrap();
    let mut map = json.as_object().unwrap().clone();
    map.remove("anchor");
    let read: TrajectoryModelConfig = serde_json::from_value(map.into()).unwrap();
    assert!(!read.anchor);
}

/// `(x - mean) / std` along the last axis, by hand.
fn by_hand(x: &Tensor<3>, mean: &[f32], std: &[f32]) -> Tensor<3> {
    let dims = x.dims();
    let w = dims[2];
    let v: Vec<f32> = values(x.clone())
        .iter()
        .enumerate()
        .map(|(k, v)| (v - mean[k % w]) / std[k % w])
        .collect();
    Tensor::from_data(TensorData::new(v, dims), &x.device())
}

#[test]
fn a_standardised_model_is_the_raw_model_on_standardised_conditions() {
    // Issue 24 (dyad_model::path_stats): with `standardise` the model maps its raw conditions
    // itself: each person's past and anchor by its own 8 path columns, the targets by the x / z
    // columns, the speech by the speech columns except the token index. Same weights, so the
    // outputs must be the raw model's on conditions standardised by hand.
    let device = Device::flex();
    let raw = tiny().init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut column = |n: usize, lo: f32, hi: f32| -> Vec<f32> {
        (0..n).map(|_| rng.random_range(lo..hi)).collect()
    };
    let stats = dyad_model::PathStats {
        rows: 10,
        path_mean: column(16, -1.0, 1.0),
        path_std: column(16, 0.2, 3.0),
        speech_mean: column(29, -1.0, 1.0),
        speech_std: column(29, 0.2, 3.0),
    };
    let config = TrajectoryModelConfig {
        standardise: Some(stats.clone()),
        ..tiny()
    };
    let model = config
        .init(&device)
        .unwrap()
        .load_record(raw.clone().into_record());
    assert!(model.is_standardised() && !raw.is_standardised());
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let c = conditions(&mut rng, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let person = |p: usize| {
        (
            &stats.path_mean[8 * p..8 * p + 8],
            &stats.path_std[8 * p..8 * p + 8],
        )
    };
    let (mut sm, mut ss) = (stats.speech_mean.clone(), stats.speech_std.clone());
    (sm[28], ss[28]) = (0.0, 1.0);
    let anchor = c.anchor.clone().unwrap();
    let target_mean = [
        stats.path_mean[0],
        stats.path_mean[1],
        stats.path_mean[8],
        stats.path_mean[9],
    ];
    let target_std = [
        stats.path_std[0],
        stats.path_std[1],
        stats.path_std[8],
        stats.path_std[9],
    ];
    let hand = TrajectoryConditions {
        past: [0, 1].map(|p| by_hand(&c.past[p], person(p).0, person(p).1)),
        speech: [0, 1].map(|p| by_hand(&c.speech[p], &sm, &ss)),
        target: by_hand(
            &c.target.clone().reshape([2, 1, 4]),
            &target_mean,
            &target_std,
        )
        .reshape([2, 2, 2]),
        anchor: Some([0, 1].map(|p| by_hand(&anchor[p], person(p).0, person(p).1))),
        ..c.clone()
    };
    let got = values(model.forward(x_t.clone(), t.clone(), &c).unwrap());
    let want = values(raw.forward(x_t.clone(), t.clone(), &hand).unwrap());
    assert!(
        max_abs_diff(&got, &want) < 1e-5,
        "{}",
        max_abs_diff(&got, &want)
    );
    // ... and not the raw model on the raw conditions.
    let plain = values(raw.forward(x_t.clone(), t, &c).unwrap());
    assert!(max_abs_diff(&got, &plain) > 1e-3);
    // Its diffusion space: the path columns standardised, and back.
    let z = model.to_model_space(x_t.clone());
    assert!(
        max_abs_diff(
            &values(z.clone()),
            &values(by_hand(&x_t, &stats.path_mean, &stats.path_std))
        ) < 1e-6
    );
    assert!(max_abs_diff(&values(model.from_model_space(z)), &values(x_t.clone())) < 1e-5);
    assert_eq!(values(raw.to_model_space(x_t.clone())), values(x_t));
    // A stored config without the key (before issue 24) is a raw model; damaged statistics are
    // refused at build time, by name.
    let json = serde_json::to_value(tiny()).unwrap();
    let mut map = json.as_object().unwrap().clone();
    map.remove("standardise");
    let read: TrajectoryModelConfig = serde_json::from_value(map.into()).unwrap();
    assert!(read.standardise.is_none());
    let mut broken = config.clone();
    broken.standardise.as_mut().unwrap().path_std[5] = -1.0;
    let err = broken.init(&device).unwrap_err().to_string();
    assert!(
        err.contains("trajectory.standardise") && err.contains("path_std[5]"),
        "{err}"
    );
}

#[test]
fn the_skip_gate_starts_closed_and_adds_its_share_of_x_t() {
    // Issue 24 (`trajectory.skip_gate`): x0 = readout + g(t) * x_t with g a zero-initialised
    // Linear of the step token.
    let device = Device::flex();
    let gated = TrajectoryModelConfig {
        skip_gate: true,
        ..tiny()
    }
    .init(&device)
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let c = conditions(&mut rng, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let mut plain = gated.clone();
    plain.skip = None;
    let readout = values(plain.forward(x_t.clone(), t.clone(), &c).unwrap());
    // At initialisation the gate is closed: the plain readout.
    assert_eq!(
        values(gated.forward(x_t.clone(), t.clone(), &c).unwrap()),
        readout
    );
    // Weights 0 and bias b: the readout plus b * x_t, column by column.
    let mut open = gated.clone();
    let bias: Vec<f32> = (0..16).map(|k| k as f32 / 8.0 - 1.0).collect();
    open.skip.as_mut().unwrap().bias = Some(burn::module::Param::from_tensor(
        Tensor::<1>::from_data(TensorData::new(bias.clone(), [16]), &device),
    ));
    let got = values(open.forward(x_t.clone(), t.clone(), &c).unwrap());
    let x = values(x_t);
    let want: Vec<f32> = readout
        .iter()
        .zip(&x)
        .enumerate()
        .map(|(k, (r, x))| r + bias[k % 16] * x)
        .collect();
    assert!(
        max_abs_diff(&got, &want) < 1e-5,
        "{}",
        max_abs_diff(&got, &want)
    );
    // One more parameter group; a stored config without the key has no gate.
    assert!(gated.num_params() == plain.num_params() + 16 * 16 + 16);
    let json = serde_json::to_value(tiny()).unwrap();
    let mut map = json.as_object().unwrap().clone();
    map.remove("skip_gate");
    let read: TrajectoryModelConfig = serde_json::from_value(map.into()).unwrap();
    assert!(!read.skip_gate);
}

#[test]
fn the_band_limited_path_keeps_only_the_low_dct_bases() {
    // Issue 24 (`trajectory.dct_bases`): the x0 prediction (after the gate) projected onto the
    // low DCT-II bases, so it is the plain model's projected, and idempotent.
    use dyad_model::band_limit::BandLimit;
    let device = Device::flex();
    let plain = tiny().init(&device).unwrap();
    let limited = TrajectoryModelConfig {
        dct_bases: 2,
        ..tiny()
    }
    .init(&device)
    .unwrap()
    .load_record(plain.clone().into_record());
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let c = conditions(&mut rng, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let out = plain.forward(x_t.clone(), t.clone(), &c).unwrap();
    let got = limited.forward(x_t, t, &c).unwrap();
    let want = values(BandLimit::new(2).apply(out.clone()));
    assert!(max_abs_diff(&values(got.clone()), &want) < 1e-5);
    assert!(
        max_abs_diff(&values(out), &want) > 1e-3,
        "the projection changes it"
    );
    let again = values(BandLimit::new(2).apply(got.clone()));
    assert!(max_abs_diff(&again, &values(got)) < 1e-5);
    // More bases than future frames is refused by name.
    let err = TrajectoryModelConfig {
        dct_bases: 6,
        ..tiny()
    }
    .init(&device)
    .unwrap_err()
    .to_string();
    assert!(err.contains("trajectory.dct_bases"), "{err}");
}

#[test]
fn a_masked_target_is_ignored_and_the_rhythm_column_is_not_used() {
    let device = Device::flex();
    let model = tiny().init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut c = conditions(&mut rng, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    // Sample 0: A's target omitted; sample 1: both given.
    let mask = vec![true, false, false, false];
    c.target_masked = Some(Tensor::<2, Bool>::from_data(
        TensorData::new(mask, [2, 2]),
        &device,
    ));
    let before = values(model.forward(x_t.clone(), t.clone(), &c).unwrap());
    let mut moved = c.clone();
    let mut target = values(c.target.clone());
    target[0] += 5.0; // A's target of sample 0 (masked)
    target[6] += 5.0; // B's target of sample 1 (given)
    moved.target = Tensor::from_data(TensorData::new(target, [2, 2, 2]), &device);
    let after = values(model.forward(x_t.clone(), t.clone(), &moved).unwrap());
    let half = before.len() / 2;
    assert_eq!(&before[..half], &after[..half]);
    assert!(max_abs_diff(&before[half..], &after[half..]) > 1e-4);

    // Changing the rhythm column (27) of the speech changes nothing.
    let mut speech = values(c.speech[0].clone());
    for frame in 0..10 {
        speech[frame * 29 + 27] += 3.0;
    }
    let mut rhythm = c.clone();
    rhythm.speech[0] = Tensor::from_data(TensorData::new(speech, [2, 5, 29]), &device);
    assert_eq!(values(model.forward(x_t, t, &rhythm).unwrap()), before);
}

#[test]
fn gradient_reaches_every_parameter_and_the_loss_is_the_sum_of_both_persons() {
    let device = Device::flex().autodiff();
    device.seed(2);
    let model = tiny().init(&device).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut c = conditions(&mut rng, 2, &device);
    let mask = vec![true, false, false, true];
    c.target_masked = Some(Tensor::<2, Bool>::from_data(
        TensorData::new(mask, [2, 2]),
        &device,
    ));
    let x_t = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let target = noise::gaussian(&mut rng, [2, 5, 16], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let prediction = model.forward(x_t, t, &c).unwrap();
    let loss = trajectory_loss(prediction.clone(), target.clone()).unwrap();
    let (p, y) = (values(prediction.clone()), values(target.clone()));
    let (mut a, mut b) = (0.0f64, 0.0f64);
    for (i, (p, y)) in p.iter().zip(&y).enumerate() {
        let e = ((p - y) as f64).powi(2);
        if i % 16 < 8 { a += e } else { b += e }
    }
    let n = (2 * 5 * 8) as f64;
    assert!((loss.person_a.clone().into_scalar::<f32>() as f64 - a / n).abs() < 1e-5);
    assert!((loss.total.clone().into_scalar::<f32>() as f64 - (a + b) / n).abs() < 1e-5);
    let grads = loss.total.backward();
    let (seen, dead) = DeadParameters::check(&model, &grads);
    assert!(seen > 15, "{seen}");
    assert!(dead.is_empty(), "parameters without gradient: {dead:?}");
}
