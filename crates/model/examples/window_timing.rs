//! Times one two-person window (persons A and B, guidance, 8 steps) on the full and on the
//! cached path and prints ONE JSON line, the counterpart of `../shared/bench/torch_denoiser.py`
//! for `tools/bench_vs_torch.sh` (criterion's report is for people; this is for the table).
//!
//! `window_timing [paper|camdm] [runs] [cached|full|kernels|parts]` — `paper` is d_model 512 / ff 1024, `camdm` d_model 256 /
//! ff 1024 (the anchor's two sizes). Threads: set `RAYON_NUM_THREADS`. Every timed block also
//! reports `other_cpu_frac`, the share of the machine's CPU that other processes used while it
//! ran (from `/proc/stat` minus this process), as the anchor does: above 0.05 the numbers are
//! contaminated; `cpu_ms` is this process's CPU time per run (with one thread the work itself,
//! the fairer A/B measure on a busy machine). `encoder_b4_burn` / `encoder_b4_inference` time the encoder alone on one
//! batch-4 sequence: Burn's `TransformerEncoder` against dyad's inference encoder. The
//! allocator is tuned as a runtime should ([`dyad_model::allocator::keep_freed_memory`]);
//! `DYAD_SYSTEM_MALLOC=1` keeps glibc's defaults. Mode `kernels` is the before/after of
//! dyad's inference kernels in one process: the batch-4 encoder and one cached step, each on
//! `Kernels::Burn` (Burn's fused attention and GELU) and `Kernels::Dyad`, alternating run by run,
//! with the CPU time of every thread of the process per call (`/proc/self/task/*/schedstat`,
//! nanoseconds): on a loaded machine compare `cpu_ms`, with `RAYON_NUM_THREADS=1` the work itself.
//! Mode `parts` splits the cached window the same way: building the predictor (tokenizing the
//! conditions and the condition cache), one guided `predict` (a step of both persons, both
//! passes) and the whole window (the rest is the sampler's own arithmetic and noise). Build: `cargo build --workspace --examples`, run
//! `target/debug/examples/window_timing`.

use std::time::Instant;

use burn::tensor::{Device, Tensor};
use dyad_model::encoder::Kernels;
use dyad_model::{
    DiffusionConfig, MotionConditions, MotionDenoiserConfig, TransformerConfig, noise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// The anchor's guidance strength.
const GAMMA: f32 = 2.5;

/// Busy CPU seconds of the whole machine (user + system + irq + softirq) and of this process.
fn cpu_seconds() -> Option<(f64, f64)> {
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
    let own = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = own.rsplit(')').next()?.split_whitespace().collect();
    let own = (fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?) / 100.0;
    Some((busy, own))
}

/// Runs `f` `warmup + runs` times; median/min in ms, GFLOP/s of `flops`, foreign CPU share.
fn time(runs: usize, warmup: usize, flops: f64, mut f: impl FnMut()) -> Value {
    for _ in 0..warmup {
        f();
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let (start, cpu0) = (Instant::now(), cpu_seconds());
    let mut ms: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let wall = start.elapsed().as_secs_f64();
    ms.sort_by(f64::total_cmp);
    let median = ms[ms.len() / 2];
    let (other, own) = match (cpu0, cpu_seconds()) {
        (Some((b0, o0)), Some((b1, o1))) => (
            ((b1 - b0) - (o1 - o0)).max(0.0) / (wall * cores),
            (o1 - o0) / runs as f64 * 1e3,
        ),
        _ => (f64::NAN, f64::NAN),
    };
    json!({
        "median_ms": median,
        "min_ms": ms[0],
        "runs": runs,
        "gflops": flops / (median * 1e-3) / 1e9,
        "other_cpu_frac": (other * 1000.0).round() / 1000.0,
        "cpu_ms": own,
    })
}

/// CPU time of all threads of this process so far, in seconds (nanosecond resolution).
fn thread_cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}

/// Runs each of `variants` once per round, `runs` rounds after one warm-up round; per variant
/// the median wall and CPU milliseconds per call.
fn alternate(runs: usize, variants: &mut [(&str, &mut dyn FnMut())]) -> Value {
    let mut wall = vec![Vec::new(); variants.len()];
    let mut cpu = vec![Vec::new(); variants.len()];
    for round in 0..=runs {
        for (i, (_, f)) in variants.iter_mut().enumerate() {
            let (t, c) = (Instant::now(), thread_cpu_seconds());
            f();
            if round > 0 {
                wall[i].push(t.elapsed().as_secs_f64() * 1e3);
                cpu[i].push((thread_cpu_seconds() - c) * 1e3);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut out = serde_json::Map::new();
    for (i, (name, _)) in variants.iter().enumerate() {
        out.insert(
            (*name).to_string(),
            json!({ "median_ms": median(&mut wall[i]), "cpu_ms": median(&mut cpu[i]) }),
        );
    }
    Value::Object(out)
}

fn sync(x: Tensor<3>) -> f32 {
    x.narrow(0, 0, 1)
        .narrow(1, 0, 1)
        .narrow(2, 0, 1)
        .into_scalar()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let size = args.next().unwrap_or_else(|| "paper".into());
    let runs: usize = args
        .next()
        .map_or(10, |r| r.parse().expect("runs: a number"));
    // Optional third argument: `cached` or `full` times only that window (for profiling).
    let only = args.next();
    let d_model = match size.as_str() {
        "paper" => 512,
        "camdm" => 256,
        other => panic!("size {other:?}: use paper or camdm"),
    };
    // As a runtime would (DYAD_SYSTEM_MALLOC=1 keeps glibc's defaults, for comparison).
    let tuned = std::env::var_os("DYAD_SYSTEM_MALLOC").is_none()
        && dyad_model::allocator::keep_freed_memory();
    let device = Device::flex();
    device.seed(0);
    let config = MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model,
            ..Default::default()
        },
        ..Default::default()
    };
    let full = config.init(&device).expect("default config is valid");
    let mut cached = full.clone();
    cached.config.cacheable_conditions = true;
    let diffusion = DiffusionConfig::default()
        .init()
        .expect("default config is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (p, f) = (config.past_frames, config.future_frames);
    let pair = MotionConditions {
        past_motion: noise::gaussian(&mut rng, [2, p, 395], &device),
        trajectory: noise::gaussian(&mut rng, [2, f, 8], &device),
        speech: noise::gaussian(&mut rng, [2, f, 29], &device),
        partner_motion: noise::gaussian(&mut rng, [2, p, 395], &device),
        partner_speech: noise::gaussian(&mut rng, [2, f, 29], &device),
        partner_masked: None,
        speech_masked: None,
    };
    let forward_flops = 4.0 * config.flops_per_sample();
    let n_conditions = config.tokens_per_sample() - 1 - f;
    let cached_flops = 4.0
        * config
            .transformer
            .cached_window_flops_per_sample(n_conditions, f, 395, 8);

    let doubled = pair.with_unconditional();
    let x_t = noise::gaussian(&mut rng, [4, f, 395], &device);
    let t = noise::constant_timestep(5, 4, &device);
    let window = |model: &dyad_model::MotionDenoiser| {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut predictor = model.predictor(&pair, GAMMA).unwrap();
        let x = diffusion
            .sample([2, f, 395], &mut rng, &device, |x_t, t| {
                predictor.predict(x_t, t)
            })
            .unwrap();
        sync(x);
    };
    match only.as_deref() {
        Some("cached") => {
            let cached_window = time(runs, 2, cached_flops, || window(&cached));
            println!(
                "{}",
                json!({ "bench": "dyad_window", "size": size, "window_cached": cached_window })
            );
            return;
        }
        Some("full") => {
            let full_window = time(runs, 2, 8.0 * forward_flops, || window(&full));
            println!(
                "{}",
                json!({ "bench": "dyad_window", "size": size, "window": full_window })
            );
            return;
        }
        Some("kernels") => {
            let tokens = full.backbone.tokens(
                x_t.clone(),
                t.clone(),
                full.condition_tokens(&doubled).unwrap(),
                p,
                None,
            );
            let window_tokens = cached.condition_tokens(&doubled).unwrap();
            let cache = cached.backbone.cache_conditions(window_tokens);
            let backbone = &full.backbone;
            let encoder =
                |k: Kernels| sync(backbone.encode_inference_with(tokens.clone(), None, k));
            let step = |k: Kernels| {
                sync(backbone.forward_cached_with(x_t.clone(), t.clone(), &cache, p, k))
            };
            let result = alternate(
                runs,
                &mut [
                    ("encoder_b4_burn_kernels", &mut || {
                        encoder(Kernels::Burn);
                    }),
                    ("encoder_b4_dyad_kernels", &mut || {
                        encoder(Kernels::Dyad);
                    }),
                    ("cached_step_b4_burn_kernels", &mut || {
                        step(Kernels::Burn);
                    }),
                    ("cached_step_b4_dyad_kernels", &mut || {
                        step(Kernels::Dyad);
                    }),
                ],
            );
            let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into());
            println!(
                "{}",
                json!({ "bench": "dyad_kernels", "size": size, "threads": threads, "ab": result })
            );
            return;
        }
        Some("parts") => {
            let x2 = noise::gaussian(&mut rng, [2, f, 395], &device);
            let t2 = noise::constant_timestep(5, 2, &device);
            let mut predictor = cached.predictor(&pair, GAMMA).unwrap();
            let result = alternate(
                runs,
                &mut [
                    ("predictor_setup", &mut || {
                        let p = cached.predictor(&pair, GAMMA).unwrap();
                        std::hint::black_box(p);
                    }),
                    ("predict_step", &mut || {
                        sync(predictor.predict(x2.clone(), t2.clone()).unwrap());
                    }),
                    ("window", &mut || {
                        window(&cached);
                    }),
                ],
            );
            println!(
                "{}",
                json!({ "matmul": dyad_model::matmul_precision().name(), "parts": result })
            );
            return;
        }
        Some(other) => panic!("mode {other:?}: use cached, full, kernels or parts"),
        None => {}
    }
    let forward = time(runs, 2, forward_flops, || {
        sync(full.forward(x_t.clone(), t.clone(), &doubled).unwrap());
    });
    // The encoder alone, Burn's TransformerEncoder against the inference encoder.
    let tokens = full.backbone.tokens(
        x_t.clone(),
        t.clone(),
        full.condition_tokens(&doubled).unwrap(),
        p,
        None,
    );
    let encoder_flops = 4.0
        * config
            .transformer
            .flops_per_sample(config.tokens_per_sample(), 0, 0);
    let encoder_burn = time(runs, 2, encoder_flops, || {
        sync(full.backbone.encode_burn(tokens.clone(), None));
    });
    let encoder_inference = time(runs, 2, encoder_flops, || {
        sync(full.backbone.encode_inference(tokens.clone(), None));
    });
    let full_window = time(runs, 2, 8.0 * forward_flops, || window(&full));
    let cached_window = time(runs, 2, cached_flops, || window(&cached));
    let n = 2048;
    let a: Tensor<2> = noise::gaussian(&mut rng, [n, n], &device);
    let b: Tensor<2> = noise::gaussian(&mut rng, [n, n], &device);
    let matmul = time(runs, 2, 2.0 * (n as f64).powi(3), || {
        let c = a.clone().matmul(b.clone());
        c.narrow(0, 0, 1).narrow(1, 0, 1).into_scalar::<f32>();
    });
    // The same product on the AMX bf16x3 kernel the inference paths use where the CPU has it.
    let precision = dyad_model::matmul_precision();
    let matmul_packed = (precision == dyad_model::MatmulPrecision::Bf16x3).then(|| {
        let values = |x: &Tensor<2>| x.to_data().try_to_vec::<f32>().expect("f32");
        let (a, b) = (values(&a), values(&b));
        let packed = dyad_kernels::PackedMatrix::pack(&b, n, n);
        let mut c = vec![0.0f32; n * n];
        time(runs, 2, 2.0 * (n as f64).powi(3), || {
            dyad_kernels::matmul_packed(&a, &packed, None, false, &mut c);
        })
    });
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into());
    println!(
        "{}",
        json!({
            "bench": "dyad_window",
            "size": size,
            "d_model": d_model,
            "threads": threads,
            "allocator_tuned": tuned,
            "matmul": precision.name(),
            "flops_forward_b4": forward_flops,
            "flops_window": 8.0 * forward_flops,
            "flops_window_cached": cached_flops,
            "forward_b4": forward,
            "encoder_b4_burn": encoder_burn,
            "encoder_b4_inference": encoder_inference,
            "window": full_window,
            "window_cached": cached_window,
            "matmul_2048": matmul,
            "matmul_2048_packed": matmul_packed,
        })
    );
}
