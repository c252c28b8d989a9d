//! The metrics of SPEC 7, one file each, as pure functions over [`crate::JointPositions`]
//! (world joint positions in metres) and audio beats. Samplers take an explicit seed.
//!
//! - [`pose`] — root-relative pose features and **FPD**.
//! - [`interaction`] — the two persons' key-joint distance matrices, **FDD** and
//!   **Interaction Div**.
//! - [`beat_align`] — audio beats from speech and **BA**.
//! - [`beat_chance`] — BA's chance level: **BA_rand** (random onsets) and **BA_gain**.
//! - [`diversity`] — 60-frame windows, seeded pair sampling and **Div**.
//! - [`dynamics`] — **Dyn**.
//! - [`foot_sliding`] — **Foot.Slid**.
//! - [`inference_time`] — the **Inf.Time** record (the timing itself is the runtime's).
//! - [`quality`] — the motion-quality battery (jitter, gesture size, locomotion, the pair on
//!   the floor, facing, feet, speaking vs listening; issue 22).
//!
//! Joints are found by name on the [`dyad_data::skeleton::Skeleton`], never by index.

pub mod beat_align;
pub mod beat_chance;
pub mod diversity;
pub mod dynamics;
pub mod foot_sliding;
pub mod inference_time;
pub mod interaction;
pub mod pose;
pub mod quality;

use dyad_data::skeleton::Skeleton;

use crate::error::MetricError;

/// Index of the skeleton's root joint (the one without a parent).
pub fn root_joint(skeleton: &Skeleton) -> usize {
    (0..skeleton.len())
        .find(|&j| skeleton.parent(j).is_none())
        .expect("a validated skeleton has a root")
}

/// Indices of the named joints; an error names the first one the skeleton lacks.
pub fn joints_by_name(
    metric: &'static str,
    skeleton: &Skeleton,
    names: &[&str],
) -> Result<Vec<usize>, MetricError> {
    names
        .iter()
        .map(|n| {
            skeleton
                .index_of(n)
                .ok_or_else(|| MetricError::MissingJoint {
                    metric,
                    joint: n.to_string(),
                })
        })
        .collect()
}

/// Checks that every clip has the skeleton's joint count and finite values.
pub(crate) fn check_clips<'a>(
    metric: &'static str,
    skeleton: &Skeleton,
    clips: impl IntoIterator<Item = &'a crate::JointPositions>,
) -> Result<(), MetricError> {
    for c in clips {
        if c.joints() != skeleton.len() {
            return Err(MetricError::Dimension {
                metric,
                a: c.joints(),
                b: skeleton.len(),
            });
        }
        if !c.is_finite() {
            return Err(MetricError::NonFinite { metric });
        }
    }
    Ok(())
}
