//! Helpers of the runtime's integration tests: random tiny models and speech-like voices.

#![allow(dead_code)]

use burn::tensor::Device;
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::skeleton::Skeleton;
use dyad_model::stored::{
    FeatureLayout, InferenceManifest, MANIFEST_FORMAT, StoredKind, TrainedModels, rig_description,
};
use dyad_model::{DiffusionConfig, MotionDenoiserConfig, TrajectoryModelConfig, TransformerConfig};
use dyad_runtime::{GenerationOptions, Runtime, Voice, generate};

pub fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(f)
}

pub fn tiny_runtime() -> Runtime {
    tiny_runtime_with(MotionDenoiserConfig::default())
}

/// A random tiny runtime whose motion denoiser is `base` at a tiny size.
pub fn tiny_runtime_with(base: MotionDenoiserConfig) -> Runtime {
    let device = Device::flex();
    let t = |d| TransformerConfig {
        d_model: d,
        n_heads: 2,
        n_layers: 1,
        d_ff: 2 * d,
        dropout: 0.0,
    };
    let motion = MotionDenoiserConfig {
        transformer: t(32),
        token_vocab: 16,
        ..base
    };
    let trajectory = TrajectoryModelConfig {
        transformer: t(16),
        token_vocab: 16,
        ..Default::default()
    };
    let manifest = InferenceManifest {
        format: MANIFEST_FORMAT,
        experiment: "test".into(),
        step: 0,
        motion: Some(motion.clone()),
        trajectory: Some(trajectory.clone()),
        diffusion: DiffusionConfig::default(),
        guidance: 1.5,
        speech_guidance: 1.0,
        features: FeatureConfig::default(),
        fps: 30.0,
        layout: FeatureLayout::current(),
        rig: rig_description(&Skeleton::mixamo()),
        codebook: false,
        activity_mean: 2.0,
        activity_median: Some(1.5),
        config_hash: "test".into(),
        source_revision: "test".into(),
        dyad_version: "0".into(),
    };
    let models = TrainedModels {
        motion: Some(motion.init(&device).unwrap()),
        trajectory: Some(trajectory.init(&device).unwrap()),
        manifest,
        codebook: None,
        dir: "memory".into(),
        kind: StoredKind::Bundle,
    };
    Runtime::new(models, device)
}

/// Speech-like audio: 4 Hz syllables of a tone, `seconds` long, phase-shifted per voice.
pub fn voice(seconds: f64, rate: u32, pitch: f64, phase: f64) -> Voice {
    let n = (seconds * f64::from(rate)) as usize;
    let samples = (0..n)
        .map(|i| {
            let t = i as f64 / f64::from(rate);
            let envelope = (std::f64::consts::TAU * 4.0 * t + phase).sin().max(0.0);
            (0.4 * envelope * (std::f64::consts::TAU * pitch * t).sin()) as f32
        })
        .collect();
    Voice {
        pcm: dyad_data::audio::wav::Pcm {
            samples,
            sample_rate: rate,
        },
        tokens: None,
        name: format!("voice {pitch}"),
    }
}

pub fn frames(
    runtime: &Runtime,
    a: &Voice,
    b: &Voice,
    options: &GenerationOptions,
) -> [Vec<Vec<f32>>; 2] {
    one_thread(|| {
        generate(runtime, [a, b], options, &mut |_, _| {})
            .unwrap()
            .frames
    })
}

/// Statistics as `dyad prepare` would store them, from a made-up training clip with motion
/// around a T-pose-like mean and log-mel-like speech.
pub fn made_up_stats() -> dyad_data::dataset::FeatureStats {
    let frames = 40;
    let motion = (0..frames * dyad_data::layout::MOTION_DIM)
        .map(|i| ((i * 37) % 101) as f32 / 101.0 * 0.2 + if i % 6 == 0 { 0.9 } else { 0.0 })
        .collect();
    let speech = (0..frames * dyad_data::layout::SPEECH_DIM)
        .map(|i| -8.0 + ((i * 13) % 29) as f32 * 0.3)
        .collect();
    let clip = dyad_data::dataset::ClipData {
        name: "train".into(),
        split: dyad_data::dataset::Split::Train,
        persons: vec![dyad_data::dataset::PersonTrack {
            motion,
            speech,
            trajectory: vec![0.0; frames * dyad_data::layout::TRAJ_DIM],
        }],
    };
    dyad_data::dataset::FeatureStats::from_clips(&[clip]).unwrap()
}
