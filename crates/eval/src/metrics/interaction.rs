//! The two persons' key-joint distance matrices: FDD and Interaction Div.
//!
//! Feature of one frame of a two-person clip: for the 10 key joints (Hips, LeftFoot,
//! RightFoot, LeftToeBase, RightToeBase, Head, LeftArm, RightArm, LeftHand, RightHand),
//! `D[i][k] = |A_i - B_k|`, the distance in metres between joint `i` of person A and joint `k`
//! of person B, flattened row-major to 100 values.

use dyad_data::skeleton::Skeleton;

use super::diversity::{DiversityConfig, mean_pairwise, window_starts};
use super::{check_clips, joints_by_name};
use crate::error::MetricError;
use crate::frechet::{FeatureRows, Moments, frechet_distance};
use crate::positions::JointPositions;

/// The key joints of the distance matrix (SPEC 7), in matrix order.
pub const KEY_JOINTS: [&str; 10] = [
    "Hips",
    "LeftFoot",
    "RightFoot",
    "LeftToeBase",
    "RightToeBase",
    "Head",
    "LeftArm",
    "RightArm",
    "LeftHand",
    "RightHand",
];

/// Added to the ground truth's population std before dividing (SPEC 7).
pub const STD_EPS: f64 = 1e-10;

/// Distance-matrix features of a two-person clip: `[frames, 100]`, metres; the clip length is
/// the shorter of the two persons'.
pub fn distance_features(
    skeleton: &Skeleton,
    a: &JointPositions,
    b: &JointPositions,
) -> Result<FeatureRows, MetricError> {
    let keys = joints_by_name("FDD", skeleton, &KEY_JOINTS)?;
    let n = keys.len();
    let mut rows = FeatureRows::new(n * n);
    let mut row = vec![0.0; n * n];
    for f in 0..a.frames().min(b.frames()) {
        for (i, &ja) in keys.iter().enumerate() {
            for (k, &jb) in keys.iter().enumerate() {
                row[i * n + k] = (a.at(f, ja) - b.at(f, jb)).norm();
            }
        }
        rows.push(&row);
    }
    Ok(rows)
}

/// A two-person clip: (person A, person B).
pub type PairRef<'a> = (&'a JointPositions, &'a JointPositions);

/// Moments of the distance features of every frame of every pair.
fn pooled(skeleton: &Skeleton, pairs: &[PairRef]) -> Result<Moments, MetricError> {
    check_clips("FDD", skeleton, pairs.iter().flat_map(|(a, b)| [*a, *b]))?;
    let mut m = Moments::new(KEY_JOINTS.len() * KEY_JOINTS.len());
    for (a, b) in pairs {
        m.add(&distance_features(skeleton, a, b)?);
    }
    Ok(m)
}

/// **FDD** (Frechet distance-matrix distance, paper sec. 4): per frame the 100 distances of
/// [`distance_features`], pooled over all frames of all two-person clips; both sets are
/// standardised per dimension by the *reference* set's mean and population std (+1e-10), then
/// the Frechet distance ([`crate::frechet`]) of the two Gaussian fits.
///
/// Unit: squared standardised units. Direction: lower is better (0 for identical sets).
pub fn fdd(
    skeleton: &Skeleton,
    generated: &[PairRef],
    reference: &[PairRef],
) -> Result<f64, MetricError> {
    let generated = pooled(skeleton, generated)?;
    let reference = pooled(skeleton, reference)?;
    // Standardising every row by the reference's mean and std is affine per dimension, so it
    // is applied to the two Gaussian fits instead of the rows.
    let shift: Vec<f64> = reference.mean().iter().copied().collect();
    let scale: Vec<f64> = reference
        .population_std()
        .iter()
        .map(|s| s + STD_EPS)
        .collect();
    let g = generated.gaussian("FDD")?.standardised(&shift, &scale);
    let r = reference.gaussian("FDD")?.standardised(&shift, &scale);
    frechet_distance("FDD", &g, &r)
}

/// **Interaction Div**: the mean pairwise L1 distance between 60-frame windows of the clips'
/// (unstandardised) distance-matrix features ([`distance_features`]); windows and pair
/// sampling as in [`super::diversity::diversity`], seeded by `config.seed`.
///
/// Unit: m (L1 norm over the 60 x 100 values of a window). Direction: higher is better.
pub fn interaction_diversity(
    skeleton: &Skeleton,
    pairs: &[PairRef],
    config: &DiversityConfig,
) -> Result<f64, MetricError> {
    check_clips(
        "Interaction Div",
        skeleton,
        pairs.iter().flat_map(|(a, b)| [*a, *b]),
    )?;
    let keys = joints_by_name("Interaction Div", skeleton, &KEY_JOINTS)?;
    let windows: Vec<(PairRef, usize)> = pairs
        .iter()
        .flat_map(|p| {
            let frames = p.0.frames().min(p.1.frames());
            window_starts(frames, config.window).map(move |s| (*p, s))
        })
        .collect();
    let dist = |i: usize, j: usize| {
        let (((a1, b1), s1), ((a2, b2), s2)) = (windows[i], windows[j]);
        let mut sum = 0.0;
        for k in 0..config.window {
            for &ja in &keys {
                for &jb in &keys {
                    let d1 = (a1.at(s1 + k, ja) - b1.at(s1 + k, jb)).norm();
                    let d2 = (a2.at(s2 + k, ja) - b2.at(s2 + k, jb)).norm();
                    sum += (d1 - d2).abs();
                }
            }
        }
        sum
    };
    mean_pairwise("Interaction Div", windows.len(), dist, config)
}
