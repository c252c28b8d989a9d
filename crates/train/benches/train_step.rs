//! One training step of the motion denoiser (forward, loss with FK terms, backward, global-norm
//! clipping, AdamW, EMA) on Flex, at the tiny config's size and at the paper's size, in
//! windows per second, at batch 8 and at the paper's batch 64 (`dyad_train::step_bench`, the
//! step `dyad bench --train` times; that command also runs the PyTorch anchor's objective).
//! `cargo bench --workspace --profile dev --bench train_step` (the test build's profile: no
//! second build of Burn); synthetic windows (random features), so the number is the model's
//! cost, not the data loader's.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dyad_model::TransformerConfig;
use dyad_train::ExperimentConfig;
use dyad_train::step_bench::{BenchLoss, TrainStepBench};

fn bench_size(c: &mut Criterion, name: &str, transformer: TransformerConfig, batch: usize) {
    let mut cfg = ExperimentConfig::default();
    cfg.model.transformer = transformer;
    cfg.model.token_vocab = 256;
    let device = burn::tensor::Device::flex().autodiff();
    let mut bench = TrainStepBench::new(&cfg, batch, BenchLoss::Dyad, &device).unwrap();
    let mut group = c.benchmark_group("train_step");
    group.sample_size(10);
    group.throughput(Throughput::Elements(batch as u64));
    group.bench_function(format!("{name}/batch{batch}"), |b| {
        b.iter(|| bench.step().unwrap())
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    // As `dyad train` runs (dyad_model::allocator).
    dyad_model::allocator::keep_freed_memory();
    bench_size(
        c,
        "tiny",
        TransformerConfig {
            d_model: 64,
            n_heads: 2,
            n_layers: 2,
            d_ff: 128,
            dropout: 0.1,
        },
        8,
    );
    bench_size(c, "paper", TransformerConfig::default(), 8);
    // The paper's batch (issue 11: windows/s of a paper-size step at batch 64 on 2 cores).
    bench_size(c, "paper", TransformerConfig::default(), 64);
}

criterion_group!(train, benches);
criterion_main!(train);
