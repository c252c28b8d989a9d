//! Round trips through checkpoints and bundles, and the refusals that name the difference.

use std::collections::BTreeMap;

use super::*;
use crate::backbone::TransformerConfig;
use crate::denoiser::MotionDenoiserConfig;
use crate::diffusion::DiffusionConfig;
use crate::noise::constant_timestep;
use crate::trajectory::TrajectoryModelConfig;
use crate::{MotionConditions, TrajectoryConditions};
use burn::tensor::Tensor;
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;

fn tiny_motion() -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        past_frames: 2,
        future_frames: 3,
        token_vocab: 8,
        ..Default::default()
    }
}

fn tiny_trajectory() -> TrajectoryModelConfig {
    TrajectoryModelConfig {
        transformer: TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 1,
            d_ff: 32,
            dropout: 0.0,
        },
        past_frames: 2,
        future_frames: 3,
        token_vocab: 8,
        ..Default::default()
    }
}

pub(crate) fn manifest(motion: MotionDenoiserConfig) -> InferenceManifest {
    InferenceManifest {
        format: MANIFEST_FORMAT,
        experiment: "test".into(),
        step: 7,
        motion: Some(motion),
        trajectory: Some(tiny_trajectory()),
        diffusion: DiffusionConfig::default(),
        guidance: 1.0,
        speech_guidance: 1.0,
        features: FeatureConfig::default(),
        fps: 30.0,
        layout: FeatureLayout::current(),
        rig: rig_description(&Skeleton::mixamo()),
        codebook: false,
        activity_mean: 2.5,
        activity_median: Some(2.0),
        config_hash: "abc".into(),
        source_revision: "test".into(),
        dyad_version: "0".into(),
    }
}

/// A checkpoint folder as the trainer writes it (EMA files, state, manifest, marker).
fn write_checkpoint(dir: &Path, manifest: &InferenceManifest, device: &Device) -> TrainedModels {
    std::fs::create_dir_all(dir).unwrap();
    let motion = manifest.motion.as_ref().unwrap().init(device).unwrap();
    let trajectory = manifest.trajectory.as_ref().unwrap().init(device).unwrap();
    motion
        .clone()
        .save_file(dir.join("motion_ema.bpk"))
        .unwrap();
    trajectory
        .clone()
        .save_file(dir.join("trajectory_ema.bpk"))
        .unwrap();
    let state = CheckpointState::new(
        7,
        0,
        (0, 0),
        None,
        "abc".into(),
        Architecture {
            motion: manifest.motion.clone(),
            trajectory: manifest.trajectory.clone(),
            diffusion_steps: 8,
        },
    );
    std::fs::write(dir.join(STATE), serde_json::to_vec(&state).unwrap()).unwrap();
    std::fs::write(dir.join(MANIFEST), serde_json::to_vec(manifest).unwrap()).unwrap();
    let mut files = BTreeMap::new();
    for f in ["motion_ema.bpk", "trajectory_ema.bpk", STATE, MANIFEST] {
        files.insert(f.to_string(), std::fs::metadata(dir.join(f)).unwrap().len());
    }
    std::fs::write(dir.join(MARKER), serde_json::to_vec(&files).unwrap()).unwrap();
    TrainedModels {
        manifest: manifest.clone(),
        motion: Some(motion),
        trajectory: Some(trajectory),
        codebook: None,
        dir: dir.to_path_buf(),
        kind: StoredKind::Checkpoint,
    }
}

fn motion_out(m: &MotionDenoiser, device: &Device) -> Vec<f32> {
    let c = m.config.clone();
    let (p, f) = (c.past_frames, c.future_frames);
    // Fixed inputs: a deterministic ramp, so both models see the same numbers.
    let ramp = |shape: [usize; 3]| {
        let n: usize = shape.iter().product();
        Tensor::<3>::from_data(
            burn::tensor::TensorData::new(
                (0..n).map(|i| ((i % 17) as f32) * 0.05).collect::<Vec<_>>(),
                shape,
            ),
            device,
        )
    };
    let conditions = MotionConditions {
        past_motion: ramp([1, p, MOTION_DIM]),
        trajectory: ramp([1, f, TRAJ_DIM]),
        speech: ramp([1, f, SPEECH_DIM]),
        partner_motion: ramp([1, p, MOTION_DIM]),
        partner_speech: ramp([1, f, SPEECH_DIM]),
        partner_masked: None,
        speech_masked: None,
    };
    m.forward(
        ramp([1, f, MOTION_DIM]),
        constant_timestep(3, 1, device),
        &conditions,
    )
    .unwrap()
    .into_data()
    .try_to_vec::<f32>()
    .unwrap()
}

fn trajectory_out(m: &TrajectoryModel, device: &Device) -> Vec<f32> {
    let (p, f) = (m.config.past_frames, m.config.future_frames);
    let z = |shape: [usize; 3]| Tensor::<3>::ones(shape, device).mul_scalar(0.1);
    let c = TrajectoryConditions {
        past: [z([1, p, TRAJ_DIM]), z([1, p, TRAJ_DIM])],
        speech: [z([1, f, SPEECH_DIM]), z([1, f, SPEECH_DIM])],
        activity: Tensor::ones([1], device),
        target: Tensor::zeros([1, 2, 2], device),
        target_masked: None,
        anchor: m
            .has_anchor()
            .then(|| [z([1, 1, TRAJ_DIM]), z([1, 1, TRAJ_DIM])]),
    };
    m.forward(z([1, f, 2 * TRAJ_DIM]), constant_timestep(2, 1, device), &c)
        .unwrap()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
}

#[test]
fn checkpoint_run_and_bundle_give_the_same_models() {
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let ck = run.join(CHECKPOINTS).join(step_name(7));
    let original = write_checkpoint(&ck, &manifest(tiny_motion()), &device);
    let want_m = motion_out(original.motion.as_ref().unwrap(), &device);
    let want_t = trajectory_out(original.trajectory.as_ref().unwrap(), &device);

    // A run folder without best/ falls back to the newest complete checkpoint.
    let from_run = load(&run, CheckpointChoice::Best, &device).unwrap();
    assert_eq!(from_run.dir, ck);
    assert_eq!(
        motion_out(from_run.motion.as_ref().unwrap(), &device),
        want_m
    );
    let from_step = load(&run, CheckpointChoice::Step(7), &device).unwrap();
    assert_eq!(from_step.kind, StoredKind::Checkpoint);

    let bundle = tmp.path().join("bundle");
    export(&from_run, &bundle, false).unwrap();
    assert!(bundle.join("motion.safetensors").is_file());
    let from_bundle = load(&bundle, CheckpointChoice::Best, &device).unwrap();
    assert_eq!(from_bundle.kind, StoredKind::Bundle);
    assert_eq!(from_bundle.manifest, from_run.manifest);
    assert_eq!(
        motion_out(from_bundle.motion.as_ref().unwrap(), &device),
        want_m
    );
    assert_eq!(
        trajectory_out(from_bundle.trajectory.as_ref().unwrap(), &device),
        want_t
    );
    // Exporting over an existing bundle needs the overwrite flag.
    let err = export(&from_run, &bundle, false).unwrap_err().to_string();
    assert!(err.contains("--overwrite"), "{err}");
    export(&from_run, &bundle, true).unwrap();
}

#[test]
fn a_bundle_of_another_architecture_is_refused_naming_the_difference() {
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();
    let ck = tmp.path().join("ck");
    let models = write_checkpoint(&ck, &manifest(tiny_motion()), &device);
    let bundle = tmp.path().join("bundle");
    export(&models, &bundle, false).unwrap();

    // The manifest claims a wider model than the weights hold.
    let path = bundle.join(BUNDLE_MANIFEST);
    let mut wider = models.manifest.clone();
    wider.motion.as_mut().unwrap().transformer.d_ff = 64;
    std::fs::write(&path, serde_json::to_vec(&wider).unwrap()).unwrap();
    let err = load(&bundle, CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("motion.safetensors") && err.contains("does not fit"),
        "{err}"
    );

    // Another feature layout.
    let mut other = models.manifest.clone();
    other.layout.motion_dim = 396;
    std::fs::write(&path, serde_json::to_vec(&other).unwrap()).unwrap();
    let err = load(&bundle, CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(err.contains("layout.motion_dim is 396"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");

    // A key this code does not know.
    let mut value = serde_json::to_value(&models.manifest).unwrap();
    value["motion"]["transformer"]["rotary"] = serde_json::json!(true);
    std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
    let err = load(&bundle, CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("motion.transformer") && err.contains("rotary"),
        "{err}"
    );
}

#[test]
fn incomplete_checkpoints_and_missing_paths_are_explained() {
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();
    let err = load(&tmp.path().join("nope"), CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no such file or folder"), "{err}");
    let ck = tmp.path().join("run").join(CHECKPOINTS).join(step_name(3));
    write_checkpoint(&ck, &manifest(tiny_motion()), &device);
    std::fs::remove_file(ck.join(MARKER)).unwrap();
    let err = load(&tmp.path().join("run"), CheckpointChoice::Latest, &device)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no complete checkpoint"), "{err}");
    assert_eq!(
        "step-12".parse::<CheckpointChoice>().unwrap(),
        CheckpointChoice::Step(12)
    );
    assert!("bestest".parse::<CheckpointChoice>().is_err());
}

/// Statistics as `dyad prepare` stores them, from a made-up training clip.
fn made_up_stats() -> dyad_data::dataset::FeatureStats {
    let frames = 20;
    let clip = dyad_data::dataset::ClipData {
        name: "train".into(),
        split: dyad_data::dataset::Split::Train,
        persons: vec![dyad_data::dataset::PersonTrack {
            motion: (0..frames * MOTION_DIM)
                .map(|i| ((i * 7) % 23) as f32 * 0.05)
                .collect(),
            speech: (0..frames * SPEECH_DIM)
                .map(|i| -9.0 + ((i * 5) % 11) as f32)
                .collect(),
            trajectory: vec![0.0; frames * TRAJ_DIM],
        }],
    };
    dyad_data::dataset::FeatureStats::from_clips(&[clip]).unwrap()
}

#[test]
fn statistics_and_the_speech_null_token_survive_export_and_old_manifests_still_load() {
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();
    let ck = tmp.path().join("ck");
    let motion = MotionDenoiserConfig {
        standardise: Some(made_up_stats()),
        speech_null: true,
        ..tiny_motion()
    };
    let models = write_checkpoint(&ck, &manifest(motion.clone()), &device);
    let want = motion_out(models.motion.as_ref().unwrap(), &device);
    let bundle = tmp.path().join("bundle");
    export(&models, &bundle, false).unwrap();
    let loaded = load(&bundle, CheckpointChoice::Best, &device).unwrap();
    let m = loaded.motion.as_ref().unwrap();
    assert_eq!(m.config.standardise, motion.standardise, "the statistics");
    assert!(m.has_speech_null() && m.is_standardised());
    assert_eq!(
        motion_out(m, &device),
        want,
        "the same model, null token included"
    );

    // Statistics that do not fit the layout: one line naming the field.
    let path = bundle.join(BUNDLE_MANIFEST);
    let mut broken = serde_json::to_value(&loaded.manifest).unwrap();
    broken["motion"]["standardise"]["motion_std"]
        .as_array_mut()
        .unwrap()
        .pop();
    std::fs::write(&path, serde_json::to_vec(&broken).unwrap()).unwrap();
    let err = load(&bundle, CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(err.contains("motion_std has 394 columns"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");

    // A manifest of a dyad before issue 12 (neither key) loads as a raw model without the
    // own-speech null token.
    let old_ck = tmp.path().join("old");
    let old = write_checkpoint(&old_ck, &manifest(tiny_motion()), &device);
    let old_bundle = tmp.path().join("old-bundle");
    export(&old, &old_bundle, false).unwrap();
    let old_path = old_bundle.join(BUNDLE_MANIFEST);
    let mut value = serde_json::to_value(&old.manifest).unwrap();
    let fields = value["motion"].as_object_mut().unwrap();
    assert!(fields.remove("standardise").is_some() && fields.remove("speech_null").is_some());
    std::fs::write(&old_path, serde_json::to_vec(&value).unwrap()).unwrap();
    let loaded = load(&old_bundle, CheckpointChoice::Best, &device).unwrap();
    let m = loaded.motion.as_ref().unwrap();
    assert!(!m.has_speech_null() && !m.is_standardised());
}

/// A checkpoint or bundle of a dyad before issue 23 (no `activity_median`, a trajectory model
/// without the `anchor` key and without anchor weights) still loads: its G_traj reads no
/// anchor and its default activity falls back to the stored `activity_mean`.
#[test]
fn models_before_the_anchor_and_the_activity_median_still_load() {
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();
    let mut old = manifest(tiny_motion());
    old.trajectory = Some(TrajectoryModelConfig {
        anchor: false,
        ..tiny_trajectory()
    });
    old.activity_median = None;
    let ck = tmp.path().join("old");
    let models = write_checkpoint(&ck, &old, &device);
    let bundle = tmp.path().join("old-bundle");
    export(&models, &bundle, false).unwrap();
    // The bundle's manifest as an old dyad wrote it (a checkpoint's is guarded by its
    // completion marker; its manifest is read by the same reader, checked below).
    let path = bundle.join(BUNDLE_MANIFEST);
    let mut value: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert!(
        value.get("activity_median").is_none(),
        "not written when absent"
    );
    let fields = value["trajectory"].as_object_mut().unwrap();
    assert!(fields.remove("anchor").is_some());
    // Nor the speech guidance (2026-12-22): no guidance over the speech.
    let top = value.as_object_mut().unwrap();
    assert!(top.remove("speech_guidance").is_some());
    std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
    let loaded = load(&bundle, CheckpointChoice::Best, &device).unwrap();
    assert!(!loaded.trajectory.as_ref().unwrap().has_anchor());
    assert_eq!(loaded.manifest.speech_guidance, 1.0);
    assert_eq!(loaded.manifest.default_activity(), 2.5, "the mean");
    let old_json = tmp.path().join("old-inference.json");
    std::fs::write(&old_json, serde_json::to_vec(&value).unwrap()).unwrap();
    let read = InferenceManifest::read(&old_json).unwrap();
    assert_eq!(
        (read.activity_median, read.trajectory.unwrap().anchor),
        (None, false)
    );
    let from_checkpoint = load(&ck, CheckpointChoice::Best, &device).unwrap();
    assert!(!from_checkpoint.trajectory.unwrap().has_anchor());
    // A new model stores and uses its median.
    assert_eq!(manifest(tiny_motion()).default_activity(), 2.0);
}

/// The motion architecture travels in the manifest (`motion.architecture`): a sequence-level
/// baseline comes back as one through checkpoints and bundles, a manifest written before the
/// key existed loads as the auto-regressive model, and a value this code does not know is
/// refused naming the key (as code older than the key refuses the key itself: every config
/// struct denies unknown fields).
#[test]
fn the_architecture_key_round_trips_defaults_to_autoregressive_and_is_checked() {
    use crate::sequence::{MotionArchitecture, SequenceConditions};
    let device = Device::flex();
    let tmp = tempfile::tempdir().unwrap();

    let dual = MotionDenoiserConfig {
        partner_motion: false,
        trajectory: false,
        architecture: MotionArchitecture::SequenceDual,
        attention_radius: 2,
        ..tiny_motion()
    };
    let ck = tmp.path().join("dual");
    let models = write_checkpoint(&ck, &manifest(dual), &device);
    let bundle = tmp.path().join("dual-bundle");
    export(&models, &bundle, false).unwrap();
    let run = |m: &MotionDenoiser| -> Vec<f32> {
        let conditions = SequenceConditions {
            speech: Tensor::ones([1, 6, SPEECH_DIM], &device),
            partner_speech: Some(Tensor::zeros([1, 6, SPEECH_DIM], &device)),
            partner_masked: None,
            offsets: vec![],
        };
        let x = Tensor::ones([1, 6, 2 * MOTION_DIM], &device);
        m.forward_sequence(x, constant_timestep(3, 1, &device), &conditions)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap()
    };
    let want = run(models.motion.as_ref().unwrap());
    for path in [&ck, &bundle] {
        let loaded = load(path, CheckpointChoice::Best, &device).unwrap();
        let motion = loaded.motion.unwrap();
        assert_eq!(motion.config.architecture, MotionArchitecture::SequenceDual);
        assert_eq!(run(&motion), want, "{}", path.display());
    }

    // A manifest of a dyad before the key: the keys absent, the model auto-regressive.
    let old = tmp.path().join("old");
    let models = write_checkpoint(&old, &manifest(tiny_motion()), &device);
    let mut value = serde_json::to_value(&models.manifest).unwrap();
    for key in ["architecture", "attention_radius", "position_offsets"] {
        assert!(
            value["motion"]
                .as_object_mut()
                .unwrap()
                .remove(key)
                .is_some()
        );
    }
    let path = old.join(MANIFEST);
    std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
    // The marker lists the manifest's size.
    let mut files: BTreeMap<String, u64> =
        serde_json::from_slice(&std::fs::read(old.join(MARKER)).unwrap()).unwrap();
    files.insert(MANIFEST.into(), std::fs::metadata(&path).unwrap().len());
    std::fs::write(old.join(MARKER), serde_json::to_vec(&files).unwrap()).unwrap();
    let loaded = load(&old, CheckpointChoice::Best, &device).unwrap();
    let motion = loaded.motion.unwrap();
    assert_eq!(
        motion.config.architecture,
        MotionArchitecture::Autoregressive
    );
    assert!(motion.past_motion.is_some());
    assert_eq!(
        motion_out(&motion, &device),
        motion_out(models.motion.as_ref().unwrap(), &device)
    );

    // An architecture this code does not know.
    value["motion"]["architecture"] = serde_json::json!("sequence_triple");
    std::fs::write(&path, serde_json::to_vec(&value).unwrap()).unwrap();
    files.insert(MANIFEST.into(), std::fs::metadata(&path).unwrap().len());
    std::fs::write(old.join(MARKER), serde_json::to_vec(&files).unwrap()).unwrap();
    let err = load(&old, CheckpointChoice::Best, &device)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("motion.architecture") && err.contains("sequence_triple"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}
