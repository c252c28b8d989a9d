//! The probes' inputs: voices and given motion cut to a common length, and a partner from
//! another clip put where the clip's own partner starts.

use std::path::Path;

use dyad_data::skeleton::Skeleton;
use dyad_runtime::Voice;
use dyad_runtime::sequence::{place, placement_of};

use crate::run::EvalError;

/// Token rate of the 50 Hz speech tokens a voice may carry (`.tokens.npy`).
const TOKEN_FPS: f64 = 50.0;

/// A voice cut (or padded with silence) to `frames` motion frames at `fps`; precomputed
/// tokens are cut with it.
pub fn cut_voice(voice: &Voice, frames: usize, fps: f64) -> Voice {
    let seconds = frames as f64 / fps;
    let mut v = voice.clone();
    let n = (seconds * f64::from(v.pcm.sample_rate)).round() as usize;
    v.pcm.samples.resize(n, 0.0);
    if let Some(t) = v.tokens.as_mut() {
        t.truncate((seconds * TOKEN_FPS).round() as usize);
    }
    v
}

/// Reads a WAV as a voice cut to `frames` frames.
pub fn read_voice(wav: &Path, frames: usize, fps: f64) -> Result<Voice, EvalError> {
    Ok(cut_voice(&Voice::read(wav)?, frames, fps))
}

/// `rows[..frames]` moved rigidly so that its first frame stands and faces where `at`'s
/// first frame does (the swapped partner takes the place of the clip's own).
pub fn placed_like(
    skeleton: &Skeleton,
    rows: &[Vec<f32>],
    at: &[Vec<f32>],
    frames: usize,
) -> Vec<Vec<f32>> {
    let mut out = rows[..frames.min(rows.len())].to_vec();
    if let (Some(first), Some(target)) = (rows.first(), at.first()) {
        place(
            &mut out,
            placement_of(skeleton, first),
            placement_of(skeleton, target),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use dyad_data::audio::wav::Pcm;
    use dyad_runtime::Placement;
    use dyad_runtime::rows::rest_row;

    #[test]
    fn voices_are_cut_and_padded_to_the_frames() {
        let voice = Voice {
            pcm: Pcm {
                samples: vec![0.5; 16_000],
                sample_rate: 16_000,
            },
            tokens: Some(vec![1; 50]),
            name: "v".into(),
        };
        let short = cut_voice(&voice, 15, 30.0);
        assert_eq!(
            (short.pcm.samples.len(), short.tokens.unwrap().len()),
            (8_000, 25)
        );
        let long = cut_voice(&voice, 60, 30.0);
        assert_eq!(long.pcm.samples.len(), 32_000);
        assert_eq!(long.pcm.samples[20_000], 0.0);
    }

    #[test]
    fn a_swapped_partner_starts_where_the_own_one_did() {
        let rig = Skeleton::mixamo();
        let at = |x, z, yaw| rest_row(&rig, Placement { x, z, yaw });
        let donor = vec![at(3.0, 4.0, 0.2), at(3.5, 4.0, 0.2)];
        let own = vec![at(-1.0, 0.5, 1.0)];
        let moved = placed_like(&rig, &donor, &own, 5);
        assert_eq!(moved.len(), 2);
        let p = placement_of(&rig, &moved[0]);
        assert!(
            (p.x + 1.0).abs() < 1e-5 && (p.z - 0.5).abs() < 1e-5,
            "{p:?}"
        );
        assert!((p.yaw - 1.0).abs() < 1e-4, "{p:?}");
        // The donor's second frame was 0.5 m ahead along +x; turned by +0.8 rad with it.
        let q = placement_of(&rig, &moved[1]);
        let step = ((q.x - p.x).powi(2) + (q.z - p.z).powi(2)).sqrt();
        assert!((step - 0.5).abs() < 1e-5, "{step}");
    }
}
