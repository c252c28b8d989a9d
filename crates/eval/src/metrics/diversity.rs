//! Motion diversity (Div) and the pair sampler it shares with Interaction Div.
//!
//! Each clip is cut into consecutive, non-overlapping windows of `window` frames (60 by
//! default, 2 s at 30 fps; a shorter tail is dropped) and each window is flattened to one
//! vector. Diversity is the mean L1 distance `sum |x - y|` over pairs of distinct windows: every
//! unordered pair when there are at most `max_pairs` of them (no randomness), otherwise
//! `max_pairs` pairs drawn uniformly (with replacement, `i != j`) from a ChaCha8 stream seeded
//! with `seed`, so the value is reproducible bit for bit.

use dyad_data::skeleton::Skeleton;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::check_clips;
use super::pose::pose_features;
use crate::error::MetricError;
use crate::frechet::FeatureRows;
use crate::positions::JointPositions;

/// Windowing and sampling of the diversity metrics.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiversityConfig {
    /// Frames per window.
    pub window: usize,
    /// Most pairs averaged over; above it pairs are sampled.
    pub max_pairs: usize,
    /// Seed of the pair sampler.
    pub seed: u64,
}

impl Default for DiversityConfig {
    fn default() -> Self {
        Self {
            window: 60,
            max_pairs: 10_000,
            seed: 0,
        }
    }
}

/// Consecutive non-overlapping windows of `window` rows, each flattened (`window * dim`).
pub fn windows(rows: &FeatureRows, window: usize) -> Vec<Vec<f64>> {
    if window == 0 {
        return Vec::new();
    }
    (0..rows.len() / window)
        .map(|w| {
            (w * window..(w + 1) * window)
                .flat_map(|i| rows.row(i).iter().copied())
                .collect()
        })
        .collect()
}

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// Mean L1 distance over pairs of distinct windows (see the module docs).
pub fn mean_pairwise_l1(
    metric: &'static str,
    windows: &[Vec<f64>],
    config: &DiversityConfig,
) -> Result<f64, MetricError> {
    let n = windows.len();
    if n < 2 {
        return Err(MetricError::TooFew {
            metric,
            what: "windows (clips of at least the window length)",
            need: 2,
            got: n,
        });
    }
    if config.max_pairs == 0 {
        return Err(MetricError::Invalid {
            metric,
            message: "max_pairs must be at least 1".into(),
        });
    }
    let all = n * (n - 1) / 2;
    if all <= config.max_pairs {
        let mut sum = 0.0;
        for i in 0..n {
            for j in i + 1..n {
                sum += l1(&windows[i], &windows[j]);
            }
        }
        return Ok(sum / all as f64);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut sum = 0.0;
    for _ in 0..config.max_pairs {
        let i = rng.random_range(0..n);
        let j = (i + rng.random_range(1..n)) % n;
        sum += l1(&windows[i], &windows[j]);
    }
    Ok(sum / config.max_pairs as f64)
}

/// **Div** (paper sec. 4 "Diversity"): the mean pairwise L1 distance between windows of
/// `config.window` frames of root-relative joint positions
/// ([`super::pose::pose_features`]), over all windows of all `clips` (every person of every
/// clip), sampled as described in the module docs with `config.seed`.
///
/// Unit: m (L1 norm over the `window x joints x 3` values of a window). Direction: higher is
/// better.
pub fn diversity(
    skeleton: &Skeleton,
    clips: &[&JointPositions],
    config: &DiversityConfig,
) -> Result<f64, MetricError> {
    check_clips("Div", skeleton, clips.iter().copied())?;
    let mut all = Vec::new();
    for c in clips {
        all.extend(windows(&pose_features(skeleton, c), config.window));
    }
    mean_pairwise_l1("Div", &all, config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_pairs_when_few_and_seeded_samples_when_many() {
        // Three 1-d "windows" 0, 1, 3: pairs |0-1| + |0-3| + |1-3| = 6, mean 2.
        let w = vec![vec![0.0], vec![1.0], vec![3.0]];
        let cfg = DiversityConfig::default();
        assert!((mean_pairwise_l1("t", &w, &cfg).unwrap() - 2.0).abs() < 1e-12);
        // Two pairs only: sampled, reproducible for a seed, and within the pair range.
        let few = DiversityConfig {
            max_pairs: 2,
            ..cfg.clone()
        };
        let a = mean_pairwise_l1("t", &w, &few).unwrap();
        assert_eq!(a, mean_pairwise_l1("t", &w, &few).unwrap());
        assert!((1.0..=3.0).contains(&a), "{a}");
    }

    #[test]
    fn windows_drop_the_tail() {
        let rows = FeatureRows::from_values(1, (0..130).map(f64::from).collect());
        let w = windows(&rows, 60);
        assert_eq!(w.len(), 2);
        assert_eq!(w[1][0], 60.0);
        assert_eq!(w[1].len(), 60);
    }

    #[test]
    fn one_window_is_an_error() {
        let err = mean_pairwise_l1("Div", &[vec![1.0]], &DiversityConfig::default()).unwrap_err();
        assert!(matches!(err, MetricError::TooFew { got: 1, .. }));
    }
}
