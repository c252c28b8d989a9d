//! `dyad inspect <file.bvh>`: prints what a BVH file holds and what looks wrong in it.
//!
//! In: a path. Out: the [`dyad_data::bvh::inspect::InspectReport`] on stdout (joints,
//! hierarchy, frames, fps, duration, channel layout, rest height, problems). A file that
//! cannot be read or parsed is an error naming the file and line; problems found in a
//! readable file are listed but do not fail the command.

use std::path::PathBuf;

use anyhow::Context;
use dyad_data::bvh;

/// Arguments of `dyad inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The BVH file to inspect.
    pub file: PathBuf,
}

pub fn run(args: InspectArgs) -> anyhow::Result<()> {
    // The reader's errors already start with the path and carry the line number.
    let motion = bvh::read(&args.file).context("cannot inspect the BVH file")?;
    print!("{}", bvh::inspect::report(&motion));
    Ok(())
}
