//! `dyad eval --model <bundle|run|checkpoint> --data <cache> [--split test] [--replications R]
//! [--task two-person|interaction|single] [--no-audio] [--alpha A] [--gamma G]
//! [--min-distance M] [--leash L] [--path-seam N] [--probes] [--backend flex|wgpu|cuda] -o <dir>`: generates the split as the paper
//! evaluates (T-pose start at each person's ground-truth first-frame placement, trajectories
//! from the trajectory model on audio only), scores it and writes `<dir>/results.json` (mean
//! and 95 % CI over R seeds, per-clip values, the GT row, Inf.Time) for `dyad table`.
//!
//! Files: `<dir>/reference/` (ground truth) and `<dir>/seed-<k>/` (generated) in the
//! `dyad metrics` layout, so `dyad metrics --reference <dir>/reference --generated
//! <dir>/seed-0` gives seed 0's numbers; `<dir>/seed-<k>/<clip>.result.json` marks a clip done
//! (a rerun generates only what is missing). See `dyad_eval::run` for the whole protocol.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use dyad_data::dataset::Split;
use dyad_eval::Metric;
use dyad_eval::results::{SystemResults, Task};
use dyad_eval::run::{EvalOptions, EvalProgress, EvalSummary, EvalTask, evaluate};
use dyad_model::Backend;
use dyad_model::stored::CheckpointChoice;
use indicatif::{ProgressBar, ProgressStyle};

/// Which evaluation (`--task`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TaskArg {
    /// Both persons generated (paper Tables 3 and 5).
    TwoPerson,
    /// One person generated with the partner's ground truth given, both directions (Table 4).
    Interaction,
    /// Single-person clips (BEAT layout), the speaker from its own speech (Table 2).
    Single,
}

/// Which split (`--split`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    Train,
    Val,
    Test,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The trained model: a bundle (`dyad export`), a run folder or a checkpoint folder.
    #[arg(long)]
    pub model: PathBuf,
    /// Which checkpoint of a run: best, latest or step-N.
    #[arg(long, default_value = "best")]
    pub checkpoint: CheckpointChoice,
    /// The prepared cache (`dyad prepare`) whose split is evaluated.
    #[arg(long)]
    pub data: PathBuf,
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Generation seeds 0..R (mean and 95 % CI over them; the seeds of the diffusion noise).
    #[arg(short = 'R', long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    pub replications: u64,
    #[arg(long, value_enum, default_value = "two-person")]
    pub task: TaskArg,
    /// Do not write the viewer pages (`<dir>/seed-0/<clip>.view.html`: seed 0 beside the
    /// ground truth, both with their audio).
    #[arg(long)]
    pub no_view: bool,
    /// Interaction task only: switch the audio off. A model with an own-speech null token
    /// (trained with train.speech_mask_probability > 0) gets both speech groups replaced by
    /// its null tokens; an older model gets both voices replaced by silence (an approximation;
    /// eval prints which). The trajectory model hears silence either way.
    #[arg(long)]
    pub no_audio: bool,
    /// Trajectory blending weight of the input path, 0..=1 (1 = no blending: the paper's
    /// "w/o blending" ablation of Table 5).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().alpha, value_parser = super::args::unit_interval)]
    pub alpha: f32,
    /// Classifier-free guidance scale over the partner [default: the model's,
    /// `inference.guidance` of its training config].
    #[arg(long, value_parser = super::args::non_negative)]
    pub gamma: Option<f32>,
    /// Guidance scale over the own speech (dyad's; 1 = none; needs a model trained with
    /// `train.speech_mask_probability > 0`) [default: the model's, `inference.speech_guidance`].
    #[arg(long, value_parser = super::args::non_negative)]
    pub speech_gamma: Option<f32>,
    /// Personal space of the control paths, metres (0 = off). dyad's addition, not in the
    /// paper: `--min-distance 0 --leash 0 --path-seam 0 --floor-guard false --seam dead`
    /// evaluates the paper's runtime (docs/runtime.md).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().min_distance, value_parser = super::args::non_negative_metres)]
    pub min_distance: f64,
    /// Leash radius about where the pair started, metres (0 = off; dyad's addition, not in
    /// the paper).
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().leash, value_parser = super::args::non_negative_metres)]
    pub leash: f64,
    /// Path seam: the trajectory model's path moved to start where each person's own path
    /// continues, the offset fading out over this many frames (0 = off). dyad's addition,
    /// not in the paper (docs/runtime.md, "The path seam").
    #[arg(long, default_value_t = dyad_runtime::GenerationOptions::default().path_seam)]
    pub path_seam: usize,
    #[command(flatten)]
    pub seam: super::args::SeamArgs,
    /// Also run the counterfactual probes (two-person task, seed 0): own speech swapped,
    /// partner swapped, activity at 0 and 10 (docs/metrics.md); stored as `probes` in
    /// results.json.
    #[arg(long)]
    pub probes: bool,
    /// Output folder (results.json, reference/, seed-<k>/). A rerun reuses the clips whose
    /// results exist there.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Generate and score every clip again: delete the earlier results.json, reference/ and
    /// seed-<k>/ at the output first.
    #[arg(long)]
    pub overwrite: bool,
    /// CPU threads [default: every core, or RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
    /// Backend the models generate on (wgpu and cuda are cargo features of the binary).
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

/// `--overwrite`: removes what an earlier `dyad eval` wrote into `dir` (and nothing else).
fn clear_earlier(dir: &std::path::Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries {
        let path = entry
            .with_context(|| format!("cannot list {}", dir.display()))?
            .path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let ours = match name.as_deref() {
            Some("results.json") => true,
            Some("reference") => path.is_dir(),
            Some(n) => n.starts_with("seed-") && path.is_dir(),
            None => false,
        };
        if ours {
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.with_context(|| format!("--overwrite: cannot remove {}", path.display()))?;
        }
    }
    Ok(())
}

/// The Ours-vs-GT table of the two-person benchmark (Table 3's columns, and BA_gain beside BA).
pub const TABLE_METRICS: [Metric; 8] = [
    Metric::Fpd,
    Metric::Ba,
    Metric::BaGain,
    Metric::Div,
    Metric::Dyn,
    Metric::FootSlid,
    Metric::Fdd,
    Metric::InteractionDiv,
];

/// The columns of the paper's table for a task: Table 3's for two persons, Table 2's for
/// single persons (Inf.Time is printed below the table), Table 4's for the interaction task.
fn task_metrics(task: Task) -> &'static [Metric] {
    match task {
        Task::TwoPerson => &TABLE_METRICS,
        Task::Single => &[
            Metric::Fpd,
            Metric::Ba,
            Metric::BaGain,
            Metric::Div,
            Metric::FootSlid,
        ],
        Task::Interaction => &[
            Metric::Fpd,
            Metric::Div,
            Metric::FootSlid,
            Metric::Fdd,
            Metric::InteractionDiv,
        ],
    }
}

/// A Markdown table of `label` (the system) and GT, mean +- 95 % CI per metric, with the
/// columns of the paper's table for the results' task.
pub fn two_row_table(results: &SystemResults, label: &str) -> String {
    let metrics = task_metrics(results.task);
    let cell = |summary: Option<&dyad_eval::results::MetricSummary>, m: Metric| match summary {
        Some(s) => format!("{:.*} ± {:.*}", m.decimals(), s.mean, m.decimals(), s.ci95),
        None => "-".into(),
    };
    let mut out = String::from("| |");
    for &m in metrics {
        out.push_str(&format!(
            " {} {} |",
            m.column_label(),
            m.direction().arrow()
        ));
    }
    out.push_str("\n|---|");
    out.push_str(&"---|".repeat(metrics.len()));
    out.push_str(&format!("\n| {label} |"));
    for &m in metrics {
        out.push_str(&format!(" {} |", cell(results.metrics.get(&m), m)));
    }
    out.push_str("\n| GT |");
    for &m in metrics {
        let gt = results
            .ground_truth
            .as_ref()
            .and_then(|g| g.metrics.get(&m));
        out.push_str(&format!(" {} |", cell(gt, m)));
    }
    out.push('\n');
    out
}

/// Runs the evaluation with a progress bar; shared with `dyad quickstart`.
pub fn run_with_bar(options: &EvalOptions) -> Result<EvalSummary> {
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} clips  {msg}")
            .expect("a valid progress template"),
    );
    let summary = evaluate(options, &mut |p| match p {
        EvalProgress::Plan { units, .. } => bar.set_length(units as u64),
        EvalProgress::Unit {
            index,
            seed,
            name,
            reused,
        } => {
            bar.set_position(index as u64);
            let what = if reused { "done earlier" } else { "generating" };
            bar.set_message(format!("seed {seed} {name}: {what}"));
        }
        EvalProgress::Frames { done, total } => {
            let msg = bar.message();
            let head = msg.split(" [").next().unwrap_or_default().to_string();
            bar.set_message(format!("{head} [{done}/{total} frames]"));
        }
        EvalProgress::Scoring { what } => {
            bar.set_position(bar.length().unwrap_or(0));
            bar.set_message(format!("scoring {what}"));
        }
    })
    .with_context(|| format!("evaluating {}", options.model.display()))?;
    bar.finish_and_clear();
    Ok(summary)
}

/// Runs the probes (`--probes`) with a spinner; shared with `dyad quickstart`.
pub fn run_probes_with_bar(options: &EvalOptions) -> Result<dyad_eval::probes::ProbeResults> {
    let bar = ProgressBar::new_spinner().with_style(
        ProgressStyle::with_template("{spinner} probes: {msg}").expect("a valid progress template"),
    );
    let probe = dyad_eval::probes::ProbeOptions {
        model: options.model.clone(),
        checkpoint: options.checkpoint,
        backend: options.backend,
        data: options.data.clone(),
        split: options.split,
        seed: 0,
        alpha: options.alpha,
    };
    let out = dyad_eval::probes::run_probes(&probe, &mut |what| {
        bar.set_message(what.to_string());
        bar.tick();
    })
    .with_context(|| format!("probing {}", options.model.display()))?;
    bar.finish_and_clear();
    Ok(out)
}

/// One `dyad view` page per pair of seed 0, side by side with the ground truth.
fn write_views(summary: &EvalSummary) -> Result<()> {
    let Some(seed0) = summary.seed_dirs.first() else {
        return Ok(());
    };
    let names = dyad_view::pair_names(seed0).unwrap_or_default();
    for name in &names {
        let generated = dyad_view::load_folder(seed0, Some(name), "generated (seed 0)")?;
        let mut pairs = vec![generated.pair];
        if let Ok(gt) = dyad_view::load_folder(&summary.reference_dir, Some(name), "ground truth") {
            pairs.push(gt.pair);
        }
        let input = dyad_view::ViewInput {
            title: format!("{name}: dyad eval"),
            pairs,
        };
        dyad_view::write_view(&input, &seed0.join(format!("{name}.view.html")))?;
    }
    if !names.is_empty() {
        eprintln!(
            "viewer pages: {} ({} pair(s), generated beside the ground truth)",
            seed0.join("<clip>.view.html").display(),
            names.len()
        );
    }
    Ok(())
}

pub fn run(args: EvalArgs) -> Result<()> {
    super::args::check_backend(args.backend)?;
    if args.no_audio && args.task != TaskArg::Interaction {
        bail!("--no-audio belongs to --task interaction (the two-person task always hears both)");
    }
    if args.probes && args.task != TaskArg::TwoPerson {
        bail!(
            "--probes belongs to --task two-person (the probes set up their own generations of the two-person test clips)"
        );
    }
    super::args::set_threads(args.threads)?;
    if args.overwrite {
        clear_earlier(&args.output)?;
    }
    let options = EvalOptions {
        model: args.model,
        checkpoint: args.checkpoint,
        backend: args.backend,
        data: args.data,
        split: match args.split {
            SplitArg::Train => Split::Train,
            SplitArg::Val => Split::Val,
            SplitArg::Test => Split::Test,
        },
        replications: args.replications,
        task: match args.task {
            TaskArg::TwoPerson => EvalTask::TwoPerson,
            TaskArg::Interaction => EvalTask::Interaction,
            TaskArg::Single => EvalTask::Single,
        },
        audio: !args.no_audio,
        alpha: args.alpha,
        gamma: args.gamma,
        speech_gamma: args.speech_gamma,
        min_distance: args.min_distance,
        leash: args.leash,
        path_seam: args.path_seam,
        blend_frames: args.seam.blend_frames(),
        seam_mode: args.seam.seam.into(),
        floor_guard: args.seam.floor_guard,
        output: args.output,
    };
    let started = std::time::Instant::now();
    let mut summary = run_with_bar(&options)?;
    if args.probes {
        let probes = run_probes_with_bar(&options)?;
        summary.results.probes = Some(probes);
        summary.results.write(&summary.results_path)?;
    }
    print!(
        "{}",
        two_row_table(&summary.results, &summary.results.system)
    );
    println!("\nMotion-quality battery beside the ground truth:\n");
    print!(
        "{}",
        dyad_eval::report::quality_table(&summary.results, &summary.results.system)
    );
    if let Some(p) = &summary.results.probes {
        println!("\nCounterfactual probes:\n");
        print!("{}", dyad_eval::report::probe_table(p));
    }
    eprintln!(
        "evaluated {} clip(s) x {} seed(s) in {:.1} s ({} generated, {} done earlier); results {}, reference {}, generated {}",
        summary.results.clips.len() / summary.seed_dirs.len().max(1),
        summary.seed_dirs.len(),
        started.elapsed().as_secs_f64(),
        summary.generated,
        summary.reused,
        summary.results_path.display(),
        summary.reference_dir.display(),
        options.output.join("seed-<k>").display()
    );
    for (metric, why) in &summary.results.skipped {
        eprintln!("{metric} not computed: {why}");
    }
    if !args.no_view {
        write_views(&summary)?;
    }
    if let Some(off) = summary.audio_off {
        eprintln!("{}", off.describe());
    }
    if let Some(t) = &summary.results.inference_time {
        let frames = match summary.results.task {
            Task::TwoPerson => "two-person frames",
            // One person generated per window (the other given).
            Task::Single | Task::Interaction => "frames of one generated person",
        };
        eprintln!(
            "Inf.Time {:.1} ms per 100 {frames} ({}, {})",
            t.ms_per_100_frames, t.backend, t.device
        );
    }
    Ok(())
}
