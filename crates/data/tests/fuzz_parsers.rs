//! Fuzz targets for every file format a user can hand dyad's data side: BVH, WAV, `.tokens.npy`,
//! the tokenizer codebook, joint-map TOML, prepare configs (synth configs:
//! `crates/synth/tests/fuzz_synth.rs`), the prepared cache's
//! header and clip files. Each input must end in `Ok` or a typed error: no panic, no hang, no
//! huge allocation (see `fuzz_support`). CI runs a small count per target; `tools/fuzz.sh`
//! runs a million (`DYAD_FUZZ_CASES`).

mod fuzz_support;

use std::path::Path;

use dyad_data::audio::codebook::{Codebook, MFCC_FEATURES};
use dyad_data::audio::mfcc::MFCC_DIM;
use dyad_data::audio::tokens::parse_tokens;
use dyad_data::audio::wav::decode_wav;
use dyad_data::bvh;
use dyad_data::dataset::cache::{CacheHeader, ClipEntry, decode_clip, encode_clip};
use dyad_data::dataset::clip::{ClipData, PersonTrack, Split};
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::retarget::JointMap;
use fuzz_support::{Guard, fuzz, label};

#[global_allocator]
static ALLOC: Guard = Guard;

/// Inputs per target in `cargo test` (all fuzz targets together stay well under a minute).
const CI_CASES: u64 = 3000;

fn cases_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fuzz_cases"))
}

fn text(bytes: &[u8]) -> Result<&str, String> {
    std::str::from_utf8(bytes).map_err(|_| "Utf8: not UTF-8".to_string())
}

const BVH_SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0.0 90.0 0.0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Spine\n\t{\n\t\tOFFSET 0.0 10.0 0.0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tJOINT Head\n\t\t{\n\t\t\tOFFSET 0 12.5 1e-3\n\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET 0 5 0\n\t\t\t}\n\t\t}\n\t}\n\tJOINT LeftUpLeg\n\t{\n\t\tOFFSET 9 0 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -40 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 3\nFrame Time: 0.033333\n0 90 0 0 0 0 1 2 3 4 5 6 7 8 9\n0.5 90.1 0 0 1 0 1 2 3 4 5 6 7 8 9\n1 90.2 0 0 2 0 1 2 3 -4 5 6 7 8 -9.5\n";

#[test]
fn fuzz_bvh() {
    let parsed = bvh::parse(BVH_SMALL).unwrap();
    let seeds = vec![
        BVH_SMALL.as_bytes().to_vec(),
        bvh::to_string(&parsed).into_bytes(),
        BVH_SMALL.replace('\n', "\r\n").into_bytes(),
    ];
    let dict: &[&[u8]] = &[
        b"ROOT ",
        b"JOINT ",
        b"End Site",
        b"{\n",
        b"}\n",
        b"OFFSET ",
        b"CHANNELS ",
        b"CHANNELS 3 Zrotation Xrotation Yrotation",
        b"MOTION\n",
        b"Frames: ",
        b"Frame Time: ",
        b"Xposition ",
        b"Wrotation ",
        b"\n",
        b"\t",
        b"\xef\xbb\xbf",
        b"JOINT j\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    ];
    fuzz("bvh", CI_CASES, seeds, dict, cases_dir(), |b| {
        let t = text(b)?;
        let parsed = bvh::parse(t).map_err(|e| label(&e))?;
        parsed.validate().map_err(|e| label(&e))
    });
}

fn wav_bytes(spec: hound::WavSpec, frames: usize) -> Vec<u8> {
    let mut cursor = std::io::Cursor::new(Vec::new());
    {
        let mut w = hound::WavWriter::new(&mut cursor, spec).unwrap();
        for i in 0..frames * usize::from(spec.channels) {
            let x = ((i as f64) * 0.1).sin() * 0.5;
            match spec.sample_format {
                hound::SampleFormat::Float => w.write_sample(x as f32).unwrap(),
                hound::SampleFormat::Int => {
                    let scale = f64::from((1u32 << (spec.bits_per_sample - 1)) - 1);
                    w.write_sample((x * scale) as i32).unwrap()
                }
            }
        }
        w.finalize().unwrap();
    }
    cursor.into_inner()
}

#[test]
fn fuzz_wav() {
    let spec = |channels, sample_rate, bits, format| hound::WavSpec {
        channels,
        sample_rate,
        bits_per_sample: bits,
        sample_format: format,
    };
    use hound::SampleFormat::{Float, Int};
    let seeds = vec![
        wav_bytes(spec(1, 16000, 16, Int), 64),
        wav_bytes(spec(2, 44100, 24, Int), 40),
        wav_bytes(spec(1, 48000, 32, Float), 48),
        wav_bytes(spec(3, 8000, 8, Int), 30),
    ];
    let dict: &[&[u8]] = &[
        b"RIFF",
        b"WAVE",
        b"fmt ",
        b"data",
        b"LIST",
        b"fact",
        b"\xff\xff\xff\xff",
    ];
    fuzz("wav", CI_CASES, seeds, dict, cases_dir(), |b| {
        decode_wav(b, Path::new("x.wav"))
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}

/// A version 1.0 `.npy` file of `values` with dtype `descr` and `shape`.
fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

#[test]
fn fuzz_tokens_npy() {
    let i64s: Vec<u8> = (0..12i64).flat_map(|v| (v * 37).to_le_bytes()).collect();
    let u16s: Vec<u8> = (0..9u16).flat_map(|v| (v * 3).to_le_bytes()).collect();
    let i32s: Vec<u8> = (0..5i32).flat_map(|v| (v - 1).to_le_bytes()).collect();
    let seeds = vec![
        npy("<i8", "(12,)", &i64s),
        npy("<u2", "(1, 9)", &u16s),
        npy("<i4", "(5, 1)", &i32s),
        npy("|u1", "(4,)", &[1, 2, 3, 4]),
        npy("<f4", "(2,)", &[0; 8]),
    ];
    let dict: &[&[u8]] = &[
        b"'descr'",
        b"'shape'",
        b"'fortran_order': True",
        b"(",
        b")",
        b",",
        b"<i8",
        b">i8",
        b"<u4",
        b"|b1",
        b"<c16",
        b"[('a', '<i4')]",
        b"(1000000000000,)",
        b"(4294967296, 4294967296)",
    ];
    fuzz("tokens_npy", CI_CASES, seeds, dict, cases_dir(), |b| {
        parse_tokens(b, Path::new("x.tokens.npy"))
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}

#[test]
fn fuzz_codebook() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("codebook.toml");
    let row = |k: usize| std::array::from_fn(|i| ((i * 7 + k * 3) % 11) as f64 / 3.0 - 1.5);
    let book = Codebook {
        mean: row(0),
        std: std::array::from_fn(|i| 0.5 + i as f64 / 10.0),
        centroids: (1..4).map(row).collect(),
        seed: 7,
    };
    book.save(&path).unwrap();
    let seeds = vec![std::fs::read(&path).unwrap()];
    let dict: &[&[u8]] = &[
        b"format = ",
        b"version = ",
        b"features = ",
        MFCC_FEATURES.as_bytes(),
        b"centroids = [",
        b"mean = [",
        b"std = [",
        b"[[",
        b"]]",
        b"nan",
        b"-inf",
        b"0.0, ",
    ];
    assert_eq!(book.centroids[0].len(), MFCC_DIM);
    fuzz("codebook", CI_CASES, seeds, dict, cases_dir(), |b| {
        Codebook::from_toml(text(b)?, Path::new("codebook.toml"))
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}

#[test]
fn fuzz_joint_map() {
    let seeds = JointMap::builtins()
        .iter()
        .map(|m| m.to_toml().into_bytes())
        .collect();
    let dict: &[&[u8]] = &[
        b"name = ",
        b"[joints]\n",
        b"\"Hips\" = ",
        b"\"mixamorig:Hips\"",
        b" = \"\"\n",
        b"[[",
        b"]]",
        b"\"\\u0000\"",
    ];
    fuzz("joint_map", CI_CASES, seeds, dict, cases_dir(), |b| {
        JointMap::from_toml(text(b)?, "map.toml")
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}

#[test]
fn fuzz_prepare_config() {
    use dyad_data::dataset::prepare::PrepareConfig;
    let seeds = vec![
        toml::to_string(&PrepareConfig::default())
            .unwrap()
            .into_bytes(),
    ];
    let dict: &[&[u8]] = &[b" = ", b"[", b"]", b"true", b"\"", b"-1", b"nan"];
    fuzz("prepare_config", CI_CASES, seeds, dict, cases_dir(), |b| {
        toml::from_str::<PrepareConfig>(text(b)?)
            .map(|_| ())
            .map_err(|e| format!("Toml: {}", e.message()))
    });
}

fn tiny_clip(persons: usize, frames: usize) -> ClipData {
    let track = |p: usize| PersonTrack {
        motion: (0..frames * MOTION_DIM)
            .map(|i| (i + p) as f32 * 0.01)
            .collect(),
        speech: (0..frames * SPEECH_DIM).map(|i| i as f32 * -0.5).collect(),
        trajectory: (0..frames * TRAJ_DIM).map(|i| i as f32).collect(),
    };
    ClipData {
        name: "clip".into(),
        split: Split::Train,
        persons: (0..persons).map(track).collect(),
    }
}

fn entry_of(clip: &ClipData) -> ClipEntry {
    ClipEntry {
        name: clip.name.clone(),
        kind: dyad_data::dataset::DatasetKind::Synth,
        split: clip.split,
        persons: clip.persons.len(),
        frames: clip.frames(),
        file: "clips/clip.bin".into(),
    }
}

#[test]
fn fuzz_cache_header() {
    let clip = tiny_clip(2, 3);
    let header = CacheHeader {
        format_version: dyad_data::dataset::cache::CACHE_VERSION,
        fingerprint: 0x1234_5678_9abc_def0,
        dyad_version: "0.1.0".into(),
        kind: dyad_data::dataset::DatasetKind::Interact,
        root: "/data/interact".into(),
        config: serde_json::json!({"fps": 30.0, "seed": 0}),
        clips: vec![entry_of(&clip), entry_of(&tiny_clip(1, 1))],
        stats: None,
        synth_generator: None,
    };
    let seeds = vec![serde_json::to_vec_pretty(&header).unwrap()];
    let dict: &[&[u8]] = &[
        b"\"format_version\": ",
        b"\"clips\": [",
        b"\"frames\": 1000000000000",
        b"\"persons\": 18446744073709551615",
        b"\"split\": \"test\"",
        b"\"kind\": \"beat\"",
        b"null",
        b"{\"a\":",
    ];
    fuzz("cache_header", CI_CASES, seeds, dict, cases_dir(), |b| {
        CacheHeader::from_json(text(b)?, Path::new("cache.json"))
            .map(|_| ())
            .map_err(|e| label(&e))
    });
}

#[test]
fn fuzz_cache_clip() {
    let seeds = vec![encode_clip(&tiny_clip(2, 3)), encode_clip(&tiny_clip(1, 1))];
    fuzz(
        "cache_clip",
        CI_CASES,
        seeds,
        &[b"DYADCLIP"],
        cases_dir(),
        |b| {
            // For half the inputs the header's claim is the clip's own counts (what a consistent
            // but hostile cache.json says, e.g. 2^32-1 persons), for the rest a valid header.
            let word = |i: usize| {
                b.get(8 + 4 * i..12 + 4 * i)
                    .map_or(1, |w| u32::from_le_bytes(w.try_into().unwrap()) as usize)
            };
            let mut entry = entry_of(&tiny_clip(2, 3));
            if b.len() % 2 == 0 {
                (entry.persons, entry.frames) = (word(1), word(2));
            }
            decode_clip(b, &entry, Path::new("clips/clip.bin"))
                .map(|_| ())
                .map_err(|e| label(&e))
        },
    );
}
