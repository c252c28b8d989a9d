//! `dyad bench --train [--size paper|camdm|tiny | --config <toml>] [--batch 64] [--threads N]
//! [--loss dyad|anchor] [--runs 5] [--warmup 2] [--backend flex|wgpu|cuda] [--json]`: windows per second of whole training
//! steps of the motion denoiser (forward with dropout, loss, backward, global-norm clipping,
//! AdamW, EMA: `dyad_train::step_bench`) on synthetic windows, the counterpart of
//! `shared/bench/torch_train_step.py`. `--loss dyad` trains dyad's objective (L_samp and the
//! FK terms), `--loss anchor` the anchor's (MSE on x0 + 0.5 x frame-difference MSE), so a side
//! by side run (`tools/bench_vs_torch.sh --train`) compares like for like. Also reported: the
//! process's peak resident memory (`VmHWM`), GFLOP/s counting 3x the forward FLOPs (as the
//! anchor does), the process's CPU time per timed step (user + system, all threads: the
//! measure that holds on a busy machine) and the share of the machine's CPU other processes used while the steps ran
//! (nice-0 and niced work separately, as the anchor reports them; above 0.05 together the
//! timing is contaminated). On a GPU backend the step runs there (each step's loss is read
//! back, so the time is the whole step's; `train.precision` of `--config` applies, checked on
//! the device) and the device memory Burn's pool holds at the end is reported too.

use std::time::Instant;

use anyhow::{Context, Result};
use dyad_model::{Backend, TransformerConfig};
use dyad_train::step_bench::{BenchLoss, TrainStepBench};
use dyad_train::{ExperimentConfig, config, precision};

use crate::cli::bench::{BenchArgs, LossChoice, Size, transformer};

/// The experiment config a training benchmark runs: `--config` with its overrides, or the
/// defaults with the size's encoder (dropout 0.2 as the anchor's, 0.1 for tiny as
/// `experiments/tiny.toml`) and the built-in tokenizer's 256 semantic tokens.
fn experiment(args: &BenchArgs) -> Result<ExperimentConfig> {
    if let Some(path) = &args.config {
        let (cfg, _) = config::load(path, &[])?;
        return Ok(cfg);
    }
    let mut cfg = ExperimentConfig::default();
    let dropout = if args.size == Size::Tiny { 0.1 } else { 0.2 };
    cfg.model.transformer = TransformerConfig {
        dropout,
        ..transformer(args.size).0
    };
    cfg.model.token_vocab = 256;
    cfg.validate()?;
    Ok(cfg)
}

/// Busy CPU seconds of the whole machine (user + system + irq + softirq), its niced user
/// seconds, and this process's CPU seconds.
fn cpu_seconds() -> Option<(f64, f64, f64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let v: Vec<f64> = stat
        .lines()
        .next()?
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    // USER_HZ is 100 on every Linux this runs on.
    let busy = (v.first()? + v.get(2)? + v.get(5)? + v.get(6)?) / 100.0;
    let niced = v.get(1)? / 100.0;
    let own = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = own.rsplit(')').next()?.split_whitespace().collect();
    let own = (fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / 100.0;
    // This process's own time is in the niced column when it runs niced.
    let (busy, niced) = match fields.get(16)?.parse::<i32>().ok()? {
        n if n > 0 => (busy + own, niced - own),
        _ => (busy, niced),
    };
    Some((busy, niced, own))
}

/// This process's peak resident memory in MiB (`VmHWM`), where Linux reports it.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn bench(args: &BenchArgs) -> Result<serde_json::Value> {
    let cfg = experiment(args)?;
    let kind = match args.loss {
        LossChoice::Dyad => BenchLoss::Dyad,
        LossChoice::Anchor => BenchLoss::Anchor,
    };
    let device = precision::training_devices(args.backend, &cfg.train)?.remove(0);
    let batch = args.batch as usize;
    let mut bench = TrainStepBench::new(&cfg, batch, kind, &device)?;
    let summary = bench.model().summary();
    let flops = bench.model().config.flops_per_sample() * batch as f64;
    let mut losses = Vec::new();
    for _ in 0..args.warmup {
        losses.push(bench.step()?.total);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let (start, cpu0) = (Instant::now(), cpu_seconds());
    let mut ms = Vec::with_capacity(args.runs as usize);
    for _ in 0..args.runs {
        let t0 = Instant::now();
        losses.push(bench.step()?.total);
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let wall = start.elapsed().as_secs_f64();
    // As the anchor splits it: other processes' nice-0 work, and all niced work.
    let (other, niced, own_ms) = match (cpu0, cpu_seconds()) {
        (Some((b0, n0, o0)), Some((b1, n1, o1))) => (
            ((b1 - b0) - (o1 - o0)).max(0.0) / (wall * cores),
            (n1 - n0) / (wall * cores),
            (o1 - o0) * 1e3 / f64::from(args.runs.max(1)),
        ),
        _ => (f64::NAN, f64::NAN, f64::NAN),
    };
    let (med, min) = (
        median(ms.clone()),
        ms.iter().copied().fold(f64::INFINITY, f64::min),
    );
    let what = match &args.config {
        Some(path) => format!("config {}", path.display()),
        None => format!("random weights, size {:?}", args.size).to_lowercase(),
    };
    Ok(serde_json::json!({
        "what": what,
        "model": summary,
        "loss": format!("{:?}", args.loss).to_lowercase(),
        "backend": format!("{}, autodiff", args.backend.describe(&device)),
        // Training runs Flex's f32 gemm (the inference matmul switch does not reach autodiff),
        // or Burn's kernels on a GPU, in train.precision.
        "matmul": cfg.train.precision.as_str(),
        // Burn's pool keeps freed pages reserved: what it holds now is the high-water mark.
        "device_memory_mib": match args.backend {
            Backend::Flex => None,
            _ => device
                .memory_pool_usage()
                .map(|u| u.bytes_reserved as f64 / (1024.0 * 1024.0)),
        },
        "threads": rayon::current_num_threads(),
        "batch": args.batch,
        "runs": args.runs,
        "warmup": args.warmup,
        "step_ms_median": med,
        "step_ms_min": min,
        "windows_per_s": batch as f64 / (med / 1e3),
        "gflops_per_s_3x_forward": 3.0 * flops / (med / 1e3) / 1e9,
        "cpu_ms_per_step": own_ms,
        "peak_rss_mib": peak_rss_mib(),
        "other_cpu_frac": (other * 1000.0).round() / 1000.0,
        "niced_cpu_frac": (niced * 1000.0).round() / 1000.0,
        "losses": losses,
    }))
}

/// Runs the training benchmark on `args.threads` threads (all cores by default) and prints it.
pub fn run(args: &BenchArgs) -> Result<()> {
    let result = match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .context("cannot start the thread pool")?
            .install(|| bench(args))?,
        None => bench(args)?,
    };
    if args.json {
        println!("{result}");
        return Ok(());
    }
    let f = |k: &str| result[k].as_f64().unwrap_or(f64::NAN);
    println!(
        "{} — {}",
        result["what"].as_str().unwrap_or(""),
        result["model"].as_str().unwrap_or("")
    );
    println!(
        "training steps: {} loss, backend {}, matmuls {}, {} threads, batch {}, {} timed steps after {} warm-up",
        result["loss"].as_str().unwrap_or(""),
        result["backend"].as_str().unwrap_or(""),
        result["matmul"].as_str().unwrap_or(""),
        result["threads"],
        result["batch"],
        result["runs"],
        result["warmup"]
    );
    println!(
        "step: median {:.0} ms, min {:.0} ms, CPU {:.0} ms per step (all threads); {:.2} windows/s; {:.1} GFLOP/s (3x forward); peak RSS {:.0} MiB; other processes {:.0} % of the CPU ({:.0} % niced)",
        f("step_ms_median"),
        f("step_ms_min"),
        f("cpu_ms_per_step"),
        f("windows_per_s"),
        f("gflops_per_s_3x_forward"),
        f("peak_rss_mib"),
        100.0 * f("other_cpu_frac"),
        100.0 * f("niced_cpu_frac")
    );
    if let Some(mib) = result["device_memory_mib"].as_f64() {
        println!("device memory held by Burn's pool at the end: {mib:.0} MiB");
    }
    Ok(())
}
