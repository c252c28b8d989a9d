//! Dynamics (Dyn): how far the persons travel.

use dyad_data::skeleton::Skeleton;

use super::{check_clips, root_joint};
use crate::error::MetricError;
use crate::positions::JointPositions;

/// Horizontal (x, z) path length of the root over the clip, scaled to metres per 10 s of
/// motion: `10 * sum_f |root_xz[f+1] - root_xz[f]| / ((frames - 1) / fps)` (the time the
/// `frames - 1` steps span, so a constant speed `v` m/s gives exactly `10 v`). 0 for a clip
/// of fewer than two frames.
pub fn root_path_per_10s(skeleton: &Skeleton, clip: &JointPositions) -> f64 {
    let root = root_joint(skeleton);
    let path: f64 = (1..clip.frames())
        .map(|f| {
            let d = clip.at(f, root) - clip.at(f - 1, root);
            (d.x * d.x + d.z * d.z).sqrt()
        })
        .sum();
    if clip.frames() < 2 {
        return 0.0;
    }
    10.0 * path * clip.fps() / (clip.frames() - 1) as f64
}

/// **Dyn** (paper Table 3): the mean over persons (every person of every clip) of the
/// horizontal root path length per 10 s of motion ([`root_path_per_10s`]).
///
/// Unit: metres per 10 s. Direction: higher is better (the paper's arrow; more dynamic).
pub fn dynamics(skeleton: &Skeleton, clips: &[&JointPositions]) -> Result<f64, MetricError> {
    check_clips("Dyn", skeleton, clips.iter().copied())?;
    let usable: Vec<_> = clips.iter().filter(|c| c.frames() >= 2).collect();
    if usable.is_empty() {
        return Err(MetricError::TooFew {
            metric: "Dyn",
            what: "clips of two or more frames",
            need: 1,
            got: 0,
        });
    }
    Ok(usable
        .iter()
        .map(|c| root_path_per_10s(skeleton, c))
        .sum::<f64>()
        / usable.len() as f64)
}
