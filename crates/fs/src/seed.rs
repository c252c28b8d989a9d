//! Seed derivation: the one place that turns a root seed and a few keys into the seed of an
//! independent random stream (the data split, the window items, the dropout masks, the
//! runtime's per-window noise).
//!
//! All of it is SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number
//! generators", OOPSLA 2014): [`finalise`] is its output function (Stafford's Mix13), which
//! spreads any 64-bit key over all bits, [`splitmix64`] its generator at a counter, and
//! [`derive`] the seed of `(seed, stream, index)`. The constants are the ones the workspace
//! used before they met here, so every seeded run draws what it drew before.

/// The Weyl increment of SplitMix64 (the golden ratio in 64-bit fixed point).
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The multiplier of the stream key in [`derive`] (an odd constant of Steele et al.'s).
const STREAM: u64 = 0xD1B5_4A32_D192_ED03;

/// The two multipliers of [`finalise`] (Stafford's Mix13), in the order it applies them.
pub const MIX: [u64; 2] = [0xBF58_476D_1CE4_E5B9, 0x94D0_49BB_1331_11EB];

/// SplitMix64's output mixing: spreads any 64-bit key over all bits.
#[inline(always)]
pub fn finalise(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(MIX[0]);
    z = (z ^ (z >> 27)).wrapping_mul(MIX[1]);
    z ^ (z >> 31)
}

/// SplitMix64's output at counter `n` of the stream `seed` (Vigna's `splitmix64.c` seeded
/// with `seed` gives `n = 0, 1, ...`).
#[inline(always)]
pub fn splitmix64(seed: u64, n: u64) -> u64 {
    finalise(seed.wrapping_add(n.wrapping_add(1).wrapping_mul(GOLDEN)))
}

/// The seed of item `index` of stream `stream` under the root seed `seed`: well spread and
/// independent across streams and items (`derive(key, 0, seed)` keys a name by a seed).
#[inline]
pub fn derive(seed: u64, stream: u64, index: u64) -> u64 {
    finalise(seed ^ stream.wrapping_mul(STREAM) ^ index.wrapping_mul(GOLDEN))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Vigna's splitmix64.c seeded with 1234567 starts with these three outputs.
        assert_eq!(splitmix64(1_234_567, 0), 6_457_827_717_110_365_317);
        assert_eq!(splitmix64(1_234_567, 1), 3_203_168_211_198_807_973);
        assert_eq!(splitmix64(1_234_567, 2), 9_817_491_932_198_370_423);
    }

    #[test]
    fn derive_is_the_runtime_and_split_formula() {
        // The formulas the runtime's window noise and the seeded split used before, by hand.
        let (seed, stream, window) = (42u64, 3u64, 7u64);
        let by_hand = {
            let mut z = seed
                ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03)
                ^ window.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        assert_eq!(derive(seed, stream, window), by_hand);
        assert_eq!(derive(5, 0, 9), finalise(5 ^ 9u64.wrapping_mul(GOLDEN)));
        assert_ne!(
            derive(seed, stream, window),
            derive(seed, stream + 1, window)
        );
        assert_ne!(
            derive(seed, stream, window),
            derive(seed, stream, window + 1)
        );
    }
}
