//! Whole-clip generation for the sequence-level baselines (LDA-single, LDA-dual;
//! `dyad_model::sequence`): not auto-regressive, one diffusion over every frame of the clip.
//!
//! Data flow: each voice -> 16 kHz -> dyad-data's feature extractor (the rows the streaming
//! runtime reads) -> speech rows `[T, 29]`, the shorter voice padded with the silence row to
//! the longer one's T frames. LDA-single: per person one 8-step diffusion `[1, T, 395]` from
//! its own speech only, with its own noise stream (keyed by the seed and the person), so a
//! person's motion does not depend on the other voice at all. LDA-dual: one diffusion
//! `[1, T, 790]` from A's and B's speech, both persons in one frame (no classifier-free
//! guidance: the dual baseline is the plain conditional model). The sequences come out in the
//! model's window frame (root near the origin, a facing the model chose) and are placed rigidly
//! at the start placements: LDA-single per person (first frame at that person's position and
//! facing), LDA-dual with the one transform that puts A's first frame at A's placement, so the
//! pair's arrangement is the model's.

use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use dyad_data::audio::extractor::FeatureConfig;
use dyad_data::audio::resample::{PIPELINE_RATE, resample};
use dyad_data::audio::streaming::StreamingExtractor;
use dyad_data::audio::tokens::TokenSource;
use dyad_data::dataset::Normalisation;
use dyad_data::dataset::trajectory::row_yaw;
use dyad_data::dataset::window::item_rng;
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM};
use dyad_data::skeleton::Skeleton;
use dyad_model::{MotionArchitecture, MotionDenoiser, SequenceConditions};

use crate::error::RuntimeError;
use crate::latency::{LatencyReport, StepTiming};
use crate::offline::{Generated, Voice};
use crate::rows::{Placement, canonical_row, root_path, root_xz};
use crate::session::Runtime;
use crate::stream::silence_row;

/// Key of the sequence generator's noise streams (distinct from the data streams' epochs).
const NOISE_STREAM: u64 = 0x5E0_0000_0000;

/// One voice's speech rows over the whole clip, flattened `[frames * 29]`, and its 16 kHz
/// audio.
fn speech_rows(
    voice: &Voice,
    features: &FeatureConfig,
    tokens: TokenSource,
) -> Result<(Vec<f32>, Vec<f32>), RuntimeError> {
    let pcm = &voice.pcm;
    let audio = if pcm.sample_rate == PIPELINE_RATE {
        pcm.samples.clone()
    } else {
        resample(&pcm.samples, pcm.sample_rate, PIPELINE_RATE)?
    };
    let mut extractor = StreamingExtractor::new(PIPELINE_RATE, features, tokens)?;
    extractor.push(&audio)?;
    extractor.finish();
    let rows = std::iter::from_fn(|| extractor.pop())
        .flat_map(|row| row.speech_row())
        .collect();
    Ok((rows, audio))
}

/// Where a motion row stands and faces (as the evaluation's ground-truth placements).
pub fn placement_of(skeleton: &Skeleton, row: &[f32]) -> Placement {
    let (x, z) = root_xz(row);
    let yaw = row_yaw(&root_path(skeleton, &[row.to_vec()])[0]);
    Placement { x, z, yaw }
}

/// Moves `rows` rigidly (about the vertical) so that a motion whose first frame is at `from`
/// starts at `to`.
pub fn place(rows: &mut [Vec<f32>], from: Placement, to: Placement) {
    let turn = Normalisation {
        origin_x: from.x,
        origin_z: from.z,
        yaw: to.yaw - from.yaw,
    };
    let shift = Normalisation {
        origin_x: to.x,
        origin_z: to.z,
        yaw: 0.0,
    };
    for row in rows.iter_mut() {
        turn.apply_motion(row);
        shift.invert_motion(row);
    }
}

/// `[1, frames, 29]` from flattened rows.
fn speech_tensor(rows: &[f32], frames: usize, device: &burn::tensor::Device) -> Tensor<3> {
    Tensor::from_data(
        TensorData::new(rows.to_vec(), [1, frames, SPEECH_DIM]),
        device,
    )
}

/// Rows `[frames][width]` of a `[1, frames, width]` tensor, each 395-wide part made canonical.
fn rows_of(x: Tensor<3>) -> Vec<Vec<f32>> {
    let [_, _, width] = x.dims();
    let values: Vec<f32> = x.into_data().try_to_vec().expect("f32 samples");
    values
        .chunks_exact(width)
        .map(|r| r.chunks_exact(MOTION_DIM).flat_map(canonical_row).collect())
        .collect()
}

/// Generates both persons of a clip with a sequence-level model (module docs) and places them
/// at `start`. `progress(done, total)` is called after each diffusion (frames finished).
pub fn generate_sequence(
    runtime: &Runtime,
    voices: [&Voice; 2],
    start: [Placement; 2],
    seed: u64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Generated, RuntimeError> {
    let model: &MotionDenoiser = runtime
        .models
        .motion
        .as_ref()
        .ok_or_else(|| RuntimeError::Input("the model holds no motion denoiser".into()))?;
    let architecture = model.config.architecture;
    if !architecture.is_sequence() {
        return Err(RuntimeError::Input(format!(
            "{} is an auto-regressive model; whole-clip generation is for the sequence-level baselines",
            runtime.models.dir.display()
        )));
    }
    let manifest = &runtime.models.manifest;
    let (fps, device) = (manifest.fps, &runtime.device);
    let diffusion = manifest.diffusion.init()?;
    let skeleton = Skeleton::mixamo();
    let mut notes = Vec::new();
    let mut speech = [Vec::new(), Vec::new()];
    let mut audio = [Vec::new(), Vec::new()];
    let mut silence = [[0.0; SPEECH_DIM]; 2];
    for (i, voice) in voices.iter().enumerate() {
        let tokens = match &voice.tokens {
            Some(t) => TokenSource::Precomputed(t.clone()),
            None => runtime.tokens(),
        };
        silence[i] = silence_row(&manifest.features, &tokens)?;
        (speech[i], audio[i]) = speech_rows(voice, &manifest.features, tokens)?;
        if voice.is_silent() {
            notes.push(format!("{}: the audio is silent", voice.name));
        }
    }
    let total = speech
        .iter()
        .map(|r| r.len() / SPEECH_DIM)
        .max()
        .unwrap_or(0);
    if total == 0 {
        return Err(RuntimeError::Input(
            "the audio is shorter than one motion frame".into(),
        ));
    }
    // The shorter voice is padded with its silence row to the longer one's frames.
    for (rows, silence) in speech.iter_mut().zip(&silence) {
        while rows.len() < total * SPEECH_DIM {
            rows.extend_from_slice(silence);
        }
    }
    let want = (total as f64 / fps * f64::from(PIPELINE_RATE)).round() as usize;
    for a in audio.iter_mut() {
        a.resize(want.max(a.len()), 0.0);
    }

    let mut timings = Vec::new();
    let mut diffuse = |width: usize,
                       conditions: SequenceConditions,
                       stream: u64|
     -> Result<Vec<Vec<f32>>, RuntimeError> {
        let began = Instant::now();
        let mut rng = item_rng(seed, NOISE_STREAM, stream);
        let x = diffusion.sample([1, total, width], &mut rng, device, |x_t, t| {
            model.forward_sequence(x_t, t, &conditions)
        })?;
        let rows = rows_of(x);
        timings.push(StepTiming {
            window: timings.len() as u64,
            start_frame: 0,
            played_frames: total,
            compute_seconds: began.elapsed().as_secs_f64(),
            trajectory_seconds: 0.0,
            played_seconds: total as f64 / fps,
        });
        Ok(rows)
    };
    let frames: [Vec<Vec<f32>>; 2] = match architecture {
        MotionArchitecture::SequenceDual => {
            let conditions = SequenceConditions {
                speech: speech_tensor(&speech[0], total, device),
                partner_speech: Some(speech_tensor(&speech[1], total, device)),
                partner_masked: None,
                offsets: vec![0],
            };
            let rows = diffuse(2 * MOTION_DIM, conditions, 2)?;
            progress(total, total);
            let mut persons: [Vec<Vec<f32>>; 2] = std::array::from_fn(|p| {
                rows.iter()
                    .map(|r| r[p * MOTION_DIM..(p + 1) * MOTION_DIM].to_vec())
                    .collect()
            });
            let from = placement_of(&skeleton, &persons[0][0]);
            for person in persons.iter_mut() {
                place(person, from, start[0]);
            }
            persons
        }
        _ => {
            let mut persons = [Vec::new(), Vec::new()];
            for p in 0..2 {
                let conditions = SequenceConditions {
                    speech: speech_tensor(&speech[p], total, device),
                    partner_speech: None,
                    partner_masked: None,
                    offsets: vec![0],
                };
                let mut rows = diffuse(MOTION_DIM, conditions, p as u64)?;
                let from = placement_of(&skeleton, &rows[0]);
                place(&mut rows, from, start[p]);
                persons[p] = rows;
                progress(total * (p + 1) / 2, total);
            }
            persons
        }
    };
    let latency = LatencyReport::new(&timings, total as f64 / fps, 0.0, &runtime.backend);
    Ok(Generated {
        frames,
        speech,
        audio,
        latency,
        timings,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::rest_row;

    #[test]
    fn placing_moves_the_first_frame_onto_the_target() {
        let skeleton = Skeleton::mixamo();
        let from = Placement {
            x: 0.3,
            z: -0.2,
            yaw: 0.4,
        };
        let to = Placement {
            x: -1.5,
            z: 2.0,
            yaw: -2.0,
        };
        let mut rows = vec![rest_row(&skeleton, from), rest_row(&skeleton, from)];
        // The second frame one metre ahead along the first frame's facing (+Z turned by yaw).
        rows[1][dyad_data::layout::ROOT.start] += from.yaw.sin() as f32;
        rows[1][dyad_data::layout::ROOT.start + 2] += from.yaw.cos() as f32;
        let got_from = placement_of(&skeleton, &rows[0]);
        assert!((got_from.yaw - from.yaw).abs() < 1e-4, "{got_from:?}");
        place(&mut rows, got_from, to);
        let got = placement_of(&skeleton, &rows[0]);
        assert!(
            (got.x - to.x).abs() < 1e-5 && (got.z - to.z).abs() < 1e-5,
            "{got:?}"
        );
        assert!((got.yaw - to.yaw).abs() < 1e-4, "{got:?}");
        // The step forward is still along the (new) facing.
        let (x1, z1) = root_xz(&rows[1]);
        assert!((x1 - to.x - to.yaw.sin()).abs() < 1e-4, "{x1}");
        assert!((z1 - to.z - to.yaw.cos()).abs() < 1e-4, "{z1}");
    }
}
