//! Writing a generation to disk in the layout `dyad metrics` reads (SPEC 6, 7):
//!
//! ```text
//! <dir>/<name>.a.bvh  <name>.b.bvh    both persons on the 65-joint rig, 30 fps, centimetres
//! <dir>/<name>.a.wav  <name>.b.wav    their audio at 16 kHz mono, padded to the common length
//! <dir>/motion.npz                    raw feature rows: a, b [frames, 395]; speech_a, speech_b [frames, 29]
//! <dir>/timing.json                   per-window compute time, real-time factor, misses, latency
//! ```
//!
//! Every file is written atomically (temporary file + rename), after all generation work is
//! done, so a failed run leaves nothing half-written.

use std::io::Write;
use std::path::{Path, PathBuf};

use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, decode_motion_frame};
use dyad_data::motion::Motion;
use dyad_data::rotation::EulerOrder;
use dyad_data::skeleton::Skeleton;
use dyad_fs::atomic::write_atomic;

use crate::error::RuntimeError;
use crate::offline::Generated;

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> RuntimeError {
    let path = path.to_path_buf();
    move |source| RuntimeError::Write { path, source }
}

/// Frames as a [`Motion`] on the rig.
pub fn to_motion(rows: &[Vec<f32>], fps: f64) -> Result<Motion, RuntimeError> {
    let skeleton = Skeleton::mixamo();
    let mut rotations = Vec::with_capacity(rows.len() * skeleton.len());
    let mut roots = Vec::with_capacity(rows.len());
    for row in rows {
        let f = decode_motion_frame(row);
        rotations.extend(f.rotations);
        roots.push(f.root);
    }
    Motion::new(skeleton, fps, rotations, roots)
        .map_err(|e| RuntimeError::Input(format!("building the output motion: {e}")))
}

/// Writes a BVH of `rows` (centimetres, XYZ Euler channels, as Mixamo exports).
pub fn write_bvh(path: &Path, rows: &[Vec<f32>], fps: f64) -> Result<(), RuntimeError> {
    let bvh = to_motion(rows, fps)?.to_bvh(EulerOrder::XYZ, 100.0);
    dyad_data::bvh::write(path, &bvh).map_err(|e| RuntimeError::File {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Writes 16 kHz mono 16-bit PCM.
pub fn write_wav(path: &Path, samples: &[f32]) -> Result<(), RuntimeError> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: dyad_data::audio::resample::PIPELINE_RATE,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut w = hound::WavWriter::new(&mut bytes, spec).map_err(|e| RuntimeError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        for &s in samples {
            let v = (f64::from(s).clamp(-1.0, 1.0) * 32767.0).round() as i16;
            w.write_sample(v).map_err(|e| RuntimeError::File {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        }
        w.finalize().map_err(|e| RuntimeError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    }
    write_atomic(path, &bytes.into_inner()).map_err(write_err(path))
}

/// One little-endian f32 `.npy` array of `shape` (npyz's writer: the header numpy reads).
fn npy(values: &[f32], shape: [usize; 2]) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut out = Vec::with_capacity(128 + values.len() * 4);
    let mut writer = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[shape[0] as u64, shape[1] as u64])
        .writer(&mut out)
        .begin_nd()?;
    writer.extend(values.iter().copied())?;
    writer.finish()?;
    Ok(out)
}

/// Writes `motion.npz` (stored, uncompressed zip of `.npy` arrays; `numpy.load` opens it).
/// The arrays are npyz's; the zip is ours, as npyz's example without its `npz` feature does:
/// that feature turns on all of `zip`'s default features (bzip2 and zstd, two C libraries).
pub fn write_npz(path: &Path, arrays: &[(&str, Vec<f32>, [usize; 2])]) -> Result<(), RuntimeError> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut bytes);
        let options = zip::write::FileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(true);
        for (name, values, shape) in arrays {
            let bad = |e: zip::result::ZipError| RuntimeError::File {
                path: path.to_path_buf(),
                reason: e.to_string(),
            };
            zip.start_file(format!("{name}.npy"), options)
                .map_err(bad)?;
            let array = npy(values, *shape).map_err(write_err(path))?;
            zip.write_all(&array).map_err(write_err(path))?;
        }
        zip.finish().map_err(|e| RuntimeError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    }
    write_atomic(path, &bytes.into_inner()).map_err(write_err(path))
}

/// The files [`write_generation`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    pub bvh: [PathBuf; 2],
    pub wav: [PathBuf; 2],
    pub npz: PathBuf,
    pub timing: PathBuf,
}

/// Writes a generation as `<dir>/<name>.{a,b}.{bvh,wav}`, `motion.npz`, `timing.json`.
pub fn write_generation(
    dir: &Path,
    name: &str,
    generated: &Generated,
    fps: f64,
    extra_timing: serde_json::Value,
) -> Result<Written, RuntimeError> {
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let bvh = [
        dir.join(format!("{name}.a.bvh")),
        dir.join(format!("{name}.b.bvh")),
    ];
    let wav = [
        dir.join(format!("{name}.a.wav")),
        dir.join(format!("{name}.b.wav")),
    ];
    for i in 0..2 {
        write_bvh(&bvh[i], &generated.frames[i], fps)?;
        write_wav(&wav[i], &generated.audio[i])?;
    }
    let frames = generated.frames[0].len();
    let flat = |rows: &[Vec<f32>]| rows.iter().flatten().copied().collect::<Vec<f32>>();
    let npz = dir.join("motion.npz");
    write_npz(
        &npz,
        &[
            ("a", flat(&generated.frames[0]), [frames, MOTION_DIM]),
            ("b", flat(&generated.frames[1]), [frames, MOTION_DIM]),
            (
                "speech_a",
                generated.speech[0].clone(),
                [generated.speech[0].len() / SPEECH_DIM, SPEECH_DIM],
            ),
            (
                "speech_b",
                generated.speech[1].clone(),
                [generated.speech[1].len() / SPEECH_DIM, SPEECH_DIM],
            ),
        ],
    )?;
    let timing = dir.join("timing.json");
    let json = serde_json::json!({
        "summary": generated.latency,
        "windows": generated.timings.iter().map(|t| serde_json::json!({
            "window": t.window,
            "start_frame": t.start_frame,
            "played_frames": t.played_frames,
            "compute_ms": t.compute_seconds * 1e3,
            "trajectory_ms": t.trajectory_seconds * 1e3,
            "real_time_factor": t.real_time_factor(),
            "missed_deadline": t.missed_deadline(),
        })).collect::<Vec<_>>(),
        "notes": generated.notes,
        "run": extra_timing,
    });
    write_atomic(
        &timing,
        &serde_json::to_vec_pretty(&json).expect("timing serialises"),
    )
    .map_err(write_err(&timing))?;
    Ok(Written {
        bvh,
        wav,
        npz,
        timing,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_arrays_read_back_with_their_shape_and_values() {
        let bytes = npy(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [2, 3]).unwrap();
        // numpy's format 1.0: the magic, then a header padded so the data is 64-byte aligned.
        assert!(bytes.starts_with(b"\x93NUMPY\x01\x00"));
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        // npyz writes the shape tuple with a trailing comma, `(2, 3, )`; numpy and the
        // gpu check's `ast.literal_eval` read it as `(2, 3)`.
        assert!(
            header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3, ), }")
                && header.ends_with('\n'),
            "{header}"
        );
        assert_eq!(bytes.len(), 10 + header_len + 24);
        let file = npyz::NpyFile::new(&bytes[..]).unwrap();
        assert_eq!(file.shape(), &[2, 3]);
        assert_eq!(
            file.into_vec::<f32>().unwrap(),
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
    }

    #[test]
    fn npz_members_are_the_named_arrays() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.npz");
        write_npz(
            &path,
            &[
                ("a", vec![0.5; 6], [3, 2]),
                ("speech_a", vec![-1.0; 4], [1, 4]),
            ],
        )
        .unwrap();
        let mut zip = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        let mut names: Vec<String> = zip.file_names().map(str::to_string).collect();
        names.sort();
        assert_eq!(names, ["a.npy", "speech_a.npy"]);
        let member = zip.by_name("speech_a.npy").unwrap();
        let file = npyz::NpyFile::new(member).unwrap();
        assert_eq!(file.shape(), &[1, 4]);
        assert_eq!(file.into_vec::<f32>().unwrap(), [-1.0; 4]);
    }
}
