//! `dyad quickstart [-o out/quickstart] [--steps N] [--replications R] [--seed N]
//! [--threads N] [--overwrite]`: the whole chain on
//! data it makes itself — synthesize the two-person set, prepare it into a cache, cut training
//! windows, train both models with `experiments/quickstart.toml` (the tiny model with the
//! benchmark's recipe; written into the output folder with `tiny.toml` and `base.toml`, so
//! the run is reproducible from there), generate a two-person clip from
//! the test split's first pair of voices (`generate/`: BVH, WAV, previews, `view.html`),
//! evaluate the test split as the paper does (`eval/`, R = 2 seeds) and print the Ours-vs-GT
//! table and the quality battery's headline figures beside the ground truth (BA_gain, jerk,
//! hand speed, drift, facing), then a summary naming every output.

use super::prepare::run_prepare;
use anyhow::{Context, Result};
use clap::Args;
use dyad_data::dataset::cache::Cache;
use dyad_data::dataset::prepare::{PrepareConfig, open_verified};
use dyad_data::dataset::{DatasetKind, Split, WindowConfig, WindowDataset};
use dyad_synth::{SynthConfig, generate};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct QuickstartArgs {
    /// Folder for everything the quickstart writes.
    #[arg(short, long, default_value = "out/quickstart")]
    pub output: PathBuf,
    /// Root seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Training steps of the tiny run (experiments/quickstart.toml says 800).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Evaluation seeds (the paper uses 5; 2 keeps the quickstart fast).
    #[arg(short = 'R', long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    pub replications: u64,
    /// Start again in a folder that holds an earlier quickstart (it is replaced stage by
    /// stage).
    #[arg(long)]
    pub overwrite: bool,
    /// CPU threads [default: every core, or RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
}

/// The experiment configs the quickstart trains with (the repository's own files).
const BASE_TOML: &str = include_str!("../../experiments/base.toml");
const TINY_TOML: &str = include_str!("../../experiments/tiny.toml");
const QUICKSTART_TOML: &str = include_str!("../../experiments/quickstart.toml");

pub fn run(args: QuickstartArgs) -> Result<()> {
    super::args::refuse_existing(&args.output, args.overwrite)?;
    super::args::set_threads(args.threads)?;
    let t0 = Instant::now();
    let (data, cache) = (args.output.join("synth"), args.output.join("cache"));
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;

    eprintln!(
        "[1/6] synthesizing the two-person dataset into {}",
        data.display()
    );
    let synth = SynthConfig {
        seed: args.seed,
        ..SynthConfig::default()
    };
    generate(&synth, &data, &mut |_| {}).context("synthesizing the dataset")?;

    eprintln!("[2/6] preparing it into {}", cache.display());
    let config = PrepareConfig {
        split_seed: args.seed,
        ..PrepareConfig::default()
    };
    run_prepare(DatasetKind::Synth, &data, &cache, &config, false)?;

    eprintln!("[3/6] cutting training windows");
    let cache = open_verified(&cache)?;
    describe_windows(&cache, args.seed)?;

    eprintln!("[4/6] training the tiny config (both models) on it");
    let run = train_tiny(&args, &cache.dir)?;
    let t_train = t0.elapsed().as_secs_f64();

    // A two-person clip from two voices: the test split's first pair.
    let generated = args.output.join("generate");
    let (test, _) = dyad_eval::reference::load_split(&cache.dir, Split::Test)?;
    let first = &test[0];
    eprintln!(
        "[5/6] generating a two-person clip from {} and {} into {}",
        first.wavs[0].display(),
        first.wavs[1].display(),
        generated.display()
    );
    let voices = [first.wavs[0].as_path(), first.wavs[1].as_path()];
    generate_clip(&args, &run, voices, &generated)?;
    // `dyad generate` writes the viewer page next to the clip.
    let view = generated.join("view.html");

    let eval_dir = args.output.join("eval");
    eprintln!(
        "[6/6] evaluating the test split ({} clip(s) x {} seed(s)) into {}",
        test.len(),
        args.replications,
        eval_dir.display()
    );
    let eval = evaluate(&args, &run, &cache.dir, &eval_dir)?;
    eprintln!(
        "\ndone in {:.1} s (training and earlier steps {:.1} s, generation + evaluation {:.1} s). Outputs:\n  dataset       {}\n  cache         {} (manifest {})\n  run           {} (loss curve {})\n  generated     {} (clip.a/b.bvh, clip.a/b.wav, motion.npz, timing.json, preview.png, preview.gif)\n  viewer        {}\n  evaluation    {} (reference/, seed-<k>/ in the `dyad metrics` layout)\n  results       {}\nRender a paper table from results with `dyad table experiments/tables/table3.toml`, the whole quality battery with `dyad table experiments/tables/quality_quickstart.toml --results-root {}`.",
        t0.elapsed().as_secs_f64(),
        t_train,
        t0.elapsed().as_secs_f64() - t_train,
        data.display(),
        cache.dir.display(),
        cache.dir.join("manifest.csv").display(),
        run.display(),
        run.join("loss.png").display(),
        generated.display(),
        view.display(),
        eval_dir.display(),
        eval.results_path.display(),
        args.output.display(),
    );
    Ok(())
}

/// Step 3: cuts each split into training windows and prints their count and mean activity.
fn describe_windows(cache: &Cache, seed: u64) -> Result<()> {
    for split in [Split::Train, Split::Test] {
        let clips = Arc::new(cache.load_clips(Some(split))?);
        let windows = WindowDataset::new(clips.clone(), WindowConfig::default(), 0, seed);
        let pairs = clips.iter().filter(|c| c.persons.len() == 2).count();
        let mean_activity = if windows.is_empty() {
            0.0
        } else {
            (0..windows.len())
                .filter_map(|i| windows.get(i))
                .map(|w| f64::from(w.activity))
                .sum::<f64>()
                / windows.len() as f64
        };
        eprintln!(
            "  {}: {} clips ({pairs} two-person), {} windows of {} frames, mean activity {:.2}",
            split.as_str(),
            clips.len(),
            windows.len(),
            windows.config().span(),
            mean_activity
        );
    }
    Ok(())
}

/// Step 4: writes the configs next to the run and trains `quickstart.toml` on the cache; the
/// run folder.
fn train_tiny(args: &QuickstartArgs, cache_dir: &Path) -> Result<PathBuf> {
    let configs = args.output.join("config");
    std::fs::create_dir_all(&configs)
        .with_context(|| format!("cannot create {}", configs.display()))?;
    std::fs::write(configs.join("base.toml"), BASE_TOML)
        .context("writing the quickstart's base.toml")?;
    std::fs::write(configs.join("tiny.toml"), TINY_TOML)
        .context("writing the quickstart's tiny.toml")?;
    std::fs::write(configs.join("quickstart.toml"), QUICKSTART_TOML)
        .context("writing the quickstart's quickstart.toml")?;
    let cache_path = cache_dir.display().to_string().replace('\\', "/");
    let mut overrides = vec![
        format!("experiment.seed={}", args.seed),
        format!("data.sources.0.path={cache_path:?}"),
        format!("data.sources.1.path={cache_path:?}"),
    ];
    if let Some(steps) = args.steps {
        overrides.push(format!("train.max_steps={steps}"));
        overrides.push(format!("train.warmup_steps={}", (steps / 10).min(20)));
    }
    let (cfg, source) = dyad_train::config::load(&configs.join("quickstart.toml"), &overrides)?;
    let run = args.output.join("runs").join(&cfg.experiment.name);
    let options = dyad_train::TrainOptions {
        run_dir: run.clone(),
        mode: dyad_train::RunMode::Overwrite,
        backend: dyad_train::Backend::Flex,
        stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    };
    let mut observer = super::train::BarObserver::new();
    let summary = dyad_train::train(&cfg, &source, &options, &mut observer)?;
    observer.finish();
    super::train::print_summary(&summary, &run);
    if let (Some(first), Some(last)) = (summary.validations.first(), summary.validations.last()) {
        eprintln!(
            "  validation loss {:.4} at step {} -> {:.4} at step {}",
            first.1, first.0, last.1, last.0
        );
    }
    Ok(run)
}

/// Step 5: `dyad generate` with its defaults on two voices into `output`.
fn generate_clip(
    args: &QuickstartArgs,
    run: &Path,
    voices: [&Path; 2],
    output: &Path,
) -> Result<()> {
    super::generate::run(super::generate::GenerateArgs {
        model: run.to_path_buf(),
        checkpoint: dyad_model::stored::CheckpointChoice::Best,
        a: voices[0].to_path_buf(),
        b: voices[1].to_path_buf(),
        output: output.to_path_buf(),
        name: "clip".into(),
        seed: args.seed,
        gamma: None,
        speech_gamma: None,
        alpha: 0.5,
        play: 15,
        seam: super::args::SeamArgs::default(),
        trajectory: super::generate::TrajectoryArg::Auto,
        trajectory_file: None,
        activity: None,
        target_a: None,
        target_b: None,
        min_distance: dyad_runtime::GenerationOptions::default().min_distance,
        leash: dyad_runtime::GenerationOptions::default().leash,
        path_seam: dyad_runtime::GenerationOptions::default().path_seam,
        distance: 1.5,
        given_a: None,
        given_b: None,
        mask_partner: Vec::new(),
        overwrite: true,
        no_preview: false,
        no_view: false,
        threads: None,
        backend: dyad_model::Backend::Flex,
    })
}

/// Step 6: evaluates the test split as the paper does and prints the Ours-vs-GT table and
/// the quality battery's headline figures.
fn evaluate(
    args: &QuickstartArgs,
    run: &Path,
    data: &Path,
    output: &Path,
) -> Result<dyad_eval::run::EvalSummary> {
    let eval = super::eval::run_with_bar(&dyad_eval::run::EvalOptions {
        model: run.to_path_buf(),
        checkpoint: dyad_model::stored::CheckpointChoice::Best,
        backend: dyad_model::Backend::Flex,
        data: data.to_path_buf(),
        split: Split::Test,
        replications: args.replications,
        task: dyad_eval::run::EvalTask::TwoPerson,
        audio: true,
        alpha: dyad_runtime::GenerationOptions::default().alpha,
        gamma: None,
        speech_gamma: None,
        min_distance: dyad_runtime::GenerationOptions::default().min_distance,
        leash: dyad_runtime::GenerationOptions::default().leash,
        path_seam: dyad_runtime::GenerationOptions::default().path_seam,
        blend_frames: dyad_runtime::GenerationOptions::default().blend_frames,
        seam_mode: dyad_runtime::GenerationOptions::default().seam_mode,
        floor_guard: dyad_runtime::GenerationOptions::default().floor_guard,
        output: output.to_path_buf(),
    })?;
    println!(
        "\nTwo-person benchmark on the synthetic test split (mean ± 95 % CI over {} seeds):\n",
        args.replications
    );
    print!(
        "{}",
        super::eval::two_row_table(&eval.results, "Ours (tiny)")
    );
    println!(
        "\nDoes it move like the data? BA_gain (BA over random onsets), median upper-body jerk (m/s^3), p95 hand speed (m/s), the pair's drift (m per 10 s) and facing the partner, beside the ground truth (docs/metrics.md):\n"
    );
    print!(
        "{}",
        dyad_eval::report::headline_table(&eval.results, "Ours (tiny)")
    );
    Ok(eval)
}
