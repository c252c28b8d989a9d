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

use super::{check_clips, root_joint};
use crate::error::MetricError;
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

/// Start frames of the consecutive non-overlapping windows of `window` frames in a clip of
/// `frames` frames (a shorter tail is dropped).
pub fn window_starts(frames: usize, window: usize) -> impl Iterator<Item = usize> {
    let count = frames.checked_div(window).unwrap_or(0);
    (0..count).map(move |w| w * window)
}

/// Mean of `dist(i, j)` over pairs of distinct windows `0..n` (see the module docs): every
/// unordered pair when there are at most `config.max_pairs`, else that many seeded samples.
/// Distances are computed on demand, so no window is materialised.
pub fn mean_pairwise(
    metric: &'static str,
    n: usize,
    dist: impl Fn(usize, usize) -> f64,
    config: &DiversityConfig,
) -> Result<f64, MetricError> {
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
                sum += dist(i, j);
            }
        }
        return Ok(sum / all as f64);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut sum = 0.0;
    for _ in 0..config.max_pairs {
        let i = rng.random_range(0..n);
        let j = (i + rng.random_range(1..n)) % n;
        sum += dist(i, j);
    }
    Ok(sum / config.max_pairs as f64)
}

/// L1 distance between two windows of `len` frames of root-relative joint positions
/// (`sum |(a_j - a_root) - (b_j - b_root)|` over frames, joints and x, y, z).
fn pose_window_l1(
    root: usize,
    (a, sa): (&JointPositions, usize),
    (b, sb): (&JointPositions, usize),
    len: usize,
) -> f64 {
    let mut sum = 0.0;
    for k in 0..len {
        let (ra, rb) = (a.at(sa + k, root), b.at(sb + k, root));
        for (pa, pb) in a.frame(sa + k).iter().zip(b.frame(sb + k)) {
            let d = (*pa - ra) - (*pb - rb);
            sum += d.x.abs() + d.y.abs() + d.z.abs();
        }
    }
    sum
}

/// **Div** (paper sec. 4 "Diversity"): the mean pairwise L1 distance between windows of
/// `config.window` frames of root-relative joint positions
/// (as in [`super::pose::pose_features`]), over all windows of all `clips` (every person of every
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
    let root = root_joint(skeleton);
    let windows: Vec<(&JointPositions, usize)> = clips
        .iter()
        .flat_map(|c| window_starts(c.frames(), config.window).map(move |s| (*c, s)))
        .collect();
    mean_pairwise(
        "Div",
        windows.len(),
        |i, j| pose_window_l1(root, windows[i], windows[j], config.window),
        config,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l1_of(values: &[f64]) -> impl Fn(usize, usize) -> f64 + '_ {
        move |i, j| (values[i] - values[j]).abs()
    }

    #[test]
    fn all_pairs_when_few_and_seeded_samples_when_many() {
        // Three 1-d "windows" 0, 1, 3: pairs |0-1| + |0-3| + |1-3| = 6, mean 2.
        let w = [0.0, 1.0, 3.0];
        let cfg = DiversityConfig::default();
        assert!((mean_pairwise("t", 3, l1_of(&w), &cfg).unwrap() - 2.0).abs() < 1e-12);
        // Two pairs only: sampled, reproducible for a seed, and within the pair range.
        let few = DiversityConfig {
            max_pairs: 2,
            ..cfg.clone()
        };
        let a = mean_pairwise("t", 3, l1_of(&w), &few).unwrap();
        assert_eq!(a, mean_pairwise("t", 3, l1_of(&w), &few).unwrap());
        assert!((1.0..=3.0).contains(&a), "{a}");
    }

    #[test]
    fn windows_drop_the_tail() {
        assert_eq!(window_starts(130, 60).collect::<Vec<_>>(), [0, 60]);
        assert_eq!(window_starts(59, 60).count(), 0);
        assert_eq!(window_starts(10, 0).count(), 0);
    }

    #[test]
    fn one_window_is_an_error() {
        let err = mean_pairwise("Div", 1, |_, _| 0.0, &DiversityConfig::default()).unwrap_err();
        assert!(matches!(err, MetricError::TooFew { got: 1, .. }));
    }
}
