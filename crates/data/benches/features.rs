//! Feature extraction speed in seconds of audio per second on one core (criterion reports
//! "elem/s"; one element is one second of audio). Run: `cargo bench --workspace --profile dev --bench features`.
//!
//! - `extract/no_tokens`: the offline pipeline on 10 s at 16 kHz, 30 fps (mel, onsets, rhythm);
//! - `extract/codebook_k256`: the same plus MFCC + built-in tokenizer with K = 256;
//! - `streaming/chunks_533`: the streaming extractor fed 533-sample chunks (one motion frame
//!   of 16 kHz audio per push, as the runtime does), K = 256 tokens;
//! - `resample/48k_to_16k`: rubato FFT resampling of 10 s of 48 kHz audio.

#[path = "../tests/common/signals.rs"]
mod signals;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dyad_data::audio::extractor::{FeatureConfig, extract};
use dyad_data::audio::kmeans::{KMeansConfig, fit_codebook};
use dyad_data::audio::resample::resample;
use dyad_data::audio::streaming::StreamingExtractor;
use dyad_data::audio::tokens::TokenSource;

const SECONDS: u64 = 10;

fn clip(rate: u32) -> Vec<f32> {
    signals::to_f32(&signals::quantise(&signals::speech_like(
        rate,
        SECONDS as f64,
        4242,
    )))
}

fn bench(c: &mut Criterion) {
    let x = clip(16000);
    let config = FeatureConfig::default();
    let book = fit_codebook(
        std::slice::from_ref(&x),
        16000,
        &KMeansConfig {
            max_iter: 10,
            ..KMeansConfig::default()
        },
    )
    .expect("10 s of audio gives 501 frames, enough for K = 256");
    let with_tokens = TokenSource::Codebook(Box::new(book));

    let mut g = c.benchmark_group("extract");
    g.throughput(Throughput::Elements(SECONDS)).sample_size(20);
    g.bench_function("no_tokens", |b| {
        b.iter(|| extract(&x, 16000, &config, &TokenSource::None).unwrap())
    });
    g.bench_function("codebook_k256", |b| {
        b.iter(|| extract(&x, 16000, &config, &with_tokens).unwrap())
    });
    g.finish();

    let mut g = c.benchmark_group("streaming");
    g.throughput(Throughput::Elements(SECONDS)).sample_size(20);
    g.bench_function("chunks_533", |b| {
        b.iter(|| {
            let mut s = StreamingExtractor::new(16000, &config, with_tokens.clone()).unwrap();
            let mut rows = 0;
            for chunk in x.chunks(533) {
                s.push(chunk).unwrap();
                while s.pop().is_some() {
                    rows += 1;
                }
            }
            s.finish();
            rows + std::iter::from_fn(|| s.pop()).count()
        })
    });
    g.finish();

    let x48 = clip(48000);
    let mut g = c.benchmark_group("resample");
    g.throughput(Throughput::Elements(SECONDS)).sample_size(20);
    g.bench_function("48k_to_16k", |b| {
        b.iter(|| resample(&x48, 48000, 16000).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
