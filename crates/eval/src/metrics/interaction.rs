//! The two persons' key-joint distance matrices: FDD and Interaction Div.
//!
//! Feature of one frame of a two-person clip: for the 10 key joints (Hips, LeftFoot,
//! RightFoot, LeftToeBase, RightToeBase, Head, LeftArm, RightArm, LeftHand, RightHand),
//! `D[i][k] = |A_i - B_k|`, the distance in metres between joint `i` of person A and joint `k`
//! of person B, flattened row-major to 100 values.

use dyad_data::skeleton::Skeleton;

use super::diversity::{DiversityConfig, mean_pairwise_l1, windows};
use super::{check_clips, joints_by_name};
use crate::error::MetricError;
use crate::frechet::{FeatureRows, frechet_distance_sets};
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

fn pooled(skeleton: &Skeleton, pairs: &[PairRef]) -> Result<FeatureRows, MetricError> {
    check_clips("FDD", skeleton, pairs.iter().flat_map(|(a, b)| [*a, *b]))?;
    let mut rows = FeatureRows::new(KEY_JOINTS.len() * KEY_JOINTS.len());
    for (a, b) in pairs {
        rows.extend(&distance_features(skeleton, a, b)?);
    }
    Ok(rows)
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
    let mut generated = pooled(skeleton, generated)?;
    let mut reference = pooled(skeleton, reference)?;
    let (mean, std) = reference.mean_and_population_std();
    generated.standardise(&mean, &std, STD_EPS);
    reference.standardise(&mean, &std, STD_EPS);
    frechet_distance_sets("FDD", &generated, &reference)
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
    let mut all = Vec::new();
    for (a, b) in pairs {
        all.extend(windows(&distance_features(skeleton, a, b)?, config.window));
    }
    mean_pairwise_l1("Interaction Div", &all, config)
}
