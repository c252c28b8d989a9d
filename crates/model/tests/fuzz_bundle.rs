//! Fuzz target for the inference bundle (`dyad export`'s folder: `bundle.json`,
//! `motion.safetensors`, `trajectory.safetensors`, `codebook.bin`), read by
//! `dyad_model::stored::load` as `dyad generate` and the runtime read it. Every input ends in
//! `Ok` or a typed `StoreError`: no panic, no hang, no huge allocation (see the data crate's
//! `fuzz_support`).
//!
//! The bundle is a real one: tiny models with random weights and a small codebook, written by
//! `stored::export` at the start of the test (nothing binary is checked in). An input replaces
//! one file of that bundle; its first byte says which, and how (structure-aware):
//!
//! - `M` + bytes: `bundle.json` (unknown keys, huge numbers, wrong types, deep nesting,
//!   non-UTF-8 come from the mutations and the dictionary);
//! - `S` / `T` + bytes: `motion.safetensors` / `trajectory.safetensors` as raw bytes (the
//!   8-byte header length, truncations, the tensor data);
//! - `H` / `J` + JSON: that file's safetensors header only; the file is rebuilt as length +
//!   header + the original tensor data, so that mutations land in dtypes, shapes and
//!   `data_offsets` (a tensor claiming 10^12 bytes must not allocate them);
//! - `C` + bytes: `codebook.bin`;
//! - `X` + a digit: that file (0-3 in the order above) missing.
//!
//! Any other first byte picks one of the seven by its value. The file is restored after each
//! input. Labels are the error's variant and message with the bundle's folder and the words
//! "does not fit this dyad" cut out and the manifest key folded.

#[path = "../../data/tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use dyad_data::audio::codebook::Codebook;
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::skeleton::Skeleton;
use dyad_model::stored::{
    self, BUNDLE_MANIFEST, CODEBOOK, CheckpointChoice, FeatureLayout, InferenceManifest,
    MANIFEST_FORMAT, StoredKind, TrainedModels, rig_description,
};
use dyad_model::{DiffusionConfig, MotionDenoiserConfig, TrajectoryModelConfig, TransformerConfig};
use fuzz_support::{Guard, fuzz, label};

#[global_allocator]
static ALLOC: Guard = Guard;

/// Inputs in `cargo test` (each one writes a file and loads the bundle: about a millisecond).
const CI_CASES: u64 = 1500;

/// The bundle's files, in the order of the `X` mode's digit.
const FILES: [&str; 4] = [
    BUNDLE_MANIFEST,
    "motion.safetensors",
    "trajectory.safetensors",
    CODEBOOK,
];

/// The modes, in the order a first byte outside them picks by value.
const MODES: &[u8; 7] = b"MSHTJCX";

fn cases_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fuzz_cases"))
}

fn transformer() -> TransformerConfig {
    TransformerConfig {
        d_model: 8,
        n_heads: 2,
        n_layers: 1,
        d_ff: 16,
        dropout: 0.0,
    }
}

/// A real bundle of tiny random models with a 3-centroid codebook, written by `export`.
fn write_bundle(dir: &Path, device: &Device) {
    let motion = MotionDenoiserConfig {
        transformer: transformer(),
        past_frames: 2,
        future_frames: 3,
        token_vocab: 3,
        ..Default::default()
    };
    let trajectory = TrajectoryModelConfig {
        transformer: transformer(),
        past_frames: 2,
        future_frames: 3,
        token_vocab: 3,
        ..Default::default()
    };
    let manifest = InferenceManifest {
        format: MANIFEST_FORMAT,
        experiment: "fuzz".into(),
        step: 12,
        motion: Some(motion.clone()),
        trajectory: Some(trajectory.clone()),
        diffusion: DiffusionConfig::default(),
        guidance: 1.5,
        speech_guidance: 1.0,
        features: FeatureConfig::default(),
        fps: 30.0,
        layout: FeatureLayout::current(),
        rig: rig_description(&Skeleton::mixamo()),
        codebook: true,
        activity_mean: 2.5,
        activity_median: Some(2.0),
        config_hash: "0123abcd".into(),
        source_revision: "fuzz".into(),
        dyad_version: "0".into(),
    };
    let row = |k: usize| std::array::from_fn(|i| ((i * 7 + k * 3) % 11) as f64 / 3.0 - 1.5);
    let models = TrainedModels {
        manifest,
        motion: Some(motion.init(device).unwrap()),
        trajectory: Some(trajectory.init(device).unwrap()),
        codebook: Some(Codebook {
            mean: row(0),
            std: std::array::from_fn(|i| 0.5 + i as f64 / 10.0),
            centroids: (1..4).map(row).collect(),
            seed: 7,
        }),
        dir: dir.to_path_buf(),
        kind: StoredKind::Bundle,
    };
    stored::export(&models, dir, false).unwrap();
}

/// A safetensors file split into its header (JSON) and its tensor data.
fn split_safetensors(bytes: &[u8]) -> (Vec<u8>, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    (bytes[8..8 + n].to_vec(), bytes[8 + n..].to_vec())
}

/// An error's label (variant and message) with the bundle folder's path cut out, so that
/// labels are the same in every run.
struct Named {
    debug: String,
    message: String,
}

impl std::fmt::Debug for Named {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.debug)
    }
}

impl std::fmt::Display for Named {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// The manifest key a refusal names (`` bundle.json: `motion.transformer.d_model`: ``) folded
/// to `<key>`: mutated keys would otherwise make every input a label of its own (and flood
/// the corpus).
fn fold_key(message: &str) -> String {
    const AT: &str = ": `";
    let Some(start) = message.find(AT) else {
        return message.to_string();
    };
    let key = start + AT.len() - 1;
    match message[key + 1..].find("`: ") {
        Some(end) => format!("{}<key>{}", &message[..key], &message[key + 1 + end + 1..]),
        None => message.to_string(),
    }
}

#[test]
fn fuzz_bundle() {
    let device = Device::flex();
    // In memory where the machine has a tmpfs: each input writes a file.
    let shm = Path::new("/dev/shm");
    let tmp = if shm.is_dir() {
        tempfile::tempdir_in(shm).unwrap()
    } else {
        tempfile::tempdir().unwrap()
    };
    let dir = tmp.path().join("bundle");
    write_bundle(&dir, &device);
    // The written bundle loads: the target starts from a valid input.
    stored::load(&dir, CheckpointChoice::Best, &device).unwrap();
    let originals: Vec<Vec<u8>> = FILES
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    let (motion_header, motion_data) = split_safetensors(&originals[1]);
    let (trajectory_header, trajectory_data) = split_safetensors(&originals[2]);

    let with = |mode: u8, body: &[u8]| [&[mode][..], body].concat();
    let seeds = vec![
        with(b'M', &originals[0]),
        with(b'S', &originals[1]),
        with(b'H', &motion_header),
        with(b'T', &originals[2]),
        with(b'J', &trajectory_header),
        with(b'C', &originals[3]),
        with(b'X', b"0"),
        with(b'X', b"1"),
        with(b'X', b"3"),
    ];
    let dict: &[&[u8]] = &[
        b"\"dtype\":\"F16\"",
        b"\"dtype\":\"I64\"",
        b"\"shape\":[1000000000000,1000000000000]",
        b"\"data_offsets\":[0,1000000000000]",
        b"\"__metadata__\":{\"format\":1},",
        b"\"unknown\":1,",
        b"\"motion\":null,",
        b"\"trajectory\":null,",
        b"\"d_model\":4096,",
        b"\"n_layers\":1000000,",
        b"\"past_frames\":1000000000000,",
        b"\"codebook\":false,",
        b"\"\\ud800\"",
        b"[[[[[[[[",
        b"{\"a\":{\"a\":",
        b"null",
        b"1e400",
        b"format = ",
        b"centroids = [",
        b"\xff\xfe",
    ];

    let root = dir.to_string_lossy().into_owned();
    let check = |b: &[u8]| -> Result<(), String> {
        let Some((&first, body)) = b.split_first() else {
            return Err("Empty: no mode byte".into());
        };
        let mode = if MODES.contains(&first) {
            first
        } else {
            MODES[first as usize % MODES.len()]
        };
        let rebuilt = |header: &[u8], data: &[u8]| {
            [&(header.len() as u64).to_le_bytes()[..], header, data].concat()
        };
        let (index, contents) = match mode {
            b'M' => (0, Some(body.to_vec())),
            b'S' => (1, Some(body.to_vec())),
            b'H' => (1, Some(rebuilt(body, &motion_data))),
            b'T' => (2, Some(body.to_vec())),
            b'J' => (2, Some(rebuilt(body, &trajectory_data))),
            b'C' => (3, Some(body.to_vec())),
            _ => (
                body.first().map_or(0, |d| usize::from(*d) % FILES.len()),
                None,
            ),
        };
        let path = dir.join(FILES[index]);
        match &contents {
            Some(c) => std::fs::write(&path, c).unwrap(),
            None => std::fs::remove_file(&path).unwrap(),
        }
        let result = stored::load(&dir, CheckpointChoice::Best, &device);
        std::fs::write(&path, &originals[index]).unwrap();
        match result {
            Ok(models) => {
                // What loads is whole: both models and the codebook the manifest promises.
                assert_eq!(models.kind, StoredKind::Bundle);
                assert_eq!(models.codebook.is_some(), models.manifest.codebook);
                assert_eq!(models.motion.is_some(), models.manifest.motion.is_some());
                Ok(())
            }
            Err(e) => {
                let message = e.to_string();
                assert_eq!(message.lines().count(), 1, "a multi-line error: {message}");
                // Labels keep 60 characters: the reason, not the path and the boilerplate.
                let mut short = message
                    .replace(&format!("{root}/"), "")
                    .replace(&root, "<bundle>")
                    .replace("does not fit this dyad: ", "");
                // serde quotes a mistyped string value, escapes and all: one kind.
                const STRING: &str = "invalid type: string";
                if let Some(i) = short.find(STRING) {
                    short.truncate(i + STRING.len());
                }
                Err(label(&Named {
                    debug: format!("{e:?}"),
                    message: fold_key(&short),
                }))
            }
        }
    };
    let report = fuzz("bundle", CI_CASES, seeds, dict, &cases_dir(), check);
    if let Some(report) = report {
        // A fuzzer that only ever hits the first check tests nothing: the seeds alone reach
        // errors in the manifest, both weight files, the codebook and missing files.
        assert!(report.ok > 0, "no input loaded");
        assert!(report.errors.len() >= 8, "{:?}", report.errors.keys());
    }
}
