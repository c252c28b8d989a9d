//! A vectorisable `exp` for f32 (Cephes' `expf`): `x = n ln2 + r` with `|r| <= ln2 / 2`, a
//! degree-5 polynomial for `e^r`, and `2^n` built from the exponent bits. Branch-free, so the
//! loops that call it vectorise. Relative error below 2e-7 on `[-87, 88]`; inputs below -87
//! (including `-inf`, a masked score) give exactly 0, above 88 they saturate at `e^88`.

/// `e^x` (see the module docs for range and accuracy).
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in two so that n * C1 is exact for |n| < 2^9 (Cody-Waite).
    const C1: f32 = 0.693_359_4;
    const C2: f32 = -2.121_944_4e-4;
    // Clamp written as selects (vectorises; `f32::clamp` carries NaN handling).
    let xc = if x < -87.0 { -87.0 } else { x };
    let xc = if xc > 88.0 { 88.0 } else { xc };
    // n = round(x log2 e) by the magic-number trick: adding 1.5 * 2^23 rounds to an integer
    // and leaves it in the low mantissa bits (no float-to-int conversion, which Rust
    // saturates and the vectoriser then gives up on).
    const MAGIC: f32 = 12_582_912.0;
    let t = xc * LOG2E + MAGIC;
    let n = t - MAGIC;
    let r = xc - n * C1 - n * C2;
    let mut p = 1.987_569_1e-4_f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5; // Cephes: 5.0000001201e-1, which is 0.5 in f32
    let y = p * r * r + r + 1.0;
    // 2^n for n in [-126, 127]: n + 127 in the float's exponent bits (n is t's low bits).
    let scale = f32::from_bits(t.to_bits().wrapping_sub(MAGIC.to_bits() - 127) << 23);
    if x < -87.0 { 0.0 } else { y * scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_f64_within_2e_7_relative_and_is_zero_far_below() {
        let mut worst = (0.0f64, 0.0f32);
        for i in 0..175_000 {
            let x = -87.0 + i as f32 * 1e-3;
            let want = (x as f64).exp();
            let rel = ((exp(x) as f64 - want) / want).abs();
            if rel > worst.0 {
                worst = (rel, x);
            }
        }
        assert!(worst.0 < 2e-7, "worst relative error {worst:?}");
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(-100.0), 0.0);
        assert_eq!(exp(0.0), 1.0);
    }
}
