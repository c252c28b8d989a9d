//! `dyad view <dir | a.bvh b.bvh> [--audio a.wav b.wav] [--compare <dir>] [--pair NAME]
//! -o view.html [--overwrite] [--open]`: one self-contained offline HTML page that plays both persons in 3D
//! with their speech (crate `dyad-view`). A folder is a `dyad generate` / `dyad eval` output
//! folder (`<name>.a.bvh`, `<name>.b.bvh`, `<name>.a.wav`, `<name>.b.wav`); BVH files may be of
//! any rig `dyad retarget` knows.

use anyhow::{Context, Result, bail};
use clap::Args;
use dyad_view::{Loaded, ViewInput, load_folder, load_pair_files, write_view};
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// An output folder of `dyad generate` / `dyad eval`, or two BVH files (persons A and B).
    #[arg(required = true, num_args = 1..=2)]
    pub inputs: Vec<PathBuf>,
    /// WAV files of persons A and B (with two BVH files; a folder brings its own).
    #[arg(long, num_args = 2, value_names = ["A_WAV", "B_WAV"])]
    pub audio: Option<Vec<PathBuf>>,
    /// A second pair (e.g. ground truth) shown side by side, in step: an output folder.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Which pair of a folder holding several (`<name>` of `<name>.a.bvh`).
    #[arg(long)]
    pub pair: Option<String>,
    /// The page to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Page title [default: from the inputs].
    #[arg(long)]
    pub title: Option<String>,
    /// Replace a page already at the output.
    #[arg(long)]
    pub overwrite: bool,
    /// Open the page in the default browser afterwards.
    #[arg(long)]
    pub open: bool,
}

pub fn run(args: ViewArgs) -> Result<()> {
    super::args::refuse_existing(&args.output, args.overwrite)?;
    let main = match args.inputs.as_slice() {
        [dir] if dir.is_dir() => {
            if args.audio.is_some() {
                bail!(
                    "--audio goes with two BVH files; the folder {} brings its own <name>.a.wav and <name>.b.wav",
                    dir.display()
                );
            }
            load_folder(dir, args.pair.as_deref(), "generated")?
        }
        [one] => bail!(
            "{} is not a folder; pass an output folder or two BVH files (A and B)",
            one.display()
        ),
        [a, b] => {
            let audio = args
                .audio
                .as_ref()
                .map(|w| [w[0].as_path(), w[1].as_path()]);
            load_pair_files([a, b], audio, "pair")?
        }
        _ => unreachable!("clap allows one or two inputs"),
    };
    let mut loaded = vec![main];
    if let Some(dir) = &args.compare {
        if !dir.is_dir() {
            bail!(
                "--compare {}: not a folder; pass an output folder",
                dir.display()
            );
        }
        let name = args.pair.as_deref().or_else(|| {
            // The same pair name as the main folder's, when it has one there.
            let n = loaded[0].pair.persons[0].name.strip_suffix(" A")?;
            dir.join(format!("{n}.a.bvh")).is_file().then_some(n)
        });
        loaded.push(load_folder(dir, name, &compare_label(dir))?);
    }
    let title = args.title.clone().unwrap_or_else(|| title_of(&args.inputs));
    let mut pairs = Vec::new();
    for Loaded { pair, warnings } in loaded {
        for w in warnings {
            eprintln!("warning: {w}");
        }
        pairs.push(pair);
    }
    let input = ViewInput { title, pairs };
    let report = write_view(&input, &args.output)
        .with_context(|| format!("nothing was written to {}", args.output.display()))?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!(
        "wrote {} ({} frames, {:.1} s at {} fps; {:.1} MB: motion {:.1} MB, audio {:.1} MB before base64)",
        args.output.display(),
        report.frames,
        report.frames as f64 / report.fps,
        report.fps,
        report.bytes as f64 / 1e6,
        report.motion_bytes as f64 / 1e6,
        report.audio_bytes as f64 / 1e6,
    );
    if args.open {
        open(&args.output);
    }
    Ok(())
}

fn compare_label(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "compare".into())
}

fn title_of(inputs: &[PathBuf]) -> String {
    let names: Vec<String> = inputs
        .iter()
        .map(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string())
        })
        .collect();
    format!("dyad view: {}", names.join(" + "))
}

fn open(page: &Path) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else {
        "xdg-open"
    };
    if let Err(e) = std::process::Command::new(opener).arg(page).spawn() {
        eprintln!(
            "cannot open {} with {opener} ({e}); open it in a browser yourself",
            page.display()
        );
    }
}
