//! Streaming equals offline: the same audio pushed in random chunk sizes gives bit-identical
//! feature rows, with and without the built-in tokenizer, and rows appear as soon as their
//! window is complete.

mod common;

use common::signals::{quantise, speech_like, to_f32};
use dyad_data::audio::extractor::{FeatureConfig, FeatureRow, extract};
use dyad_data::audio::kmeans::{KMeansConfig, fit_codebook};
use dyad_data::audio::stft::Framing;
use dyad_data::audio::streaming::StreamingExtractor;
use dyad_data::audio::tokens::TokenSource;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn clip(seconds: f64, seed: u64) -> Vec<f32> {
    to_f32(&quantise(&speech_like(16000, seconds, seed)))
}

fn stream(
    x: &[f32],
    config: &FeatureConfig,
    tokens: TokenSource,
    rng: &mut ChaCha8Rng,
    max_chunk: usize,
) -> Vec<FeatureRow> {
    let mut s = StreamingExtractor::new(16000, config, tokens).unwrap();
    let mut rows = Vec::new();
    let mut at = 0;
    while at < x.len() {
        let n = if rng.random::<f64>() < 0.1 {
            0
        } else {
            rng.random_range(1..=max_chunk)
        };
        let end = (at + n).min(x.len());
        s.push(&x[at..end]).unwrap();
        rows.extend(std::iter::from_fn(|| s.pop()));
        at = end;
    }
    s.finish();
    rows.extend(std::iter::from_fn(|| s.pop()));
    rows
}

#[test]
fn random_chunks_equal_offline_without_tokens() {
    let x = clip(3.0, 5);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for fps in [30, 25, 24] {
        let config = FeatureConfig {
            fps,
            ..FeatureConfig::default()
        };
        let offline = extract(&x, 16000, &config, &TokenSource::None).unwrap();
        assert!(
            offline.iter().filter(|r| r.onset).count() >= 3,
            "the clip has onsets at {fps} fps"
        );
        for max_chunk in [7, 600, 5000] {
            let online = stream(&x, &config, TokenSource::None, &mut rng, max_chunk);
            assert_eq!(online.len(), offline.len());
            for (k, (a, b)) in online.iter().zip(&offline).enumerate() {
                assert_eq!(a, b, "row {k} at {fps} fps, chunks up to {max_chunk}");
            }
        }
    }
}

#[test]
fn random_chunks_equal_offline_with_built_in_and_precomputed_tokens() {
    let x = clip(2.5, 8);
    let book = fit_codebook(
        &[clip(2.0, 21)],
        16000,
        &KMeansConfig {
            k: 12,
            ..KMeansConfig::default()
        },
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let config = FeatureConfig::default();
    let source = TokenSource::Codebook(Box::new(book));
    let offline = extract(&x, 16000, &config, &source).unwrap();
    let distinct: std::collections::BTreeSet<u32> =
        offline.iter().map(|r| r.token.unwrap()).collect();
    assert!(distinct.len() >= 4, "tokens vary over speech: {distinct:?}");
    for max_chunk in [13, 1000] {
        assert_eq!(
            stream(&x, &config, source.clone(), &mut rng, max_chunk),
            offline
        );
    }
    let pre = TokenSource::Precomputed((0..126).map(|i| i * 3).collect());
    assert_eq!(
        stream(&x, &config, pre.clone(), &mut rng, 300),
        extract(&x, 16000, &config, &pre).unwrap()
    );
}

#[test]
fn a_row_appears_exactly_when_its_look_ahead_is_complete() {
    // Row n needs STFT frame n + D, D = peak look-ahead (2) + Gaussian radius (8), and that
    // frame needs samples up to its centre + n_fft / 2.
    let x = clip(2.0, 9);
    let config = FeatureConfig::default();
    let framing = Framing::new(16000, 30).unwrap();
    for n in [0usize, 5, 17] {
        let needed = framing.centre(n + 10) + 1024;
        let mut s = StreamingExtractor::new(16000, &config, TokenSource::None).unwrap();
        s.push(&x[..needed - 1]).unwrap();
        assert_eq!(s.rows_done(), n, "row {n} must wait for sample {needed}");
        s.push(&x[needed - 1..needed]).unwrap();
        assert_eq!(s.rows_done(), n + 1, "row {n} is ready at sample {needed}");
    }
}
