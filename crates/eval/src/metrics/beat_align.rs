//! Beat alignment (BA): do the speed minima of the upper body fall on the speech's onsets?
//!
//! Audio beats are offline, whole-clip onsets as a user of librosa gets them, and as BEAT /
//! EMAGE's BA reads them: `librosa.onset.onset_detect(y, sr=16000, hop_length=512,
//! units="time")` (librosa's default hop and `n_fft` 2048; whole-clip dB floor and envelope
//! scaling, librosa's peak picking), dyad-data's golden-tested [`onset_times_hop`]; each onset
//! time goes to the nearest motion frame — [`audio_beats`]. (The models' rhythm feature reads
//! the causal, frame-aligned onsets of the feature pipeline instead; `docs/metrics.md`.) Kinematic beats per joint
//! ([`kinematic_beats`]) are the strict local minima of its speed within +-7 frames, as
//! `scipy.signal.argrelmin(speed, order=7)` finds them (the first and last frame are never
//! minima). The speech variant of BEAT / EMAGE then scores each audio beat by how close the
//! nearest kinematic beat is.

use dyad_data::audio::AudioError;
use dyad_data::audio::onset::{LIBROSA_HOP, onset_times_hop};
use dyad_data::audio::resample::{PIPELINE_RATE, to_pipeline_rate};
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
    /// BA_rand: how many seeded draws of uniformly placed onsets its mean is over (K).
    pub random_draws: usize,
    /// BA_rand: the seed of the draws (each person's draws also hash its own beats).
    pub random_seed: u64,
}

impl Default for BeatAlignConfig {
    fn default() -> Self {
        Self {
            sigma_s: 0.3,
            window: 7,
            average: BeatAverage::AudioBeats,
            random_draws: 20,
            random_seed: 0,
        }
    }
}

/// Hop of the onset detection at 16 kHz: librosa's default, 512 samples (32 ms).
pub const ONSET_HOP: usize = LIBROSA_HOP;

/// Onset frames of speech `samples` (any rate; resampled to 16 kHz) at `fps` motion frames per
/// second, limited to the first `frames` frames: the librosa onset times (module docs), each
/// rounded to the nearest motion frame, duplicates merged.
pub fn audio_beats(
    samples: &[f32],
    sample_rate: u32,
    fps: u32,
    frames: usize,
) -> Result<Vec<usize>, AudioError> {
    let samples = to_pipeline_rate(samples, sample_rate)?;
    let times = onset_times_hop(&samples, PIPELINE_RATE, ONSET_HOP, ONSET_N_FFT)?;
    let mut beats: Vec<usize> = times
        .iter()
        .map(|t| (t * f64::from(fps)).round() as usize)
        .filter(|&f| f < frames)
        .collect();
    beats.dedup();
    Ok(beats)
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

/// The 11 upper-body joints of BA, or an error naming how many the skeleton has.
fn ba_joints(skeleton: &Skeleton) -> Result<Vec<usize>, MetricError> {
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
    Ok(joints)
}

/// The kinematic beats of each of the 11 upper-body joints of one person (what BA scores any
/// set of audio beats against).
pub fn person_kinematic_beats(
    skeleton: &Skeleton,
    person: &PersonSample,
    config: &BeatAlignConfig,
) -> Result<Vec<Vec<usize>>, MetricError> {
    let clip = &person.positions;
    Ok(ba_joints(skeleton)?
        .into_iter()
        .map(|j| kinematic_beats(&joint_speed(clip, j), config.window))
        .collect())
}

/// The per-person BA of the audio beats `audio` (frames inside the clip) against per-joint
/// kinematic beats `kinematic`: the mean over joints of the per-joint score; `None` when there
/// is nothing to average over (no audio beat for the speech variant).
pub fn score_beats(
    kinematic: &[Vec<usize>],
    audio: &[usize],
    fps: f64,
    config: &BeatAlignConfig,
) -> Option<f64> {
    let mut total = 0.0;
    for kin in kinematic {
        total += match config.average {
            BeatAverage::AudioBeats => gaussian_score(audio, kin, fps, config.sigma_s)?,
            BeatAverage::KinematicBeats => {
                gaussian_score(kin, audio, fps, config.sigma_s).unwrap_or(0.0)
            }
        };
    }
    Some(total / kinematic.len() as f64)
}

/// The person's audio beats that fall inside its clip.
pub fn beats_in_clip(person: &PersonSample) -> Vec<usize> {
    let frames = person.positions.frames();
    person
        .audio_beats
        .iter()
        .copied()
        .filter(|&b| b < frames)
        .collect()
}

/// BA of one person: the mean over the 11 upper-body joints (Spine2, Neck, Head and per side
/// Shoulder, Arm, ForeArm, Hand: [`Skeleton::upper_body`]) of the per-joint score. `None` when
/// there is nothing to average over (no audio beat in the clip for the speech variant).
pub fn person_beat_align(
    skeleton: &Skeleton,
    person: &PersonSample,
    config: &BeatAlignConfig,
) -> Result<Option<f64>, MetricError> {
    let kinematic = person_kinematic_beats(skeleton, person, config)?;
    Ok(score_beats(
        &kinematic,
        &beats_in_clip(person),
        person.positions.fps(),
        config,
    ))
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
