//! A BVH file of any rig onto the 65-joint rig in one call, as `dyad retarget` and
//! `dyad prepare` do it: read -> length unit (given, or guessed from the rest height) ->
//! [`Motion`] in metres -> target frame rate (slerp) -> joint map (given, or detected) ->
//! [`retarget`].

use super::{JointMap, MapError, RetargetError, Retargeted, retarget};
use crate::bvh::{self, BvhError};
use crate::motion::{Motion, MotionBvhError, MotionError, UnitGuess, guess_unit};
use crate::resample::resample;
use crate::skeleton::Skeleton;
use std::path::{Path, PathBuf};

/// How to import a file.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Output frame rate.
    pub fps: f64,
    /// Metres per file unit; `None` guesses it from the rest height.
    pub scale: Option<f64>,
    /// Joint map; `None` detects a built-in one from the joint names.
    pub map: Option<JointMap>,
}

/// An imported clip and how it was made.
#[derive(Debug, Clone)]
pub struct Imported {
    pub retargeted: Retargeted,
    /// The guessed unit, when the scale was not given.
    pub unit: Option<UnitGuess>,
    pub source_fps: f64,
}

/// Why a file could not be imported; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Bvh(#[from] BvhError),
    #[error(
        "{path}: cannot tell the length unit from the rest pose; set the scale in metres per file unit \
         (0.01 for cm): `--scale` on the command line, `scale` in a prepare config"
    )]
    UnknownUnit { path: PathBuf },
    #[error("{path}: {source}")]
    Motion {
        path: PathBuf,
        source: MotionBvhError,
    },
    #[error("{path}: {source}")]
    Resample { path: PathBuf, source: MotionError },
    #[error("{path}: {source}")]
    Map { path: PathBuf, source: MapError },
    #[error("{path}: {source}")]
    Retarget {
        path: PathBuf,
        source: RetargetError,
    },
}

/// Imports `path` onto `rig`.
pub fn import_bvh(
    path: &Path,
    options: &ImportOptions,
    rig: &Skeleton,
) -> Result<Imported, ImportError> {
    let p = || path.to_path_buf();
    let file = bvh::read(path)?;
    let (scale, unit) = match options.scale {
        Some(s) => (s, None),
        None => {
            let g = guess_unit(&file).ok_or_else(|| ImportError::UnknownUnit { path: p() })?;
            (g.scale, Some(g))
        }
    };
    let motion = Motion::from_bvh(&file, scale)
        .map_err(|source| ImportError::Motion { path: p(), source })?;
    let source_fps = motion.fps();
    let motion = resample(&motion, options.fps)
        .map_err(|source| ImportError::Resample { path: p(), source })?;
    let map = match &options.map {
        Some(m) => m.clone(),
        None => JointMap::detect(motion.skeleton())
            .map_err(|source| ImportError::Map { path: p(), source })?,
    };
    let retargeted = retarget(&motion, &map, rig)
        .map_err(|source| ImportError::Retarget { path: p(), source })?;
    Ok(Imported {
        retargeted,
        unit,
        source_fps,
    })
}
