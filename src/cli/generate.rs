//! `dyad generate --model <bundle|run|checkpoint> --a a.wav --b b.wav -o <dir> [--backend
//! flex|wgpu|cuda]`: two voices in, two reacting characters out (SPEC 6).
//!
//! Writes `<name>.a.bvh`, `<name>.b.bvh` (65-joint rig, 30 fps), `<name>.a.wav`,
//! `<name>.b.wav` (16 kHz, padded to the common length: the layout `dyad metrics` reads),
//! `motion.npz`, `timing.json`, `preview.png`, `preview.gif` and `view.html` (the offline
//! viewer, `dyad view`). Everything is computed before
//! the first file is written, and each file is written atomically, so a failed run leaves
//! nothing half-written. Trajectories (`--trajectory`): `auto` (the trajectory model;
//! `--activity`, `--target-a/--target-b` through its target input), `target` (straight walks to
//! the targets), or `file` with `--trajectory-file` (see `dyad_runtime::trajectory` for its
//! format). One person
//! can be given instead of generated (`--given-a/--given-b <bvh>`, the paper's Table 4 task).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use dyad_data::rotation::Vec3;
use dyad_data::skeleton::Skeleton;
use dyad_model::Backend;
use dyad_model::stored::CheckpointChoice;
use dyad_runtime::output::Written;
use dyad_runtime::preview::{PreviewOptions, PreviewPerson, render_gif, render_png};
use dyad_runtime::rows::{motion_rows, positions, speaking};
use dyad_runtime::{
    Generated, GenerationOptions, Placement, Runtime, Start, TrajectorySource, Voice, generate,
    read_trajectory_file,
};
use indicatif::{ProgressBar, ProgressStyle};

/// Where the trajectories come from (`--trajectory`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TrajectoryArg {
    /// The trajectory model (`--activity`, `--target-a/--target-b` through its target input).
    Auto,
    /// Straight walks to --target-a/--target-b.
    Target,
    /// A trajectory file, `--trajectory-file` (CSV: time,person,x,z,facing).
    File,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// The trained model: a bundle (`dyad export`), a run folder or a checkpoint folder.
    #[arg(long)]
    pub model: PathBuf,
    /// Which checkpoint of a run: best, latest or step-N.
    #[arg(long, default_value = "best")]
    pub checkpoint: CheckpointChoice,
    /// Person A's speech (WAV, any rate; stereo is mixed down).
    #[arg(long)]
    pub a: PathBuf,
    /// Person B's speech.
    #[arg(long)]
    pub b: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Base name of the output files.
    #[arg(long, default_value = "clip")]
    pub name: String,
    /// Root seed of the diffusion noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Classifier-free guidance scale over the partner [default: the model's,
    /// `inference.guidance` of its training config].
    #[arg(long, value_parser = super::args::non_negative)]
    pub gamma: Option<f32>,
    /// Guidance scale over the own speech (dyad's; 1 = none; needs a model trained with
    /// `train.speech_mask_probability > 0`) [default: the model's, `inference.speech_guidance`].
    #[arg(long, value_parser = super::args::non_negative)]
    pub speech_gamma: Option<f32>,
    /// Trajectory blending weight of the input path (1 = input alone, "w/o blending").
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().alpha, value_parser = super::args::unit_interval)]
    pub alpha: f32,
    /// Frames played per window (of the 45 generated).
    #[arg(long, default_value_t = 15)]
    pub play: usize,
    #[command(flatten)]
    pub seam: super::args::SeamArgs,
    /// Where the trajectories come from.
    #[arg(long, value_enum, default_value_t = TrajectoryArg::Auto)]
    pub trajectory: TrajectoryArg,
    /// The trajectory file of `--trajectory file` (CSV: time,person,x,z,facing).
    #[arg(long, value_name = "CSV", required_if_eq("trajectory", "file"))]
    pub trajectory_file: Option<PathBuf>,
    /// Activity level 0-10 of the whole conversation for the trajectory model: the pair's
    /// mean walking speed, 10 = 1.5 m/s [default: the median of the model's training clips;
    /// for a model trained before it was stored, their mean].
    #[arg(long, value_parser = parse_activity)]
    pub activity: Option<f32>,
    /// Target floor point of A, `x,z` metres.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub target_a: Option<(f64, f64)>,
    /// Target floor point of B, `x,z` metres.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub target_b: Option<(f64, f64)>,
    /// Personal space: the persons' control paths are kept at least this many metres apart
    /// (0 = off). The pair constraints are dyad's addition, not in the paper:
    /// `--min-distance 0 --leash 0 --path-seam 0 --floor-guard false --seam dead` runs
    /// the paper's runtime (docs/runtime.md).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().min_distance, value_parser = super::args::non_negative_metres)]
    pub min_distance: f64,
    /// Leash: beyond this many metres from where the pair started, the trajectory model is
    /// given targets back home (0 = off; only with `--trajectory auto` and both persons
    /// generated).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().leash, value_parser = super::args::non_negative_metres)]
    pub leash: f64,
    /// Path seam: the trajectory model's path moved to start where each person's own path
    /// continues, the offset fading out over this many frames (0 = off; only with `--trajectory auto`). dyad's addition,
    /// not in the paper (docs/runtime.md, "The path seam").
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().path_seam)]
    pub path_seam: usize,
    /// Start distance between A and B (metres; they face each other).
    #[arg(long, default_value_t = 1.5)]
    pub distance: f64,
    /// Person A's motion is given (BVH of any known rig) and only B is generated.
    #[arg(long, conflicts_with = "given_b")]
    pub given_a: Option<PathBuf>,
    /// Person B's motion is given and only A is generated.
    #[arg(long)]
    pub given_b: Option<PathBuf>,
    /// Mask this person's partner (a or b, repeatable): its partner groups become the null
    /// tokens, so it does not react to the other person at all.
    #[arg(long, value_parser = ["a", "b"])]
    pub mask_partner: Vec<String>,
    /// Replace earlier outputs of the same name in the output folder.
    #[arg(long)]
    pub overwrite: bool,
    /// CPU threads [default: every core, or RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
    /// Do not write preview.png / preview.gif.
    #[arg(long)]
    pub no_preview: bool,
    /// Do not write view.html (the offline viewer page with both persons and their audio).
    #[arg(long)]
    pub no_view: bool,
    /// Backend the models run on (wgpu and cuda are cargo features of the binary).
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let (x, z) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}` is not a point; write x,z in metres, e.g. 1.5,-0.5"))?;
    let num = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{v}` is not a number"))
    };
    Ok((num(x)?, num(z)?))
}

fn parse_activity(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.0..=10.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "`{s}`: the activity level is a number from 0 to 10"
        )),
    }
}

fn given(path: &Option<PathBuf>, fps: f64) -> Result<Option<Vec<Vec<f32>>>> {
    let Some(path) = path else { return Ok(None) };
    let options = dyad_data::retarget::ImportOptions {
        fps,
        scale: None,
        map: None,
    };
    let imported = dyad_data::retarget::import_bvh(path, &options, &Skeleton::mixamo())
        .with_context(|| format!("cannot read the given motion {}", path.display()))?;
    Ok(Some(motion_rows(&imported.retargeted.motion)))
}

pub fn run(args: GenerateArgs) -> Result<()> {
    super::args::set_threads(args.threads)?;
    super::args::check_backend(args.backend)?;
    check_output(&args)?;
    let voices = [
        Voice::read(&args.a).context("person A's audio (--a)")?,
        Voice::read(&args.b).context("person B's audio (--b)")?,
    ];
    let runtime = Runtime::open_on(&args.model, args.checkpoint, args.backend)
        .with_context(|| format!("cannot load the model {}", args.model.display()))?;
    let fps = runtime.models.manifest.fps;
    let options = generation_options(&args, fps)?;
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
            .expect("a valid progress template"),
    );
    let started = std::time::Instant::now();
    let generated = generate(
        &runtime,
        [&voices[0], &voices[1]],
        &options,
        &mut |done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    for note in &generated.notes {
        eprintln!("note: {note}");
    }
    let info = run_info(&args, &runtime, &options, started.elapsed().as_secs_f64());
    let written =
        dyad_runtime::output::write_generation(&args.output, &args.name, &generated, fps, info)?;
    if !args.no_preview {
        write_previews(&generated, fps, &args.output)?;
    }
    if !args.no_view {
        write_viewer(&args, &generated, fps)?;
    }
    report(
        &args,
        &generated,
        &written,
        fps,
        started.elapsed().as_secs_f64(),
    );
    Ok(())
}

/// Refuses a name that is not a plain file name, and an existing output without
/// `--overwrite`, before anything is read.
fn check_output(args: &GenerateArgs) -> Result<()> {
    if args.name.is_empty() || args.name.contains(['/', '\\']) {
        bail!(
            "--name `{}`: use a plain file name (letters, digits, -, _)",
            args.name
        );
    }
    let existing = args.output.join(format!("{}.a.bvh", args.name));
    if existing.exists() && !args.overwrite {
        bail!(
            "{} exists; pass --overwrite to replace it or choose another --name / --output",
            existing.display()
        );
    }
    Ok(())
}

/// The runtime's options from the flags: the trajectory source, the start, given persons.
fn generation_options(args: &GenerateArgs, fps: f64) -> Result<GenerationOptions> {
    let targets = [args.target_a, args.target_b];
    let trajectory = match (args.trajectory, &args.trajectory_file) {
        (TrajectoryArg::File, Some(file)) => TrajectorySource::File(read_trajectory_file(file)?),
        (_, Some(file)) => bail!(
            "--trajectory-file {} goes with --trajectory file",
            file.display()
        ),
        (TrajectoryArg::Auto, None) => TrajectorySource::Model {
            activity: args.activity,
            target: targets,
        },
        (TrajectoryArg::Target, None) => TrajectorySource::Target {
            target: targets,
            speed: 1.0,
        },
        (TrajectoryArg::File, None) => unreachable!("clap requires --trajectory-file"),
    };
    Ok(GenerationOptions {
        gamma: args.gamma,
        speech_gamma: args.speech_gamma,
        alpha: args.alpha,
        play: args.play,
        blend_frames: args.seam.blend_frames(),
        seam_mode: args.seam.seam.into(),
        floor_guard: args.seam.floor_guard,
        seed: args.seed,
        trajectory,
        start: Start::Rest(Placement::facing_pair(args.distance)),
        given: [given(&args.given_a, fps)?, given(&args.given_b, fps)?],
        partner_masked: [
            args.mask_partner.iter().any(|p| p == "a"),
            args.mask_partner.iter().any(|p| p == "b"),
        ],
        speech_masked: [false, false],
        min_distance: args.min_distance,
        leash: args.leash,
        path_seam: args.path_seam,
    })
}

/// What `timing.json` records about the run besides the timings.
fn run_info(
    args: &GenerateArgs,
    runtime: &Runtime,
    options: &GenerationOptions,
    wall_seconds: f64,
) -> serde_json::Value {
    serde_json::json!({
        "model": runtime.models.dir.display().to_string(),
        "experiment": runtime.models.manifest.experiment,
        "step": runtime.models.manifest.step,
        "seed": args.seed,
        "gamma": runtime.gamma(options),
        "speech_gamma": runtime.speech_gamma(options),
        "alpha": args.alpha,
        "play": args.play,
        "blend": args.seam.blend_frames(),
        "seam": dyad_runtime::SeamMode::from(args.seam.seam),
        "floor_guard": args.seam.floor_guard,
        "min_distance": args.min_distance,
        "leash": args.leash,
        "path_seam": args.path_seam,
        // As before the value enum: `auto`, `target` or the trajectory file.
        "trajectory": match (&args.trajectory_file, args.trajectory) {
            (Some(file), _) => file.display().to_string(),
            (None, TrajectoryArg::Target) => "target".into(),
            (None, _) => "auto".into(),
        },
        "activity": (args.trajectory == TrajectoryArg::Auto)
            .then(|| args.activity.unwrap_or(runtime.models.manifest.default_activity())),
        "wall_seconds": wall_seconds,
    })
}

/// `preview.png` and `preview.gif` of both persons in `dir`.
fn write_previews(generated: &Generated, fps: f64, dir: &Path) -> Result<()> {
    let skeleton = Skeleton::mixamo();
    let pos: Vec<Vec<Vec<Vec3>>> = generated
        .frames
        .iter()
        .map(|f| positions(&skeleton, f))
        .collect();
    let talk: Vec<Vec<bool>> = generated.speech.iter().map(|s| speaking(s)).collect();
    let persons = [
        PreviewPerson {
            positions: &pos[0],
            speaking: &talk[0],
            label: "A",
        },
        PreviewPerson {
            positions: &pos[1],
            speaking: &talk[1],
            label: "B",
        },
    ];
    let preview = PreviewOptions {
        fps,
        ..PreviewOptions::default()
    };
    render_png(&persons, &skeleton, &preview, &dir.join("preview.png"))?;
    render_gif(&persons, &skeleton, &preview, &dir.join("preview.gif"))?;
    Ok(())
}

/// `view.html`: the offline viewer of both persons with their audio.
fn write_viewer(args: &GenerateArgs, generated: &Generated, fps: f64) -> Result<()> {
    let person = |i: usize, name: &str| -> Result<dyad_view::PersonInput> {
        Ok(dyad_view::PersonInput {
            name: name.to_string(),
            motion: dyad_runtime::output::to_motion(&generated.frames[i], fps)?,
            audio: Some(dyad_view::Audio {
                samples: generated.audio[i].clone(),
                sample_rate: dyad_data::audio::resample::PIPELINE_RATE,
            }),
        })
    };
    let input = dyad_view::ViewInput {
        title: format!("{} (dyad generate, seed {})", args.name, args.seed),
        pairs: vec![dyad_view::PairInput {
            label: "generated".into(),
            persons: [person(0, "A")?, person(1, "B")?],
        }],
    };
    let report = dyad_view::write_view(&input, &args.output.join("view.html"))?;
    for w in &report.warnings {
        eprintln!("note: view.html: {w}");
    }
    Ok(())
}

/// The closing lines: frames, latency, and the files written.
fn report(args: &GenerateArgs, generated: &Generated, written: &Written, fps: f64, seconds: f64) {
    let l = &generated.latency;
    eprintln!(
        "generated {} frames ({:.1} s) of A and B in {:.1} s: {} windows, median {:.0} ms, p95 {:.0} ms per window, real-time factor {:.2}, {} deadline misses; look-ahead {:.2} s + features {:.2} s",
        generated.frames[0].len(),
        generated.frames[0].len() as f64 / fps,
        seconds,
        l.windows,
        l.median_ms,
        l.p95_ms,
        l.real_time_factor,
        l.deadline_misses,
        l.lookahead_seconds,
        l.feature_delay_seconds
    );
    eprintln!(
        "wrote {}, {}, {}, {}, {}, {}{}",
        written.bvh[0].display(),
        written.bvh[1].display(),
        written.wav[0].display(),
        written.wav[1].display(),
        written.npz.display(),
        written.timing.display(),
        match (args.no_preview, args.no_view) {
            (true, true) => String::new(),
            (false, true) => format!(", preview.png, preview.gif in {}", args.output.display()),
            (true, false) => format!(", view.html in {}", args.output.display()),
            (false, false) => format!(
                ", preview.png, preview.gif, view.html in {}",
                args.output.display()
            ),
        }
    );
}
