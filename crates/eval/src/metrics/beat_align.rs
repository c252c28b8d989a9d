//! Beat alignment (BA): do the speed minima of the upper body fall on the speech's onsets?
//!
//! Audio beats are the onsets of SPEC 3.2, detected on the whole clip by dyad-data's
//! librosa-matching [`onset_detect`] (`onset_strength` + `onset_detect` defaults, 16 kHz,
//! one frame per motion frame) — [`audio_beats`]. Kinematic beats per joint
//! ([`kinematic_beats`]) are the strict local minima of its speed within +-7 frames, as
//! `scipy.signal.argrelmin(speed, order=7)` finds them (the first and last frame are never
//! minima). The speech variant of BEAT / EMAGE then scores each audio beat by how close the
//! nearest kinematic beat is.

use dyad_data::audio::AudioError;
use dyad_data::audio::onset::onset_detect;
use dyad_data::audio::resample::{PIPELINE_RATE, to_pipeline_rate};
use dyad_data::audio::stft::Framing;
use dyad_data::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

use super::check_clips;
use crate::error::MetricError;
use crate::positions::{JointPositions, PersonSample};

/// FFT size of the onset spectrogram at 16 kHz (SPEC 3.2).
pub const ONSET_N_FFT: usize = 2048;

/// What the Gaussian scores are averaged over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeatAverage {
    /// Speech variant (BEAT / EMAGE, the default): mean over audio beats of the distance to
    /// the nearest kinematic beat.
    AudioBeats,
    /// AIST++ variant: mean over kinematic beats of the distance to the nearest audio beat.
    KinematicBeats,
}

/// Parameters of BA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeatAlignConfig {
    /// Width of the Gaussian score, seconds.
    pub sigma_s: f64,
    /// Half-width of the local-minimum window, frames.
    pub window: usize,
    pub average: BeatAverage,
}

impl Default for BeatAlignConfig {
    fn default() -> Self {
        Self {
            sigma_s: 0.3,
            window: 7,
            average: BeatAverage::AudioBeats,
        }
    }
}

/// Onset frames of speech `samples` (any rate; resampled to 16 kHz) at `fps` motion frames per
/// second, limited to the first `frames` frames.
pub fn audio_beats(
    samples: &[f32],
    sample_rate: u32,
    fps: u32,
    frames: usize,
) -> Result<Vec<usize>, AudioError> {
    let samples = to_pipeline_rate(samples, sample_rate)?;
    let framing = Framing::new(PIPELINE_RATE, fps)?;
    let onsets = onset_detect(&samples, framing, ONSET_N_FFT)?;
    Ok(onsets
        .iter()
        .enumerate()
        .filter(|&(f, &on)| on && f < frames)
        .map(|(f, _)| f)
        .collect())
}

/// Speed of joint `j` per frame, m/s: central differences `|p[f+1] - p[f-1]| * fps / 2`,
/// one-sided at the two ends (as `numpy.gradient`).
pub fn joint_speed(clip: &JointPositions, j: usize) -> Vec<f64> {
    let n = clip.frames();
    let fps = clip.fps();
    (0..n)
        .map(|f| match (f.checked_sub(1), (f + 1 < n).then_some(f + 1)) {
            (Some(a), Some(b)) => (clip.at(b, j) - clip.at(a, j)).norm() * fps / 2.0,
            (None, Some(b)) => (clip.at(b, j) - clip.at(f, j)).norm() * fps,
            (Some(a), None) => (clip.at(f, j) - clip.at(a, j)).norm() * fps,
            (None, None) => 0.0,
        })
        .collect()
}

/// Frames that are strict minima of `speed` within `+-window` frames
/// (`scipy.signal.argrelmin(speed, order=window)`, `mode="clip"`).
pub fn kinematic_beats(speed: &[f64], window: usize) -> Vec<usize> {
    let n = speed.len();
    (1..n.saturating_sub(1))
        .filter(|&f| {
            let lo = f.saturating_sub(window);
            let hi = (f + window).min(n - 1);
            (lo..=hi).all(|g| g == f || speed[f] < speed[g])
        })
        .collect()
}

/// Mean over `from` of `exp(-d^2 / (2 sigma^2))`, `d` the time to the nearest frame of `to`;
/// 0 when `to` is empty, `None` when `from` is.
fn gaussian_score(from: &[usize], to: &[usize], fps: f64, sigma: f64) -> Option<f64> {
    if from.is_empty() {
        return None;
    }
    let sum: f64 = from
        .iter()
        .map(|&b| {
            to.iter()
                .map(|&k| (b as f64 - k as f64).abs() / fps)
                .fold(f64::INFINITY, f64::min)
        })
        .map(|d| (-d * d / (2.0 * sigma * sigma)).exp())
        .sum();
    Some(sum / from.len() as f64)
}

/// BA of one person: the mean over the 11 upper-body joints (Spine2, Neck, Head and per side
/// Shoulder, Arm, ForeArm, Hand: [`Skeleton::upper_body`]) of the per-joint score. `None` when
/// there is nothing to average over (no audio beat in the clip for the speech variant).
pub fn person_beat_align(
    skeleton: &Skeleton,
    person: &PersonSample,
    config: &BeatAlignConfig,
) -> Result<Option<f64>, MetricError> {
    let joints = skeleton.upper_body();
    if joints.len() != 11 {
        return Err(MetricError::Invalid {
            metric: "BA",
            message: format!(
                "the skeleton has {} of the 11 upper-body joints",
                joints.len()
            ),
        });
    }
    let clip = &person.positions;
    let fps = clip.fps();
    let audio: Vec<usize> = person
        .audio_beats
        .iter()
        .copied()
        .filter(|&b| b < clip.frames())
        .collect();
    let mut total = 0.0;
    for &j in &joints {
        let kin = kinematic_beats(&joint_speed(clip, j), config.window);
        let score = match config.average {
            BeatAverage::AudioBeats => gaussian_score(&audio, &kin, fps, config.sigma_s),
            BeatAverage::KinematicBeats => {
                gaussian_score(&kin, &audio, fps, config.sigma_s).or(Some(0.0))
            }
        };
        match score {
            Some(s) => total += s,
            None => return Ok(None),
        }
    }
    Ok(Some(total / joints.len() as f64))
}

/// **BA** (beat alignment, speech variant as in BEAT / EMAGE; SPEC 7): per person and
/// upper-body joint, `mean over audio beats of exp(-d^2 / (2 sigma^2))` with `d` the time
/// (s) from the audio beat to the nearest kinematic beat of that joint and `sigma = 0.3 s`
/// (a joint without kinematic beats scores 0); per person the mean over the 11 joints
/// ([`person_beat_align`]); BA is the mean over the persons (every person of every clip)
/// that have audio beats.
///
/// Unit: a score in [0, 1]. Direction: higher is better.
pub fn beat_align(
    skeleton: &Skeleton,
    persons: &[&PersonSample],
    config: &BeatAlignConfig,
) -> Result<f64, MetricError> {
    check_clips("BA", skeleton, persons.iter().map(|p| &p.positions))?;
    let mut scores = Vec::new();
    for p in persons {
        if let Some(s) = person_beat_align(skeleton, p, config)? {
            scores.push(s);
        }
    }
    if scores.is_empty() {
        return Err(MetricError::TooFew {
            metric: "BA",
            what: "persons with audio beats",
            need: 1,
            got: 0,
        });
    }
    Ok(scores.iter().sum::<f64>() / scores.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argrelmin_semantics() {
        // Minima at 3 (strict), a plateau at 7-8 (not strict: no beat), ends never.
        let s = [0.0, 1.0, 2.0, 0.5, 2.0, 3.0, 2.0, 1.0, 1.0, 2.0, 0.1];
        assert_eq!(kinematic_beats(&s, 2), vec![3]);
        assert!(kinematic_beats(&[1.0; 20], 7).is_empty());
    }

    #[test]
    fn score_without_kinematic_beats_is_zero() {
        assert_eq!(gaussian_score(&[3, 9], &[], 30.0, 0.3), Some(0.0));
        assert_eq!(gaussian_score(&[], &[4], 30.0, 0.3), None);
    }
}
