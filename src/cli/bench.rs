//! `dyad bench [--size paper|camdm|tiny] [--model <bundle|run|checkpoint>] [--threads N]
//! [--steps 8] [--gamma G] [--windows N] [--backend flex|wgpu|cuda] [--json]`: per-window latency of the denoiser alone
//! (both persons, guidance doubling the batch when gamma != 1, all diffusion steps: what the
//! PyTorch anchor `shared/bench/torch_denoiser.py` times) and of the whole two-person step
//! (trajectory model, blending, denoiser, decoding, dead blending), the generated frames per
//! second and the real-time factor for two persons. Random weights unless `--model` is given
//! (timing only). The inference matmuls are bf16x3 on the AMX tile unit where the CPU has it
//! (`DYAD_MATMUL=f32` times Flex's f32 gemm instead; `dyad_model::matmul_precision`), printed
//! with the backend. `--train` times training steps instead (`cli/bench_train.rs`). On a GPU
//! backend (`--backend wgpu|cuda`, a cargo feature of the binary) the models run Burn's
//! kernels there, every window ends with its result read back to the host (so the time is the
//! whole window's), and the device memory Burn's pool holds at the end (its high-water mark:
//! freed pages stay reserved) is printed too.

use std::time::Instant;

use anyhow::{Context, Result};
use burn::tensor::{Device, Tensor};
use clap::{Args, ValueEnum};
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_model::stored::CheckpointChoice;
use dyad_model::{
    Backend, DiffusionConfig, MotionConditions, MotionDenoiser, MotionDenoiserConfig,
    TrajectoryModel, TrajectoryModelConfig, TransformerConfig,
};
use dyad_runtime::latency::quantile;
use dyad_runtime::{
    Generator, LoopConfig, MotionStep, Runtime, Start, TrajectorySource, TrajectoryStep,
};
use rand::SeedableRng;

/// The objective `--train` times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossChoice {
    /// dyad's own: L_samp and the FK terms (pos, vel, smo, foot).
    Dyad,
    /// The PyTorch anchor's (`torch_train_step.py`): MSE on x0 + 0.5 x frame-difference MSE.
    Anchor,
}

/// Network sizes of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Size {
    /// The paper's printout: d_model 512, 4 heads, ff 1024, 4 layers.
    Paper,
    /// d_model 256, ff 1024 (the anchor's `--size camdm`).
    Camdm,
    /// experiments/tiny.toml: d_model 64, 2 heads, ff 128, 2 layers.
    Tiny,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Network size (random weights); ignored with --model.
    #[arg(long, value_enum, default_value_t = Size::Paper)]
    pub size: Size,
    /// Time a trained model instead (bundle, run or checkpoint folder).
    #[arg(long)]
    pub model: Option<std::path::PathBuf>,
    /// CPU threads [default: every core, or RAYON_NUM_THREADS].
    #[arg(long, value_parser = super::args::at_least_one)]
    pub threads: Option<usize>,
    /// Seed of the diffusion noise the timed sampler draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Diffusion steps.
    #[arg(long, default_value_t = 8)]
    pub steps: usize,
    /// Guidance gamma (!= 1 doubles the batch: A and B, conditional and unconditional).
    #[arg(long, default_value_t = 2.0)]
    pub gamma: f32,
    /// Timed windows (after one warm-up window).
    #[arg(long, default_value_t = 10)]
    pub windows: usize,
    /// Random weights with `cacheable_conditions` on, timed on the cached inference path
    /// (conditions encoded once per window); ignored with --model (a model runs its own path).
    #[arg(long)]
    pub cached: bool,
    /// Backend (wgpu and cuda are cargo features of the binary).
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Time whole training steps instead (forward, loss, backward, clipping, AdamW, EMA) on
    /// synthetic windows, in windows/s (`cli/bench_train.rs`).
    #[arg(long, conflicts_with_all = ["model", "cached"])]
    pub train: bool,
    /// --train: the experiment config whose model and train sections to time (instead of --size).
    #[arg(long, requires = "train", conflicts_with = "size")]
    pub config: Option<std::path::PathBuf>,
    /// --train: windows per step.
    #[arg(long, default_value_t = 64, requires = "train", value_parser = clap::value_parser!(u32).range(1..))]
    pub batch: u32,
    /// --train: the objective.
    #[arg(long, value_enum, default_value_t = LossChoice::Dyad, requires = "train")]
    pub loss: LossChoice,
    /// --train: timed steps (after the warm-up steps).
    #[arg(long, default_value_t = 5, requires = "train", value_parser = clap::value_parser!(u32).range(1..))]
    pub runs: u32,
    /// --train: untimed warm-up steps.
    #[arg(long, default_value_t = 2, requires = "train")]
    pub warmup: u32,
}

pub fn transformer(size: Size) -> (TransformerConfig, TransformerConfig) {
    let t = |d_model, n_heads, n_layers, d_ff| TransformerConfig {
        d_model,
        n_heads,
        n_layers,
        d_ff,
        dropout: 0.0,
    };
    match size {
        Size::Paper => (t(512, 4, 4, 1024), t(256, 4, 4, 1024)),
        Size::Camdm => (t(256, 4, 4, 1024), t(256, 4, 4, 1024)),
        Size::Tiny => (t(64, 2, 2, 128), t(32, 2, 1, 64)),
    }
}

/// The models to time: a trained one (`--model`) or random weights of `--size`.
fn models(args: &BenchArgs, device: &Device) -> Result<(MotionDenoiser, TrajectoryModel, String)> {
    if let Some(path) = &args.model {
        let rt = Runtime::open_on(path, CheckpointChoice::Best, args.backend)?;
        let motion = rt
            .models
            .motion
            .context("the model has no motion denoiser")?;
        let trajectory = rt
            .models
            .trajectory
            .context("the model has no trajectory model")?;
        return Ok((motion, trajectory, format!("model {}", path.display())));
    }
    let (m, t) = transformer(args.size);
    let motion = MotionDenoiserConfig {
        transformer: m,
        cacheable_conditions: args.cached,
        ..MotionDenoiserConfig::default()
    }
    .init(device)?;
    let trajectory = TrajectoryModelConfig {
        transformer: t,
        cacheable_conditions: args.cached,
        ..TrajectoryModelConfig::default()
    }
    .init(device)?;
    let what = format!(
        "random weights, size {:?}, {} path",
        args.size,
        if args.cached { "cached" } else { "full" }
    );
    Ok((motion, trajectory, what.to_lowercase()))
}

fn steps(args: &BenchArgs, device: &Device) -> Result<(MotionStep, TrajectoryStep, String)> {
    let diffusion = DiffusionConfig {
        steps: args.steps,
        ..DiffusionConfig::default()
    }
    .init()?;
    let (motion, trajectory, what) = models(args, device)?;
    Ok((
        MotionStep {
            model: motion,
            diffusion: diffusion.clone(),
            gamma: args.gamma,
            speech_gamma: 1.0,
            device: device.clone(),
        },
        TrajectoryStep {
            model: trajectory,
            diffusion,
            device: device.clone(),
        },
        what,
    ))
}

/// Milliseconds of each of `windows` calls of `run`, after one untimed warm-up call.
fn time_windows(windows: usize, mut run: impl FnMut() -> Result<()>) -> Result<Vec<f64>> {
    run()?;
    (0..windows)
        .map(|_| {
            let t0 = Instant::now();
            run()?;
            Ok(t0.elapsed().as_secs_f64() * 1e3)
        })
        .collect()
}

fn bench(args: &BenchArgs) -> Result<serde_json::Value> {
    let device = args.backend.device()?;
    let (motion, trajectory, what) = steps(args, &device)?;
    let (p, f) = (motion.past_frames(), motion.future_frames());
    let summary = motion.model.summary();
    let motion_path = motion.model.inference_path();
    let step_config = motion.model.config.clone();
    let flops = motion.model.config.flops_per_sample();
    let batch = if args.gamma == 1.0 { 2 } else { 4 };

    // The denoiser alone: both persons (x CFG) through all steps, as the anchor times it.
    let conditions = MotionConditions {
        past_motion: Tensor::zeros([2, p, MOTION_DIM], &device),
        trajectory: Tensor::zeros([2, f, TRAJ_DIM], &device),
        speech: Tensor::zeros([2, f, SPEECH_DIM], &device),
        partner_motion: Tensor::zeros([2, p, MOTION_DIM], &device),
        partner_speech: Tensor::zeros([2, f, SPEECH_DIM], &device),
        partner_masked: None,
        speech_masked: None,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let denoiser_ms = time_windows(args.windows, || {
        let mut predictor = motion.model.predictor(&conditions, args.gamma)?;
        let x = motion
            .diffusion
            .sample([2, f, MOTION_DIM], &mut rng, &device, |x_t, t| {
                predictor.predict(x_t, t)
            })?;
        let _ = x.into_data();
        Ok(())
    })?;

    // The whole two-person step on silence-like speech.
    let config = LoopConfig::default();
    let fps = config.fps;
    let play = config.play;
    let mut generator = Generator::new(
        motion,
        Some(trajectory),
        TrajectorySource::Model {
            activity: Some(2.0),
            target: [None, None],
        },
        config,
        Start::default(),
        [None, None],
        2.0,
    )?;
    let speech = vec![0.0f32; f * SPEECH_DIM];
    let step_ms = time_windows(args.windows, || {
        generator.step([&speech, &speech], play)?;
        Ok(())
    })?;
    let median_step = quantile(&step_ms, 0.5);
    let median_den = quantile(&denoiser_ms, 0.5);
    let window_flops = match motion_path {
        dyad_model::InferencePath::Full => flops * batch as f64 * args.steps as f64,
        dyad_model::InferencePath::Cached => {
            let c = &step_config;
            let conditions = c.tokens_per_sample() - 1 - c.future_frames;
            c.transformer.cached_window_flops_per_sample(
                conditions,
                c.future_frames,
                MOTION_DIM,
                args.steps,
            ) * batch as f64
        }
    };
    // Burn's pool keeps freed pages reserved: what it holds now is the run's high-water mark.
    let device_memory_mib = device
        .memory_pool_usage()
        .map(|u| u.bytes_reserved as f64 / (1024.0 * 1024.0));
    Ok(serde_json::json!({
        "what": what,
        "path": format!("{:?}", motion_path).to_lowercase(),
        "model": summary,
        "backend": args.backend.describe(&device),
        "device_memory_mib": device_memory_mib,
        // Off Flex the models run Burn's kernels on the device (Kernels::for_device).
        "matmul": if args.backend == Backend::Flex {
            dyad_model::matmul_precision().name()
        } else {
            "burn (device)"
        },
        "threads": rayon::current_num_threads(),
        "diffusion_steps": args.steps,
        "gamma": args.gamma,
        "batch": batch,
        "windows": args.windows,
        "denoiser": {
            "median_ms": median_den,
            "p95_ms": quantile(&denoiser_ms, 0.95),
            "gflop_per_window": window_flops / 1e9,
            "gflop_per_s": window_flops / 1e9 / (median_den / 1e3),
        },
        "two_person_step": {
            "median_ms": median_step,
            "p95_ms": quantile(&step_ms, 0.95),
            "frames_per_s": 2.0 * play as f64 / (median_step / 1e3),
            "real_time_factor": (median_step / 1e3) / (play as f64 / fps),
            "played_frames": play,
        },
    }))
}

pub fn run(args: BenchArgs) -> Result<()> {
    super::args::check_backend(args.backend)?;
    if args.train {
        return crate::cli::bench_train::run(&args);
    }
    let result = match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .context("cannot start the thread pool")?
            .install(|| bench(&args))?,
        None => bench(&args)?,
    };
    if args.json {
        println!("{result}");
        return Ok(());
    }
    let d = &result["denoiser"];
    let s = &result["two_person_step"];
    println!(
        "{} — {}",
        result["what"].as_str().unwrap_or(""),
        result["model"].as_str().unwrap_or("")
    );
    println!(
        "backend {}, inference matmuls {}, {} threads, {} diffusion steps, gamma {} (batch {}), {} windows",
        result["backend"].as_str().unwrap_or(""),
        result["matmul"].as_str().unwrap_or(""),
        result["threads"],
        result["diffusion_steps"],
        result["gamma"],
        result["batch"],
        result["windows"]
    );
    println!(
        "denoiser per window:        median {:.1} ms, p95 {:.1} ms ({:.1} GFLOP, {:.1} GFLOP/s)",
        d["median_ms"].as_f64().unwrap_or(0.0),
        d["p95_ms"].as_f64().unwrap_or(0.0),
        d["gflop_per_window"].as_f64().unwrap_or(0.0),
        d["gflop_per_s"].as_f64().unwrap_or(0.0)
    );
    println!(
        "two-person step per window: median {:.1} ms, p95 {:.1} ms; {:.0} generated frames/s; real-time factor {:.2} (two persons, {} frames played per window)",
        s["median_ms"].as_f64().unwrap_or(0.0),
        s["p95_ms"].as_f64().unwrap_or(0.0),
        s["frames_per_s"].as_f64().unwrap_or(0.0),
        s["real_time_factor"].as_f64().unwrap_or(0.0),
        s["played_frames"]
    );
    if let Some(mib) = result["device_memory_mib"].as_f64() {
        println!("device memory held by Burn's pool at the end: {mib:.0} MiB");
    }
    Ok(())
}
