//! `dyad metrics --reference <dir> --generated <dir> [-o out.json]`: every metric of SPEC 7,
//! BA's chance level and the quality battery (`docs/metrics.md`) for a set of BVH + WAV files
//! against a reference set, so that any system's output is
//! scored by the same code (`dyad_eval::directory`). Prints a summary, lists every file it
//! could not read or pair, and fails only when nothing could be scored.

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_data::retarget::JointMap;
use dyad_data::skeleton::Skeleton;
use dyad_eval::directory::score_directories;
use dyad_eval::files::LoadOptions;
use dyad_eval::score::ScoreConfig;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

const LAYOUT: &str = "\
Directory layout (the same for --reference and --generated; flat, other files ignored):
  two-person clip <name>:    <name>.a.bvh  <name>.a.wav  <name>.b.bvh  <name>.b.wav
  single-person clip <name>: <name>.bvh  <name>.wav
Each WAV is the speech of the person in the BVH of the same name. BVH files of any rig dyad
knows (Mixamo, BEAT/ZEGGS, CMU, or --map) are retargeted onto the 65-joint rig and resampled
to 30 fps; WAV files of any rate are resampled to 16 kHz for onset detection.

Metrics (SPEC 7; arrows: which way is better): fpd ↓, ba ↑, div ↑, dyn ↑, foot_slid ↓,
fdd ↓ and interaction_div ↑ (two-person clips only); BA's chance level ba_rand and
ba_gain ↑; the motion-quality battery (jerk, acceleration, hand speed, speak/listen ratio,
standing, root speed, feet; drift, velocity cosine, closeness, facing for two-person clips),
each printed with the reference set's value and the ratio to it (≈: closest to the
reference is better). Definitions and units: docs/metrics.md. Clips are scored as sets; a
clip name present in both directories also gets per-clip FPD/FDD against its reference.";

#[derive(Debug, Args)]
#[command(after_long_help = LAYOUT)]
pub struct MetricsArgs {
    /// Directory of ground-truth clips (layout: see --help).
    #[arg(long)]
    pub reference: PathBuf,
    /// Directory of generated clips, same layout.
    #[arg(long)]
    pub generated: PathBuf,
    /// Write every value, per-clip values and the problem list as JSON.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Metres per BVH file unit for every file (0.01 for cm) [default: guessed per file].
    #[arg(long, value_parser = super::args::positive_f64)]
    pub scale: Option<f64>,
    /// Joint map for every file: a TOML file or a built-in name (mixamo, beat, zeggs, cmu).
    /// [default: detected per file]
    #[arg(long)]
    pub map: Option<String>,
    /// Seed of the pair sampler of the diversity metrics.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Replace a file already at -o.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(args: MetricsArgs) -> Result<()> {
    if let Some(path) = &args.output {
        super::args::refuse_existing(path, args.overwrite)?;
    }
    for (flag, dir) in [
        ("--reference", &args.reference),
        ("--generated", &args.generated),
    ] {
        if !dir.is_dir() {
            bail!(
                "{flag} {} is not a directory; give a directory of BVH + WAV files (see `dyad metrics --help`)",
                dir.display()
            );
        }
    }
    let map = match args.map.as_deref() {
        Some(name) => Some(match JointMap::builtin(name) {
            Some(m) => m,
            None => JointMap::load(std::path::Path::new(name))?,
        }),
        None => None,
    };
    let options = LoadOptions {
        scale: args.scale,
        map,
    };
    let mut config = ScoreConfig::default();
    config.diversity.seed = args.seed;

    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {pos} clips read, {msg}")
            .expect("a valid progress template"),
    );
    let result = score_directories(
        &args.reference,
        &args.generated,
        &options,
        &config,
        &Skeleton::mixamo(),
        &mut |clip| {
            bar.set_message(clip.to_string());
            bar.inc(1);
        },
    )?;
    bar.finish_and_clear();

    print!("{}", result.summary());
    if let Some(path) = &args.output {
        let json = serde_json::to_string_pretty(&result).expect("scores serialise to JSON");
        dyad_fs::atomic::write_atomic(path, json.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if !result.scored_anything() {
        bail!(
            "nothing could be scored: {} readable generated and {} readable reference clip(s); \
             see the list above for the files that could not be read or paired",
            result.scores.generated_clips,
            result.scores.reference_clips
        );
    }
    Ok(())
}
