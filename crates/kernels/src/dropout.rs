//! Inverted-dropout masks from a counter-based random stream, filled in parallel.
//!
//! Burn's `Dropout` draws its Bernoulli mask one element at a time from one sequential RNG
//! on one thread: about 17 % of a paper-size training step (issue 11's profile). Here element
//! `i` of the mask is a pure function of `(seed, i)`: draw `i` is the `(i % 2)`-th 32-bit half
//! of `splitmix64` at counter `i / 2` (Steele, Lea and Flood, "Fast splittable pseudorandom
//! number generators", 2014: the 64-bit finaliser of a Weyl sequence, which passes BigCrush),
//! kept when it is below `keep * 2^32`. So the buffer can be cut anywhere: rayon threads fill
//! blocks in any order and the mask is the same on 1 thread or 16, and a caller that draws
//! one seed per mask from its own seeded RNG stays deterministic.

use crate::for_row_blocks;

/// `splitmix64`'s output at counter `n` of the stream `seed`: the workspace's one SplitMix64
/// (`dyad_fs::seed`, where its reference test vector is checked).
pub use dyad_fs::seed::splitmix64;

/// Elements per block handed to one thread (even: a pair never straddles two blocks).
const BLOCK: usize = 1 << 14;

/// The inverted-dropout factors of one mask: element `i` is `1 / keep` when draw `i` of the
/// stream `seed` keeps it and 0 otherwise (module docs), the values [`dropout_mask`] writes.
/// For kernels that apply a mask while they compute (the training encoder's fused ops): the
/// factors of any stretch of the mask come from [`DropoutStream::fill`] without the mask ever
/// being stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropoutStream {
    seed: u64,
    threshold: u64,
    scale: f32,
}

impl DropoutStream {
    /// The mask of stream `seed` keeping each element with probability `keep`.
    ///
    /// # Panics
    /// If `keep` is not in `(0, 1]`.
    pub fn new(seed: u64, keep: f32) -> DropoutStream {
        assert!(
            keep > 0.0 && keep <= 1.0,
            "dropout keep probability {keep} must be in (0, 1]"
        );
        DropoutStream {
            seed,
            threshold: (f64::from(keep) * 4_294_967_296.0) as u64,
            scale: 1.0 / keep,
        }
    }

    /// Writes the factors of elements `first..first + out.len()` into `out`.
    #[inline(always)]
    pub fn fill(&self, first: usize, out: &mut [f32]) {
        let (seed, threshold, scale) = (self.seed, self.threshold, self.scale);
        let pick = |draw: u64| if draw < threshold { scale } else { 0.0 };
        // An odd start takes the high half of its pair alone.
        let (head, out) = if first % 2 == 1 && !out.is_empty() {
            let (h, rest) = out.split_at_mut(1);
            h[0] = pick(splitmix64(seed, (first / 2) as u64) >> 32);
            (1, rest)
        } else {
            (0, out)
        };
        let first_pair = (first + head) / 2;
        for (j, pair) in out.chunks_mut(2).enumerate() {
            let h = splitmix64(seed, (first_pair + j) as u64);
            pair[0] = pick(h & 0xFFFF_FFFF);
            if let Some(second) = pair.get_mut(1) {
                *second = pick(h >> 32);
            }
        }
    }
}

/// The kernel body, compiled once per instruction set by [`pulp::Arch::dispatch`].
struct Fill<'a> {
    out: &'a mut [f32],
    /// Index of `out[0]` in the whole mask.
    first: usize,
    stream: DropoutStream,
}

impl pulp::WithSimd for Fill<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.stream.fill(self.first, self.out);
    }
}

/// Fills `out` with an inverted-dropout mask: each element is `1 / keep` with probability
/// `keep` and 0 otherwise, element `i` decided by draw `i` of the stream `seed` (module docs).
/// Large buffers are filled by all of rayon's threads.
///
/// # Panics
/// If `keep` is not in `(0, 1]`.
pub fn dropout_mask(seed: u64, keep: f32, out: &mut [f32]) {
    let stream = DropoutStream::new(seed, keep);
    for_row_blocks(out, BLOCK.min(out.len().max(1)), |first_row, block| {
        pulp::Arch::new().dispatch(Fill {
            out: block,
            first: first_row * BLOCK,
            stream,
        })
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(seed: u64, keep: f32, n: usize) -> Vec<f32> {
        let mut out = vec![f32::NAN; n];
        dropout_mask(seed, keep, &mut out);
        out
    }

    #[test]
    fn the_mask_keeps_the_right_share_and_scales_the_kept_values() {
        for keep in [0.8f32, 0.5, 0.1] {
            let m = mask(7, keep, 1 << 20);
            let kept = m.iter().filter(|&&v| v != 0.0).count() as f64 / m.len() as f64;
            // Binomial sd at n = 2^20 is below 5e-4: 0.003 is more than 6 sd.
            assert!((kept - f64::from(keep)).abs() < 3e-3, "keep {keep}: {kept}");
            assert!(
                m.iter().all(|&v| v == 0.0 || v == 1.0 / keep),
                "keep {keep}"
            );
            // Inverted dropout keeps the mean at 1.
            let mean = m.iter().map(|&v| f64::from(v)).sum::<f64>() / m.len() as f64;
            assert!((mean - 1.0).abs() < 0.02, "keep {keep}: mean {mean}");
        }
        assert!(mask(3, 1.0, 1000).iter().all(|&v| v == 1.0));
    }

    #[test]
    fn the_mask_is_a_function_of_seed_and_index_only() {
        let n = 3 * BLOCK + 7;
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let many = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let a = one_thread.install(|| mask(11, 0.8, n));
        let b = many.install(|| mask(11, 0.8, n));
        assert_eq!(a, b);
        // A prefix is the same mask's prefix, and another seed is another mask.
        assert_eq!(mask(11, 0.8, 1001)[..], a[..1001]);
        let c = mask(12, 0.8, n);
        let same = a.iter().zip(&c).filter(|(x, y)| x == y).count() as f64 / n as f64;
        // Two independent masks agree on 0.8^2 + 0.2^2 = 68 % of elements.
        assert!((same - 0.68).abs() < 0.02, "{same}");
    }

    #[test]
    fn the_stream_fills_any_stretch_of_the_mask() {
        let whole = mask(9, 0.7, 1000);
        let stream = DropoutStream::new(9, 0.7);
        for (first, len) in [(0, 1000), (1, 10), (7, 1), (500, 333), (999, 1), (4, 0)] {
            let mut part = vec![f32::NAN; len];
            stream.fill(first, &mut part);
            assert_eq!(part[..], whole[first..first + len], "{first}+{len}");
        }
    }

    #[test]
    fn neighbouring_draws_are_uncorrelated() {
        // The two halves of a hash and consecutive hashes: P(both dropped) = 0.2^2.
        let m = mask(5, 0.8, 1 << 20);
        for lag in [1usize, 2, 3] {
            let both = m
                .iter()
                .zip(&m[lag..])
                .filter(|(a, b)| **a == 0.0 && **b == 0.0)
                .count() as f64
                / (m.len() - lag) as f64;
            assert!((both - 0.04).abs() < 2e-3, "lag {lag}: {both}");
        }
    }

    #[test]
    #[should_panic(expected = "must be in (0, 1]")]
    fn a_keep_probability_of_zero_is_refused() {
        mask(1, 0.0, 4);
    }
}
