//! Issue 24's two ways for a frame to read what it should move like: the per-frame gate
//! (`model.frame_gate`: the share of `x_t` each frame keeps, read from its encoder state) and
//! the aligned speech's context (`model.aligned_speech_context`: the speech rows around the
//! frame, not only its own).

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor, TensorData};
use dyad_model::predictor::InferencePath;
use dyad_model::{MotionDenoiserConfig, TransformerConfig, noise};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{max_abs_diff, random_conditions, values};

fn config() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        past_frames: 3,
        future_frames: 6,
        token_vocab: 16,
        cacheable_conditions: true,
        frame_gate: true,
        ..Default::default()
    }
}

#[test]
fn the_frame_gate_starts_closed_and_its_share_of_x_t_depends_on_the_frame() {
    let device = Device::flex();
    let config = config();
    let gated = config.init(&device).unwrap();
    let mut plain = gated.clone();
    plain.frame_gate = None;
    assert_eq!(gated.num_params(), plain.num_params() + 16 * 395 + 395);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let c = random_conditions(&mut rng, &config, 2, &device);
    let x_t = noise::gaussian(&mut rng, [2, 6, 395], &device);
    let t = noise::timesteps(&mut rng, 2, 8, &device);
    let readout = values(plain.forward(x_t.clone(), t.clone(), &c).unwrap());
    // Zero-initialised: a new model is the plain readout.
    assert_eq!(
        values(gated.forward(x_t.clone(), t.clone(), &c).unwrap()),
        readout
    );
    // A bias alone opens every frame alike: readout + b * x_t.
    let mut open = gated.clone();
    let bias: Vec<f32> = (0..395).map(|k| (k % 4) as f32 * 0.5).collect();
    open.frame_gate.as_mut().unwrap().bias = Some(Param::from_tensor(Tensor::<1>::from_data(
        TensorData::new(bias.clone(), [395]),
        &device,
    )));
    let got = values(open.forward(x_t.clone(), t.clone(), &c).unwrap());
    let x = values(x_t.clone());
    let want: Vec<f32> = (0..got.len())
        .map(|k| readout[k] + bias[k % 395] * x[k])
        .collect();
    assert!(
        max_abs_diff(&got, &want) < 1e-4,
        "{}",
        max_abs_diff(&got, &want)
    );
    // With weights, each frame's share comes from its own encoder state: the shares of one
    // column differ between the frames (a step gate's are equal along the window).
    // (A ramp over the state's dimensions: the final layer norm makes every state sum to 0.)
    let ramp: Vec<f32> = (0..16 * 395)
        .map(|k| (k / 395) as f32 * 0.1 - 0.75)
        .collect();
    open.frame_gate.as_mut().unwrap().weight = Param::from_tensor(Tensor::<2>::from_data(
        TensorData::new(ramp, [16, 395]),
        &device,
    ));
    let got = values(open.forward(x_t, t, &c).unwrap());
    let share = |frame: usize| (got[frame * 395] - readout[frame * 395]) / x[frame * 395];
    let shares: Vec<f32> = (0..6).map(share).collect();
    let spread = shares.iter().cloned().fold(f32::MIN, f32::max)
        - shares.iter().cloned().fold(f32::MAX, f32::min);
    assert!(spread > 0.1, "per-frame shares {shares:?}");
    // It reads encoder states the condition cache does not return: the full path.
    assert_eq!(gated.inference_path(), InferencePath::Full);
    let err = gated
        .predictor_on(&c, 1.0, InferencePath::Cached)
        .expect_err("the cached path refuses the frame gate")
        .to_string();
    assert!(err.contains("frame_gate"), "{err}");
}

#[test]
fn the_frame_gate_is_autoregressive_only_and_absent_from_old_configs() {
    let err = MotionDenoiserConfig {
        architecture: dyad_model::MotionArchitecture::SequenceSingle,
        trajectory: false,
        partner_motion: false,
        partner_speech: false,
        cacheable_conditions: false,
        ..config()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(err.contains("frame_gate"), "{err}");
    let mut map = serde_json::to_value(MotionDenoiserConfig::default()).unwrap();
    let object = map.as_object_mut().unwrap();
    object.remove("frame_gate");
    object.remove("aligned_speech_context");
    let read: MotionDenoiserConfig = serde_json::from_value(map).unwrap();
    assert!(!read.frame_gate);
    assert_eq!(read.aligned_speech_context, 0);
}

#[test]
fn the_aligned_speech_context_reads_the_neighbouring_speech_rows() {
    let device = Device::flex();
    let base = MotionDenoiserConfig {
        aligned_speech: true,
        frame_gate: false,
        cacheable_conditions: false,
        ..config()
    };
    let wide = MotionDenoiserConfig {
        aligned_speech_context: 2,
        ..base.clone()
    };
    let (narrow_model, wide_model) = (base.init(&device).unwrap(), wide.init(&device).unwrap());
    // Linear(28 (2c + 1) -> d_model) instead of Linear(28 -> d_model).
    assert_eq!(
        wide_model.num_params() - narrow_model.num_params(),
        28 * 4 * 16
    );
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let c = random_conditions(&mut rng, &wide, 1, &device);
    let x_t = noise::gaussian(&mut rng, [1, 6, 395], &device);
    let t = noise::timesteps(&mut rng, 1, 8, &device);
    assert_eq!(wide_model.forward(x_t, t, &c).unwrap().dims(), [1, 6, 395]);
    // A context needs the aligned speech, and must fit in the window.
    for (bad, needle) in [
        (
            MotionDenoiserConfig {
                aligned_speech: false,
                ..wide.clone()
            },
            "aligned_speech",
        ),
        (
            MotionDenoiserConfig {
                aligned_speech_context: 3,
                ..wide.clone()
            },
            "2 * context < future_frames",
        ),
    ] {
        let err = bad.validate().unwrap_err().to_string();
        assert!(
            err.contains("aligned_speech_context") && err.contains(needle),
            "{err}"
        );
    }
}
