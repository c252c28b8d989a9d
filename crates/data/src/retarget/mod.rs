//! Retargeting any source skeleton onto the 65-joint Mixamo rig (SPEC 3.1).
//!
//! [`JointMap`] says which source joint drives which target joint (built-in maps for Mixamo,
//! BEAT/ZEGGS and CMU, detected automatically, or a user TOML); [`retarget`] runs the solver
//! (see `solver.rs` for the method) and returns the new [`Motion`] plus a [`RetargetReport`].
//!
//! ```
//! use dyad_data::{motion::Motion, retarget, skeleton::Skeleton};
//! use dyad_synth::rigs; // the BEAT-like reference rig (dev-dependency)
//! let beat = rigs::beat_like().scaled(0.01); // cm -> m
//! let clip = Motion::rest(beat, 30.0, 4).unwrap();
//! let map = retarget::JointMap::detect(clip.skeleton()).unwrap();
//! let out = retarget::retarget(&clip, &map, &Skeleton::mixamo()).unwrap();
//! assert_eq!(out.motion.skeleton().len(), 65);
//! assert!(out.report.max_chain_error() < 2.0);
//! ```

mod import;
mod map;
mod report;
mod solver;

pub use import::{ImportError, ImportOptions, Imported, import_bvh};
pub use map::{JointMap, MapError};
pub use report::{BoneError, RetargetReport};

use crate::motion::{Motion, MotionError};
use crate::skeleton::Skeleton;
use solver::Plan;

/// Why retargeting failed.
#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("retargeted motion is invalid: {0}")]
    Motion(#[from] MotionError),
}

/// A retargeted clip and what happened to it.
#[derive(Debug, Clone)]
pub struct Retargeted {
    pub motion: Motion,
    pub report: RetargetReport,
}

/// Retargets `source` onto `target` with `map`.
pub fn retarget(
    source: &Motion,
    map: &JointMap,
    target: &Skeleton,
) -> Result<Retargeted, RetargetError> {
    let src = source.skeleton();
    let source_of = map.resolve(src, target)?;
    let plan = Plan::new(src, target, source_of);
    let motion = plan.apply(source)?;

    let nb = plan.bones.len();
    let (mut sum, mut max) = (vec![0.0; nb], vec![0.0f64; nb]);
    for f in 0..motion.num_frames() {
        let s_pos = source.pose(f).positions;
        for (b, e) in plan
            .bone_errors(&s_pos, motion.rotations(f), motion.root(f))
            .into_iter()
            .enumerate()
        {
            sum[b] += e;
            max[b] = max[b].max(e);
        }
    }
    let frames = motion.num_frames().max(1) as f64;
    let (mut chain, mut branch) = (Vec::new(), Vec::new());
    for (b, bone) in plan.bones.iter().enumerate() {
        let e = BoneError {
            from: target.name(bone.from).to_string(),
            to: target.name(bone.to).to_string(),
            mean_deg: sum[b] / frames,
            max_deg: max[b],
        };
        if bone.branch {
            branch.push(e)
        } else {
            chain.push(e)
        }
    }
    let used: Vec<usize> = plan.source_of.iter().flatten().copied().collect();
    let report = RetargetReport {
        map: map.name.clone(),
        mapped: (0..target.len())
            .filter_map(|t| {
                plan.source_of[t].map(|s| (target.name(t).to_string(), src.name(s).to_string()))
            })
            .collect(),
        unmapped_target: (0..target.len())
            .filter(|&t| plan.source_of[t].is_none())
            .map(|t| target.name(t).to_string())
            .collect(),
        unused_source: (0..src.len())
            .filter(|s| !used.contains(s))
            .map(|s| src.name(s).to_string())
            .collect(),
        chain_bones: chain,
        branch_bones: branch,
        root_scale: plan.ratio,
        frames: motion.num_frames(),
    };
    Ok(Retargeted { motion, report })
}
