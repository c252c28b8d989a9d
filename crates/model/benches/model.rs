//! Model benchmark (issue 5): one denoiser forward and one full two-person window at the
//! paper size (d_model 512) and at d_model 256, plus a large square matmul as the backend's
//! practical ceiling, on every CPU backend compiled in.
//!
//! - forward: one `MotionDenoiser::forward` of batch 4 (persons A and B x conditional and
//!   unconditional), 201 tokens per sample.
//! - window: `Diffusion::sample` over 8 steps for A and B with guidance (gamma 2), i.e. 8
//!   forwards of the doubled batch 4.
//! - matmul: `[2048, 2048] x [2048, 2048]`.
//!
//! Criterion's throughput is set to the FLOPs of each iteration, so its "elem/s" column reads
//! as FLOP/s. Backends: Flex always (its gemm has AVX-512 kernels only when built with
//! `--features x86-v4`; the benchmark names say which), NdArray with `--features ndarray`.
//! Run: `cargo bench -p dyad-model [--features x86-v4,ndarray]` (bench profile: everything
//! optimised, no overflow checks). `--profile dev` reuses the test build but is slower: the
//! dev profile keeps overflow checks and debug assertions on in dependencies, which costs the
//! gemm kernels about 40% (measured on gemm 0.19 alone: 50 vs 83 GFLOP/s at 2048^2).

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
    let flex = if cfg!(feature = "x86-v4") {
        "flex-x86v4"
    } else {
        "flex"
    };
    #[allow(unused_mut)]
    let mut list = vec![(flex.to_string(), Device::flex())];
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
    group.throughput(Throughput::Elements((4.0 * 8.0 * flops) as u64));
    group.bench_function("window_8steps_cfg", |b| {
        b.iter(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            let x = diffusion
                .sample([2, 45, 395], &mut rng, device, |x_t, t| {
                    model.forward_guided(x_t, t, &pair, GAMMA)
                })
                .unwrap();
            sync(x)
        })
    });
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
