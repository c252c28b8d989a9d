//! Per-feature training statistics for standardisation (issue 12, "Feature scaling").
//!
//! `dyad prepare` computes, over every frame of every person of the cache's *training* clips,
//! the mean and standard deviation of each motion column (395) and each speech column (29),
//! and stores them in the cache header ([`super::cache::CacheHeader::stats`]). A motion model
//! trained with `model.standardise = true` carries them in its architecture (and so in every
//! checkpoint's `inference.json` and export bundle); it sees `(x - mean) / std` and everything
//! it returns is mapped back with `x * std + mean` before FK losses and outputs.
//!
//! Columns that are *not* standardised (mean 0, std 1, i.e. left raw), because their value
//! depends on the window, not on the data, or is not a magnitude:
//! - the root joint's 6D (columns 0..6) and root x / z: each window moves its primary to the
//!   origin and turns both persons by a random yaw ([`super::normalise`]), which prepare does not
//!   know; they stay in [-1, 1] and a few metres;
//! - the speech token column: an index into a learned table.
//!
//! The standard deviation is floored at [`STD_FLOOR`] (0.01, in the column's own unit: 6D
//! entries, metres, 0/1 labels, log-mel). On the synthetic training set (quickstart data,
//! 3,840 person-frames) 215 of the 395 motion columns never move (fingers the synthetic body
//! does not bend; std < 1e-6) and 84 more move with a std below 0.01. Unfloored, such columns
//! would be multiplied by up to 1e6 and a T-pose past at evaluation (or a retargeted pose)
//! that differs from their training constant would reach the model as an enormous input; with
//! 0.01 the T-pose past of `dyad eval` stays within 15 standard units of the training mean
//! (1e-3: 28; 0.05: 10) while the columns that do move keep most of their scaling.

use super::clip::{ClipData, Split};
use crate::layout::{MOTION_DIM, ROOT, SPEECH_DIM, TOKEN};
use serde::{Deserialize, Serialize};

/// Bump when the meaning of the stored statistics changes.
pub const STATS_VERSION: u32 = 1;

/// The smallest standard deviation a column is divided by (module docs).
pub const STD_FLOOR: f32 = 0.01;

/// Motion columns left raw: the root joint's 6D and root x, z (module docs).
pub fn motion_column_is_raw(column: usize) -> bool {
    column < 6 || column == ROOT.start || column == ROOT.start + 2
}

/// Why statistics cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    #[error("feature statistics of version {found}, this dyad reads version {expected}")]
    Version { found: u32, expected: u32 },
    #[error("feature statistics: {field} has {found} columns, the layout has {expected}")]
    Width {
        field: &'static str,
        found: usize,
        expected: usize,
    },
    #[error(
        "feature statistics: {field} column {column} is {value} (a std must be >= {STD_FLOOR}, every value finite)"
    )]
    Value {
        field: &'static str,
        column: usize,
        value: f32,
    },
    #[error("no training frames to compute feature statistics from")]
    Empty,
}

/// Mean and (floored) standard deviation of every motion and speech column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureStats {
    /// [`STATS_VERSION`].
    pub version: u32,
    /// Person-frames the statistics were computed over.
    pub frames: u64,
    /// `[395]` motion column means (0 for raw columns).
    pub motion_mean: Vec<f32>,
    /// `[395]` motion column standard deviations, floored (1 for raw columns).
    pub motion_std: Vec<f32>,
    /// `[29]` speech column means (0 for the token column).
    pub speech_mean: Vec<f32>,
    /// `[29]` speech column standard deviations, floored (1 for the token column).
    pub speech_std: Vec<f32>,
}

/// Running sums of one block of columns (f64: a cache holds millions of frames).
#[derive(Debug, Clone)]
struct Moments {
    count: u64,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Moments {
    fn new(width: usize) -> Self {
        Self {
            count: 0,
            sum: vec![0.0; width],
            sum_sq: vec![0.0; width],
        }
    }

    fn add_rows(&mut self, rows: &[f32]) {
        let width = self.sum.len();
        for row in rows.chunks_exact(width) {
            self.count += 1;
            for (k, &v) in row.iter().enumerate() {
                let v = f64::from(v);
                self.sum[k] += v;
                self.sum_sq[k] += v * v;
            }
        }
    }

    /// Means and floored population standard deviations; `raw(k)` columns get (0, 1).
    fn finish(&self, raw: impl Fn(usize) -> bool) -> (Vec<f32>, Vec<f32>) {
        let n = self.count.max(1) as f64;
        (0..self.sum.len())
            .map(|k| {
                if raw(k) {
                    return (0.0, 1.0);
                }
                let mean = self.sum[k] / n;
                let var = (self.sum_sq[k] / n - mean * mean).max(0.0);
                (mean as f32, (var.sqrt() as f32).max(STD_FLOOR))
            })
            .unzip()
    }
}

/// Accumulates [`FeatureStats`] clip by clip (prepare adds each clip as it writes it).
#[derive(Debug, Clone)]
pub struct StatsAccumulator {
    motion: Moments,
    speech: Moments,
}

impl Default for StatsAccumulator {
    fn default() -> Self {
        Self {
            motion: Moments::new(MOTION_DIM),
            speech: Moments::new(SPEECH_DIM),
        }
    }
}

impl StatsAccumulator {
    /// Adds every person-frame of `clip` if it is a training clip (others are ignored).
    pub fn add(&mut self, clip: &ClipData) {
        if clip.split != Split::Train {
            return;
        }
        for person in &clip.persons {
            self.motion.add_rows(&person.motion);
            self.speech.add_rows(&person.speech);
        }
    }

    /// The statistics of everything added; [`StatsError::Empty`] without training frames.
    pub fn finish(&self) -> Result<FeatureStats, StatsError> {
        if self.motion.count == 0 {
            return Err(StatsError::Empty);
        }
        let (motion_mean, motion_std) = self.motion.finish(motion_column_is_raw);
        let (speech_mean, speech_std) = self.speech.finish(|k| k == TOKEN);
        Ok(FeatureStats {
            version: STATS_VERSION,
            frames: self.motion.count,
            motion_mean,
            motion_std,
            speech_mean,
            speech_std,
        })
    }
}

impl FeatureStats {
    /// Statistics over every person-frame of the training clips among `clips`.
    pub fn from_clips(clips: &[ClipData]) -> Result<Self, StatsError> {
        let mut acc = StatsAccumulator::default();
        clips.iter().for_each(|c| acc.add(c));
        acc.finish()
    }

    /// Statistics of the union of several caches' training frames (each weighted by its
    /// frame count): the pooled mean, and the pooled variance `E[x^2] - mean^2` rebuilt from
    /// each part's mean and std. A floored std pools as if it were the true one, so the
    /// pooled std of a barely moving column may exceed its true value; it stays >= the floor.
    pub fn pooled(parts: &[&FeatureStats]) -> Result<Self, StatsError> {
        for p in parts {
            p.validate()?;
        }
        let total: u64 = parts.iter().map(|p| p.frames).sum();
        if total == 0 {
            return Err(StatsError::Empty);
        }
        let pool = |mean: fn(&FeatureStats) -> &[f32], std: fn(&FeatureStats) -> &[f32]| {
            let width = mean(parts[0]).len();
            (0..width)
                .map(|k| {
                    let (mut m, mut sq) = (0.0f64, 0.0f64);
                    for p in parts {
                        let w = p.frames as f64 / total as f64;
                        let (mu, sd) = (f64::from(mean(p)[k]), f64::from(std(p)[k]));
                        m += w * mu;
                        sq += w * (sd * sd + mu * mu);
                    }
                    let sd = (sq - m * m).max(0.0).sqrt();
                    (m as f32, (sd as f32).max(STD_FLOOR))
                })
                .unzip::<f32, f32, Vec<f32>, Vec<f32>>()
        };
        let (motion_mean, mut motion_std) = pool(|p| &p.motion_mean, |p| &p.motion_std);
        let (speech_mean, mut speech_std) = pool(|p| &p.speech_mean, |p| &p.speech_std);
        // Raw columns are (0, 1) in every part; pooling keeps them so exactly.
        for (k, s) in motion_std.iter_mut().enumerate() {
            if motion_column_is_raw(k) {
                *s = 1.0;
            }
        }
        speech_std[TOKEN] = 1.0;
        Ok(Self {
            version: STATS_VERSION,
            frames: total,
            motion_mean,
            motion_std,
            speech_mean,
            speech_std,
        })
    }

    /// Checks the version, the widths against the layout, and every value.
    pub fn validate(&self) -> Result<(), StatsError> {
        if self.version != STATS_VERSION {
            return Err(StatsError::Version {
                found: self.version,
                expected: STATS_VERSION,
            });
        }
        for (field, values, expected, is_std) in [
            ("motion_mean", &self.motion_mean, MOTION_DIM, false),
            ("motion_std", &self.motion_std, MOTION_DIM, true),
            ("speech_mean", &self.speech_mean, SPEECH_DIM, false),
            ("speech_std", &self.speech_std, SPEECH_DIM, true),
        ] {
            if values.len() != expected {
                return Err(StatsError::Width {
                    field,
                    found: values.len(),
                    expected,
                });
            }
            if let Some((column, &value)) = values
                .iter()
                .enumerate()
                .find(|(_, v)| !v.is_finite() || (is_std && **v < STD_FLOOR))
            {
                return Err(StatsError::Value {
                    field,
                    column,
                    value,
                });
            }
        }
        Ok(())
    }

    /// `(x - mean) / std` of motion rows `[frames * 395]`, in place.
    pub fn standardise_motion(&self, rows: &mut [f32]) {
        scale(rows, &self.motion_mean, &self.motion_std, true);
    }

    /// `x * std + mean` of motion rows `[frames * 395]`, in place.
    pub fn destandardise_motion(&self, rows: &mut [f32]) {
        scale(rows, &self.motion_mean, &self.motion_std, false);
    }

    /// `(x - mean) / std` of speech rows `[frames * 29]`, in place.
    pub fn standardise_speech(&self, rows: &mut [f32]) {
        scale(rows, &self.speech_mean, &self.speech_std, true);
    }
}

fn scale(rows: &mut [f32], mean: &[f32], std: &[f32], forward: bool) {
    for row in rows.chunks_exact_mut(mean.len()) {
        for ((v, &m), &s) in row.iter_mut().zip(mean).zip(std) {
            *v = if forward { (*v - m) / s } else { *v * s + m };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::clip::PersonTrack;
    use crate::layout::TRAJ_DIM;

    fn clip(split: Split, frames: usize, seed: u32) -> ClipData {
        let value = |f: usize, k: usize| ((f * 31 + k * 7 + seed as usize) % 17) as f32 * 0.1 - 0.4;
        let person = PersonTrack {
            motion: (0..frames * MOTION_DIM)
                .map(|i| value(i / MOTION_DIM, i % MOTION_DIM))
                .collect(),
            speech: (0..frames * SPEECH_DIM)
                .map(|i| value(i / SPEECH_DIM, i % SPEECH_DIM) - 10.0)
                .collect(),
            trajectory: vec![0.0; frames * TRAJ_DIM],
        };
        ClipData {
            name: format!("c{seed}"),
            split,
            persons: vec![person],
        }
    }

    #[test]
    fn training_frames_only_raw_columns_untouched_and_the_floor_holds() {
        let mut constant = clip(Split::Train, 4, 0);
        constant.persons[0].motion.iter_mut().for_each(|v| *v = 0.3);
        let stats = FeatureStats::from_clips(&[constant, clip(Split::Test, 9, 5)]).unwrap();
        assert_eq!(stats.frames, 4, "the test clip is not counted");
        stats.validate().unwrap();
        assert!((stats.motion_mean[10] - 0.3).abs() < 1e-6);
        assert_eq!(stats.motion_std[10], STD_FLOOR);
        for k in [0, 5, ROOT.start, ROOT.start + 2] {
            assert_eq!((stats.motion_mean[k], stats.motion_std[k]), (0.0, 1.0));
        }
        assert_ne!(
            stats.motion_mean[ROOT.start + 1],
            0.0,
            "root height is standardised"
        );
        assert_eq!(
            (stats.speech_mean[TOKEN], stats.speech_std[TOKEN]),
            (0.0, 1.0)
        );
        assert!(matches!(
            FeatureStats::from_clips(&[clip(Split::Test, 3, 1)]),
            Err(StatsError::Empty)
        ));
    }

    #[test]
    fn standardise_then_destandardise_is_exact_to_1e6() {
        let data = [clip(Split::Train, 50, 2), clip(Split::Train, 30, 3)];
        let stats = FeatureStats::from_clips(&data).unwrap();
        let original = clip(Split::Test, 20, 9).persons[0].motion.clone();
        let mut rows = original.clone();
        stats.standardise_motion(&mut rows);
        assert!(rows.iter().zip(&original).any(|(a, b)| (a - b).abs() > 0.1));
        stats.destandardise_motion(&mut rows);
        let worst = rows
            .iter()
            .zip(&original)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-6, "round trip error {worst}");
    }

    #[test]
    fn standardised_training_columns_have_mean_0_and_std_1() {
        let data = [clip(Split::Train, 200, 4)];
        let stats = FeatureStats::from_clips(&data).unwrap();
        let mut rows = data[0].persons[0].motion.clone();
        stats.standardise_motion(&mut rows);
        let k = ROOT.start + 1;
        let column: Vec<f64> = rows
            .chunks_exact(MOTION_DIM)
            .map(|r| f64::from(r[k]))
            .collect();
        let mean = column.iter().sum::<f64>() / column.len() as f64;
        let var = column.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / column.len() as f64;
        assert!(
            mean.abs() < 1e-5 && (var.sqrt() - 1.0).abs() < 1e-5,
            "{mean} {var}"
        );
    }

    #[test]
    fn pooling_equals_the_statistics_of_the_union() {
        let (a, b) = (clip(Split::Train, 40, 1), clip(Split::Train, 70, 8));
        let whole = FeatureStats::from_clips(&[a.clone(), b.clone()]).unwrap();
        let parts = [
            FeatureStats::from_clips(&[a]).unwrap(),
            FeatureStats::from_clips(&[b]).unwrap(),
        ];
        let pooled = FeatureStats::pooled(&[&parts[0], &parts[1]]).unwrap();
        assert_eq!(pooled.frames, whole.frames);
        for k in 0..MOTION_DIM {
            assert!((pooled.motion_mean[k] - whole.motion_mean[k]).abs() < 1e-5);
            assert!(
                (pooled.motion_std[k] - whole.motion_std[k]).abs() < 1e-4,
                "{k}"
            );
        }
    }

    #[test]
    fn a_wrong_width_or_version_is_named() {
        let mut stats = FeatureStats::from_clips(&[clip(Split::Train, 5, 0)]).unwrap();
        stats.speech_std.pop();
        let err = stats.validate().unwrap_err().to_string();
        assert!(err.contains("speech_std has 28 columns"), "{err}");
        stats.speech_std.push(1.0);
        stats.version = 7;
        assert!(
            stats
                .validate()
                .unwrap_err()
                .to_string()
                .contains("version 7")
        );
    }
}
