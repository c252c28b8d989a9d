//! Model benchmark (issues 5 and 11): one denoiser forward and one full two-person window at
//! the paper size (d_model 512) and at d_model 256, on the full and on the cached path, plus a
//! large square matmul as the backend's practical ceiling, on every CPU backend compiled in.
//!
//! - forward: one `MotionDenoiser::forward` of batch 4 (persons A and B x conditional and
//!   unconditional), 201 tokens per sample.
//! - window: `Diffusion::sample` over 8 steps for A and B with guidance (gamma 2), i.e. 8
//!   forwards of the doubled batch 4, through `MotionDenoiser::predictor` (the runtime's call).
//!   `window_8steps_cfg` is a model without cacheable conditions (the paper's network, full
//!   sequence every step); `window_8steps_cfg_cached` the same size with
//!   `cacheable_conditions` (conditions once per window, 46 rows per step).
//! - matmul: `[2048, 2048] x [2048, 2048]`.
//!
//! Criterion's throughput is set to the FLOPs of each iteration, so its "elem/s" column reads
//! as FLOP/s (for the cached window: the FLOPs it does, not those of the full window). Flex's
//! AVX-512 gemm kernels are compiled by default (`x86-v4`) and used where the CPU has them;
//! NdArray runs too with `--features dyad-model/ndarray`. Run: `cargo bench --workspace --profile dev --bench model`
//! (bench profile: everything optimised). `--profile dev` reuses the test build: dependencies
//! are optimised there too, only dyad's own crates run at opt-level 1. The machine must be
//! quiet for numbers worth comparing; `tools/bench_vs_torch.sh` runs this next to PyTorch.

use std::hint::black_box;
use std::time::Duration;

use burn::tensor::{Device, Tensor};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dyad_model::{
    DiffusionConfig, MotionConditions, MotionDenoiser, MotionDenoiserConfig, TransformerConfig,
    noise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Guidance strength of the window benchmark (any value != 1 doubles the batch).
const GAMMA: f32 = 2.0;
/// Side of the square matmul.
const MATMUL: usize = 2048;

fn backends() -> Vec<(String, Device)> {
    #[allow(unused_mut)]
    let mut list = vec![("flex".to_string(), Device::flex())];
    #[cfg(feature = "ndarray")]
    #[allow(deprecated)]
    // NdArray is deprecated upstream; SPEC 1 asks for this comparison once.
    list.push(("ndarray".to_string(), Device::ndarray()));
    list
}

fn config(d_model: usize) -> MotionDenoiserConfig {
    MotionDenoiserConfig {
        transformer: TransformerConfig {
            d_model,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn conditions(config: &MotionDenoiserConfig, batch: usize, device: &Device) -> MotionConditions {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (p, f) = (config.past_frames, config.future_frames);
    MotionConditions {
        past_motion: noise::gaussian(&mut rng, [batch, p, 395], device),
        trajectory: noise::gaussian(&mut rng, [batch, f, 8], device),
        speech: noise::gaussian(&mut rng, [batch, f, 29], device),
        partner_motion: noise::gaussian(&mut rng, [batch, p, 395], device),
        partner_speech: noise::gaussian(&mut rng, [batch, f, 29], device),
        partner_masked: None,
        speech_masked: None,
    }
}

fn sync(x: Tensor<3>) -> f32 {
    // Reading one value forces the computation on lazy backends.
    x.narrow(0, 0, 1)
        .narrow(1, 0, 1)
        .narrow(2, 0, 1)
        .into_scalar()
}

fn bench_model(c: &mut Criterion, name: &str, device: &Device, d_model: usize) {
    let config = config(d_model);
    device.seed(0);
    let model: MotionDenoiser = config.init(device).expect("default config is valid");
    let diffusion = DiffusionConfig::default()
        .init()
        .expect("default config is valid");
    let flops = config.flops_per_sample();
    eprintln!(
        "[{name} d_model {d_model}] {}; forward (batch 4) {:.2} GFLOP; window {:.1} GFLOP",
        model.summary(),
        4.0 * flops / 1e9,
        4.0 * 8.0 * flops / 1e9
    );
    let mut group = c.benchmark_group(format!("{name}/d{d_model}"));
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(8));

    let doubled = conditions(&config, 2, device).with_unconditional();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x_t = noise::gaussian(&mut rng, [4, 45, 395], device);
    let t = noise::constant_timestep(3, 4, device);
    group.throughput(Throughput::Elements((4.0 * flops) as u64));
    group.bench_function("forward_batch4", |b| {
        b.iter(|| {
            sync(
                model
                    .forward(x_t.clone(), t.clone(), black_box(&doubled))
                    .unwrap(),
            )
        })
    });

    let pair = conditions(&config, 2, device);
    // The same parameters with the condition mask (it changes no parameter).
    let mut cached_model = model.clone();
    cached_model.config.cacheable_conditions = true;
    let n_conditions = config.tokens_per_sample() - 1 - config.future_frames;
    let cached_flops = config.transformer.cached_window_flops_per_sample(
        n_conditions,
        config.future_frames,
        395,
        diffusion.steps(),
    );
    eprintln!(
        "[{name} d_model {d_model}] cached window {:.1} GFLOP (conditions once, 8 steps of {} rows)",
        4.0 * cached_flops / 1e9,
        1 + config.future_frames
    );
    for (name, model, flops) in [
        ("window_8steps_cfg", &model, 8.0 * flops),
        ("window_8steps_cfg_cached", &cached_model, cached_flops),
    ] {
        group.throughput(Throughput::Elements((4.0 * flops) as u64));
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut rng = ChaCha8Rng::seed_from_u64(2);
                let mut predictor = model.predictor(&pair, GAMMA).unwrap();
                let x = diffusion
                    .sample([2, 45, 395], &mut rng, device, |x_t, t| {
                        predictor.predict(x_t, t)
                    })
                    .unwrap();
                sync(x)
            })
        });
    }
    group.finish();
}

fn bench_matmul(c: &mut Criterion, name: &str, device: &Device) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let a: Tensor<2> = noise::gaussian(&mut rng, [MATMUL, MATMUL], device);
    let b: Tensor<2> = noise::gaussian(&mut rng, [MATMUL, MATMUL], device);
    let mut group = c.benchmark_group(format!("{name}/matmul"));
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(5));
    group.throughput(Throughput::Elements(2 * (MATMUL as u64).pow(3)));
    group.bench_function(format!("{MATMUL}x{MATMUL}"), |bench| {
        bench.iter(|| {
            let c = a.clone().matmul(b.clone());
            c.narrow(0, 0, 1).narrow(1, 0, 1).into_scalar::<f32>()
        })
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    // As a runtime would: freed tensor buffers stay in the heap (dyad_model::allocator).
    let tuned = dyad_model::allocator::keep_freed_memory();
    eprintln!("allocator tuned (freed memory kept): {tuned}");
    eprintln!(
        "threads: RAYON_NUM_THREADS={} (available parallelism {})",
        std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "unset".into()),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for (name, device) in backends() {
        bench_matmul(c, &name, &device);
        for d_model in [512, 256] {
            bench_model(c, &name, &device, d_model);
        }
    }
}

criterion_group!(model, benches);
criterion_main!(model);
