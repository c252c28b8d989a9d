//! Fitting the built-in tokenizer: 39-d MFCC frames of a set of clips in, a [`Codebook`] out.
//!
//! Seeded and deterministic (one `ChaCha8Rng` stream, single-threaded, fixed iteration order):
//! 1. standardise every dimension by the mean and standard deviation of the fitting frames;
//! 2. if there are more than `max_frames` frames, keep a seeded uniform subset;
//! 3. k-means++ initialisation (Arthur & Vassilvitskii 2007: each next centre drawn with
//!    probability proportional to the squared distance to the nearest chosen centre);
//! 4. Lloyd iterations until no assignment changes or `max_iter`; a cluster that empties takes
//!    the frame farthest from its current centroid.
//!
//! Fit on the training split only (SPEC 3.2) and ship the codebook with the preprocessed data.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::codebook::Codebook;
use super::error::AudioError;
use super::mfcc::{MFCC_DIM, mfcc_features};

/// Settings of the k-means fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KMeansConfig {
    /// Number of tokens (SPEC 3.2 default 256).
    pub k: usize,
    /// Seed of initialisation and subsampling.
    pub seed: u64,
    /// Lloyd iterations at most.
    pub max_iter: usize,
    /// Frames kept for fitting (about 33 minutes of speech at 50 Hz).
    pub max_frames: usize,
}

impl Default for KMeansConfig {
    fn default() -> Self {
        Self {
            k: 256,
            seed: 0,
            max_iter: 50,
            max_frames: 100_000,
        }
    }
}

/// Fits a codebook on the MFCC features of 16 kHz (or any single-rate) clips.
pub fn fit_codebook(
    clips: &[Vec<f32>],
    sample_rate: u32,
    config: &KMeansConfig,
) -> Result<Codebook, AudioError> {
    let mut frames = Vec::new();
    for clip in clips {
        frames.extend(mfcc_features(clip, sample_rate)?);
    }
    fit(&frames, config)
}

/// Fits a codebook on raw 39-d frames.
pub fn fit(frames: &[[f64; MFCC_DIM]], config: &KMeansConfig) -> Result<Codebook, AudioError> {
    if config.k == 0 {
        return Err(AudioError::InvalidConfig {
            name: "k",
            value: "0".into(),
            reason: "need at least one token".into(),
        });
    }
    if frames.len() < config.k {
        return Err(AudioError::TooFewFrames {
            k: config.k,
            points: frames.len(),
        });
    }
    let n = frames.len() as f64;
    let mean: [f64; MFCC_DIM] =
        std::array::from_fn(|i| frames.iter().map(|f| f[i]).sum::<f64>() / n);
    let std: [f64; MFCC_DIM] = std::array::from_fn(|i| {
        let var = frames.iter().map(|f| (f[i] - mean[i]).powi(2)).sum::<f64>() / n;
        if var.sqrt() > 1e-8 { var.sqrt() } else { 1.0 }
    });
    let mut book = Codebook {
        mean,
        std,
        centroids: Vec::new(),
        seed: config.seed,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);

    let mut order: Vec<usize> = (0..frames.len()).collect();
    if frames.len() > config.max_frames.max(config.k) {
        let keep = config.max_frames.max(config.k);
        for i in 0..keep {
            let j = rng.random_range(i..order.len());
            order.swap(i, j);
        }
        order.truncate(keep);
        order.sort_unstable();
    }
    let points: Vec<[f64; MFCC_DIM]> = order
        .iter()
        .map(|&i| book.standardise(&frames[i]))
        .collect();

    book.centroids = plus_plus_init(&points, config.k, &mut rng);
    let mut assignment = vec![usize::MAX; points.len()];
    for _ in 0..config.max_iter {
        let mut changed = false;
        for (a, p) in assignment.iter_mut().zip(&points) {
            let nearest = book.nearest(p);
            changed |= *a != nearest;
            *a = nearest;
        }
        if !changed {
            break;
        }
        update_centroids(&points, &mut assignment, &mut book);
    }
    Ok(book)
}

fn dist2(a: &[f64; MFCC_DIM], b: &[f64; MFCC_DIM]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn plus_plus_init(
    points: &[[f64; MFCC_DIM]],
    k: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<[f64; MFCC_DIM]> {
    let mut centres = vec![points[rng.random_range(0..points.len())]];
    let mut d2: Vec<f64> = points.iter().map(|p| dist2(p, &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let next = if total > 0.0 {
            let mut target = rng.random::<f64>() * total;
            let mut pick = d2
                .iter()
                .rposition(|&d| d > 0.0)
                .expect("total > 0 means some distance is positive");
            for (i, &d) in d2.iter().enumerate() {
                if target < d {
                    pick = i;
                    break;
                }
                target -= d;
            }
            pick
        } else {
            rng.random_range(0..points.len())
        };
        let c = points[next];
        for (d, p) in d2.iter_mut().zip(points) {
            *d = d.min(dist2(p, &c));
        }
        centres.push(c);
    }
    centres
}

fn update_centroids(points: &[[f64; MFCC_DIM]], assignment: &mut [usize], book: &mut Codebook) {
    let k = book.centroids.len();
    let mut sums = vec![[0.0; MFCC_DIM]; k];
    let mut counts = vec![0usize; k];
    for (p, &a) in points.iter().zip(assignment.iter()) {
        counts[a] += 1;
        for (s, v) in sums[a].iter_mut().zip(p) {
            *s += v;
        }
    }
    for c in 0..k {
        if counts[c] > 0 {
            book.centroids[c] = sums[c].map(|s| s / counts[c] as f64);
        }
    }
    for c in 0..k {
        if counts[c] > 0 {
            continue;
        }
        // An empty cluster takes the point farthest from its centroid (lowest index on ties),
        // from a cluster that keeps at least one other point.
        let far = (0..points.len())
            .filter(|&i| counts[assignment[i]] > 1)
            .map(|i| (dist2(&points[i], &book.centroids[assignment[i]]), i))
            .fold(None, |best: Option<(f64, usize)>, cur| match best {
                Some(b) if b.0 >= cur.0 => Some(b),
                _ => Some(cur),
            });
        if let Some((_, i)) = far {
            counts[assignment[i]] -= 1;
            counts[c] = 1;
            assignment[i] = c;
            book.centroids[c] = points[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs(seed: u64) -> Vec<[f64; MFCC_DIM]> {
        // Three well separated blobs of 40 frames each.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..120)
            .map(|i| {
                let centre = (i % 3) as f64 * 10.0;
                std::array::from_fn(|d| {
                    centre + if d == 0 { 5.0 } else { 0.0 } + rng.random::<f64>() - 0.5
                })
            })
            .collect()
    }

    #[test]
    fn separated_blobs_get_one_token_each() {
        let frames = blobs(1);
        let config = KMeansConfig {
            k: 3,
            ..KMeansConfig::default()
        };
        let book = fit(&frames, &config).unwrap();
        let tokens: Vec<u32> = frames.iter().map(|f| book.assign(f)).collect();
        for blob in 0..3 {
            let first = tokens[blob];
            assert!(
                tokens.iter().skip(blob).step_by(3).all(|&t| t == first),
                "blob {blob} split"
            );
        }
        assert_ne!(tokens[0], tokens[1]);
        assert_ne!(tokens[1], tokens[2]);
        assert_ne!(tokens[0], tokens[2]);
    }

    #[test]
    fn the_same_seed_gives_the_same_codebook_and_a_different_seed_may_not() {
        let frames = blobs(2);
        let config = KMeansConfig {
            k: 8,
            max_frames: 60,
            ..KMeansConfig::default()
        };
        let a = fit(&frames, &config).unwrap();
        assert_eq!(a, fit(&frames, &config).unwrap());
        let b = fit(
            &frames,
            &KMeansConfig {
                seed: 99,
                ..config.clone()
            },
        )
        .unwrap();
        assert_ne!(a.centroids, b.centroids);
        assert_eq!(a.k(), 8);
    }

    #[test]
    fn too_few_frames_is_an_error() {
        let frames = blobs(3);
        let e = fit(&frames[..5], &KMeansConfig::default()).unwrap_err();
        assert!(matches!(e, AudioError::TooFewFrames { k: 256, points: 5 }));
    }
}
