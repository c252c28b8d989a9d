//! One training step of the motion denoiser (forward, loss with FK terms, backward, global-norm
//! clipping, AdamW, EMA) on Flex, at the tiny config's size and at the paper's size, in
//! windows per second, at batch 8 and at the paper's batch 64.
//! `cargo bench --workspace --profile dev --bench train_step` (the test build's profile: no
//! second build of Burn); synthetic windows
//! (random features), so the number is the model's cost, not the data loader's.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dyad_data::dataset::{Normalisation, WindowItem};
use dyad_data::layout::{MOTION_DIM, SPEECH_DIM, TRAJ_DIM};
use dyad_data::skeleton::Skeleton;
use dyad_model::{MotionLoss, TransformerConfig};
use dyad_train::seeding::{Stream, stream_rng};
use dyad_train::{Draws, ExperimentConfig, Trained, motion_objective};
use rand::{RngExt, SeedableRng};

fn items(n: usize, p: usize, f: usize) -> Vec<WindowItem> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut v = |len: usize| {
        (0..len)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect::<Vec<f32>>()
    };
    (0..n)
        .map(|_| WindowItem {
            future: v(f * MOTION_DIM),
            past: v(p * MOTION_DIM),
            continues_from: v(MOTION_DIM),
            partner_past: v(p * MOTION_DIM),
            partner_future: v(f * MOTION_DIM),
            speech: v(f * SPEECH_DIM)
                .into_iter()
                .enumerate()
                .map(|(i, x)| {
                    if i % SPEECH_DIM == SPEECH_DIM - 1 {
                        3.0
                    } else {
                        x
                    }
                })
                .collect(),
            partner_speech: v(f * SPEECH_DIM)
                .into_iter()
                .enumerate()
                .map(|(i, x)| {
                    if i % SPEECH_DIM == SPEECH_DIM - 1 {
                        5.0
                    } else {
                        x
                    }
                })
                .collect(),
            trajectory: v(f * TRAJ_DIM),
            pair_trajectory_past: v(p * 2 * TRAJ_DIM),
            pair_trajectory_future: v(f * 2 * TRAJ_DIM),
            contacts: vec![1.0; f * 2],
            activity: 1.0,
            pair_anchor: v(2 * TRAJ_DIM),
            source: 0,
            has_partner: true,
            clip: 0,
            start: 0,
            normalisation: Normalisation::IDENTITY,
        })
        .collect()
}

fn bench_size(c: &mut Criterion, name: &str, transformer: TransformerConfig, batch: usize) {
    let mut cfg = ExperimentConfig::default();
    cfg.model.transformer = transformer;
    cfg.model.token_vocab = 256;
    let device = burn::tensor::Device::flex().autodiff();
    let devices = vec![device.clone()];
    let mut trained = Trained::new(cfg.motion().init(&device).unwrap(), &cfg.train);
    let loss = MotionLoss::from_skeleton(cfg.loss.clone(), &Skeleton::mixamo()).unwrap();
    let diffusion = cfg.diffusion.init().unwrap();
    let (p, f) = (cfg.data.window.past, cfg.data.window.future);
    let batch_items = items(batch, p, f);
    let mut group = c.benchmark_group("train_step");
    group.sample_size(10);
    group.throughput(Throughput::Elements(batch as u64));
    let mut step = 0u64;
    group.bench_function(format!("{name}/batch{batch}"), |b| {
        b.iter(|| {
            let draws = Draws::draw(
                batch,
                Draws::motion_values(f),
                1,
                8,
                0.15,
                &mut stream_rng(0, Stream::Noise, step),
                &mut stream_rng(0, Stream::Mask, step),
            );
            trained
                .step(
                    step,
                    batch,
                    &devices,
                    1e-4,
                    &cfg.train,
                    "motion",
                    |_| step,
                    |m, r, d| {
                        Ok(motion_objective(
                            m,
                            &diffusion,
                            &loss,
                            &batch_items,
                            &draws,
                            r,
                            d,
                        )?)
                    },
                )
                .unwrap();
            step += 1;
        })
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
