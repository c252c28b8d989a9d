//! `dyad retarget <in.bvh> -o <out.bvh> [--map <map.toml|mixamo|beat|cmu>] [--fps 30]`:
//! any BVH skeleton onto the 65-joint rig, resampled, written as BVH (cm, XYZ like Mixamo).

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_data::bvh;
use dyad_data::motion::{Motion, guess_unit};
use dyad_data::resample::resample;
use dyad_data::retarget::{JointMap, retarget};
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
    /// Joint map: a TOML file, or a built-in name (mixamo, beat, zeggs, cmu). Default:
    /// detect a built-in map from the joint names.
    #[arg(long)]
    pub map: Option<String>,
    /// Output frame rate.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Metres per source file unit (0.01 for cm). Default: guessed from the rest height.
    #[arg(long)]
    pub scale: Option<f64>,
    /// Euler order of the output rotation channels.
    #[arg(long, default_value = "XYZ")]
    pub order: EulerOrder,
}

/// The joint map named on the command line, or the detected one.
pub fn load_map(map: Option<&str>, source: &Skeleton, origin: &std::path::Path) -> Result<JointMap> {
    match map {
        Some(name) => match JointMap::builtin(name) {
            Some(m) => Ok(m),
            None => Ok(JointMap::load(std::path::Path::new(name))?),
        },
        None => JointMap::detect(source).with_context(|| format!("{}: no --map given", origin.display())),
    }
}

pub fn run(args: RetargetArgs) -> Result<()> {
    if !(args.fps.is_finite() && args.fps > 0.0) {
        bail!("--fps must be a positive number, got {}", args.fps);
    }
    let src = bvh::read(&args.input)?;
    let scale = match args.scale {
        Some(s) => s,
        None => {
            let guess = guess_unit(&src).with_context(|| {
                format!("{}: cannot tell the length unit from the rest pose; pass --scale (metres per unit, 0.01 for cm)", args.input.display())
            })?;
            eprintln!("units: {} (rest height {:.2} {}); override with --scale", guess.unit, guess.rest_height, guess.unit);
            guess.scale
        }
    };
    let motion = Motion::from_bvh(&src, scale).with_context(|| format!("{}", args.input.display()))?;
    let map = load_map(args.map.as_deref(), motion.skeleton(), &args.input)?;
    let motion = resample(&motion, args.fps)?;
    let rig = Skeleton::mixamo();
    let out = retarget(&motion, &map, &rig).with_context(|| format!("retargeting {}", args.input.display()))?;
    bvh::write(&args.output, &out.motion.to_bvh(args.order, 100.0))?;
    eprint!("{}", out.report);
    eprintln!(
        "wrote {} ({} frames at {} fps, {:.2} s)",
        args.output.display(),
        out.motion.num_frames(),
        args.fps,
        out.motion.duration()
    );
    Ok(())
}
