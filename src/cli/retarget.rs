//! `dyad retarget <in.bvh> -o <out.bvh> [--map <map.toml|mixamo|beat|cmu>] [--fps 30]
//! [--overwrite]`:
//! any BVH skeleton onto the 65-joint rig, resampled, written as BVH (cm, XYZ like Mixamo).

use anyhow::{Context, Result};
use clap::Args;
use dyad_data::bvh;
use dyad_data::retarget::{ImportOptions, JointMap, import_bvh};
use dyad_data::rotation::EulerOrder;
use dyad_data::skeleton::Skeleton;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct RetargetArgs {
    /// Source BVH file (any skeleton).
    pub input: PathBuf,
    /// Output BVH file on the 65-joint Mixamo rig.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Joint map: a TOML file, or a built-in name (mixamo, beat, zeggs, cmu)
    /// [default: a built-in map detected from the joint names].
    #[arg(long)]
    pub map: Option<String>,
    /// Output frame rate (frames per second).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..))]
    pub fps: u32,
    /// Metres per source file unit (0.01 for cm) [default: guessed from the rest
    /// height].
    #[arg(long, value_parser = super::args::positive_f64)]
    pub scale: Option<f64>,
    /// Euler order of the output rotation channels.
    #[arg(long, value_enum, ignore_case = true, default_value_t = EulerOrder::XYZ)]
    pub order: EulerOrder,
    /// Replace a file already at the output.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: RetargetArgs) -> Result<()> {
    super::args::refuse_existing(&args.output, args.overwrite)?;
    let map = match args.map.as_deref() {
        Some(name) => Some(match JointMap::builtin(name) {
            Some(m) => m,
            None => JointMap::load(std::path::Path::new(name))?,
        }),
        None => None,
    };
    let options = ImportOptions {
        fps: f64::from(args.fps),
        scale: args.scale,
        map,
    };
    let imported = import_bvh(&args.input, &options, &Skeleton::mixamo())
        .context("cannot retarget, nothing was written")?;
    if let Some(u) = imported.unit {
        eprintln!(
            "units: {} (rest height {:.2} {}); override with --scale",
            u.unit, u.rest_height, u.unit
        );
    }
    let out = imported.retargeted;
    bvh::write(&args.output, &out.motion.to_bvh(args.order, 100.0))?;
    eprint!("{}", out.report);
    eprintln!(
        "wrote {} ({} frames at {} fps from {} fps, {:.2} s)",
        args.output.display(),
        out.motion.num_frames(),
        args.fps,
        imported.source_fps,
        out.motion.duration()
    );
    Ok(())
}
