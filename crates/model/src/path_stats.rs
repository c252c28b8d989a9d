//! The trajectory model's feature statistics (`trajectory.standardise`, issue 24).
//!
//! G_traj's rows are both persons' path rows in the window frame (person A in columns 0..8,
//! B in 8..16, each x, z and the yaw 6D; SPEC 4.4). In raw units their informative variation
//! is small against the unit-amplitude positions the tokens are added to: the origin person's
//! future moves by a few centimetres while it stands and by decimetres when it walks. The
//! probe of `docs/training.md` found the raw model does not read its input `x_t` at all (its
//! x0 error is the same with 1 % noise as with 60 %), so its samples are the conditional mean:
//! a slow creep where the data stands or walks. As the motion model's `model.standardise`
//! did for motion, [`PathStats`] gives every path column mean 0 and std 1 in the model's
//! diffusion space, and the speech columns G_traj reads (mel; the token column stays an
//! index) theirs.
//!
//! Data flow: the trainer measures the statistics over the path rows (past and future) of
//! evenly spaced training windows with a partner, normalised as training normalises them,
//! and over the caches' speech ([`PathStats::from_rows`]); they are stored in
//! [`crate::TrajectoryModelConfig::standardise`] and so travel with every checkpoint and
//! bundle. The model then standardises its conditions itself (past paths, anchors and targets
//! by the path columns, speech by the speech columns), and its diffusion runs on standardised
//! paths: callers map targets in with [`crate::TrajectoryModel::to_model_space`] and samples
//! out with [`crate::TrajectoryModel::from_model_space`].

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use dyad_data::dataset::stats::STD_FLOOR;
use dyad_data::layout::{SPEECH_DIM, TRAJ_DIM, TRAJ_POS};

/// Mean and std of each of G_traj's path columns `[16]` and speech columns `[29]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathStats {
    /// Path rows the path statistics were taken over.
    pub rows: u64,
    /// Mean of each pair path column (A's 8, then B's 8).
    pub path_mean: Vec<f32>,
    /// Std of each pair path column, floored at [`STD_FLOOR`].
    pub path_std: Vec<f32>,
    /// Mean of each speech column (the token column's is ignored: it stays an index).
    pub speech_mean: Vec<f32>,
    /// Std of each speech column.
    pub speech_std: Vec<f32>,
}

impl PathStats {
    /// The statistics of pair path rows (`[n, 16]` frame-major slices) with the given speech
    /// statistics (`[29]` each, e.g. the caches' pooled ones); `None` without rows. Stds are
    /// population stds floored at [`STD_FLOOR`].
    pub fn from_rows<'a>(
        rows: impl Iterator<Item = &'a [f32]>,
        speech_mean: Vec<f32>,
        speech_std: Vec<f32>,
    ) -> Option<PathStats> {
        let width = 2 * TRAJ_DIM;
        let (mut n, mut sum, mut sq) = (0u64, vec![0.0f64; width], vec![0.0f64; width]);
        for block in rows {
            for row in block.chunks_exact(width) {
                n += 1;
                for (k, &v) in row.iter().enumerate() {
                    sum[k] += f64::from(v);
                    sq[k] += f64::from(v) * f64::from(v);
                }
            }
        }
        (n > 0).then(|| {
            let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
            PathStats {
                rows: n,
                path_std: (0..width)
                    .map(|k| {
                        let var = (sq[k] / n as f64 - mean[k] * mean[k]).max(0.0);
                        (var.sqrt() as f32).max(STD_FLOOR)
                    })
                    .collect(),
                path_mean: mean.iter().map(|&m| m as f32).collect(),
                speech_mean,
                speech_std,
            }
        })
    }

    /// Checks the lengths, that every value is finite and every std positive.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |value: String, reason: &str| ModelError::Config {
            key: "trajectory.standardise",
            value,
            reason: reason.to_string(),
        };
        for (name, v, len) in [
            ("path_mean", &self.path_mean, 2 * TRAJ_DIM),
            ("path_std", &self.path_std, 2 * TRAJ_DIM),
            ("speech_mean", &self.speech_mean, SPEECH_DIM),
            ("speech_std", &self.speech_std, SPEECH_DIM),
        ] {
            if v.len() != len {
                return Err(bad(
                    format!("{name} of {} values", v.len()),
                    &format!("needs {len}; the statistics are damaged"),
                ));
            }
            if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(bad(format!("{name}[{k}] = {x}"), "must be finite"));
            }
        }
        for (name, v) in [
            ("path_std", &self.path_std),
            ("speech_std", &self.speech_std),
        ] {
            if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| **x <= 0.0) {
                return Err(bad(format!("{name}[{k}] = {x}"), "a std must be > 0"));
            }
        }
        Ok(())
    }

    /// Person `person`'s path columns: (means, stds), 8 each.
    pub fn person(&self, person: usize) -> (&[f32], &[f32]) {
        let cols = person * TRAJ_DIM..(person + 1) * TRAJ_DIM;
        (&self.path_mean[cols.clone()], &self.path_std[cols])
    }

    /// Both persons' x / z columns in target order `[A x, A z, B x, B z]`: (means, stds).
    pub fn target(&self) -> (Vec<f32>, Vec<f32>) {
        let pick = |v: &[f32]| -> Vec<f32> {
            (0..2)
                .flat_map(|p| {
                    v[p * TRAJ_DIM + TRAJ_POS.start..p * TRAJ_DIM + TRAJ_POS.end].to_vec()
                })
                .collect()
        };
        (pick(&self.path_mean), pick(&self.path_std))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speech() -> (Vec<f32>, Vec<f32>) {
        (vec![0.0; SPEECH_DIM], vec![1.0; SPEECH_DIM])
    }

    #[test]
    fn statistics_are_the_columns_mean_and_floored_std() {
        // Two rows (hand-computed): column 0 is 1 and 3 (mean 2, std 1), column 9 is -0.5
        // twice (mean -0.5, std 0 -> the floor), every other column 0 (floor).
        let mut a = vec![0.0f32; 16];
        let mut b = vec![0.0f32; 16];
        (a[0], b[0], a[9], b[9]) = (1.0, 3.0, -0.5, -0.5);
        let (m, s) = speech();
        let rows = [a, b].concat();
        let stats =
            PathStats::from_rows(std::iter::once(rows.as_slice()), m.clone(), s.clone()).unwrap();
        assert_eq!(stats.rows, 2);
        assert_eq!((stats.path_mean[0], stats.path_std[0]), (2.0, 1.0));
        assert_eq!((stats.path_mean[9], stats.path_std[9]), (-0.5, STD_FLOOR));
        assert_eq!(stats.person(1).0[1], -0.5);
        assert_eq!(stats.target().0, vec![2.0, 0.0, 0.0, -0.5]);
        stats.validate().unwrap();
        assert!(PathStats::from_rows(std::iter::empty(), m, s).is_none());
    }

    #[test]
    fn damaged_statistics_are_refused_by_name() {
        let (m, s) = speech();
        let rows = vec![0.5f32; 16];
        let mut stats = PathStats::from_rows(std::iter::once(rows.as_slice()), m, s).unwrap();
        stats.path_std[3] = 0.0;
        let err = stats.validate().unwrap_err().to_string();
        assert!(err.contains("path_std[3]") && err.contains("> 0"), "{err}");
        stats.path_std[3] = 1.0;
        stats.speech_mean.pop();
        let err = stats.validate().unwrap_err().to_string();
        assert!(err.contains("speech_mean of 28 values"), "{err}");
    }
}
