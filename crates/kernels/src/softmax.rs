//! Row softmax of attention scores, `softmax(scale * s)` with masked entries at weight 0:
//! Burn's `softmax(scale * QK^T)` with the mask applied as `-inf` before it (what Flex's fused
//! attention kernel does), on [`crate::exp`] and 16-lane partial max/sum, so it vectorises.

use crate::{LANES, exp, for_row_blocks};

/// The kernel body for a block of rows, compiled per instruction set by pulp.
struct Softmax<'a> {
    /// Rows of `row_len` scores, the first being row `first_row` of the whole buffer.
    rows: &'a mut [f32],
    row_len: usize,
    first_row: usize,
    scale: f32,
    /// `[mask_rows, row_len]`, true = masked; row `r` uses mask row `r % mask_rows`.
    mask: Option<&'a [bool]>,
}

impl pulp::WithSimd for Softmax<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.row_len;
        let mask_rows = self.mask.map_or(1, |m| m.len() / n);
        for (i, row) in self.rows.chunks_exact_mut(n).enumerate() {
            let mask = self.mask.map(|m| {
                let r = (self.first_row + i) % mask_rows;
                &m[r * n..(r + 1) * n]
            });
            softmax_row(row, self.scale, mask);
        }
    }
}

/// One row in place.
#[inline(always)]
fn softmax_row(row: &mut [f32], scale: f32, mask: Option<&[bool]>) {
    match mask {
        Some(mask) => {
            for (s, &m) in row.iter_mut().zip(mask) {
                *s = if m { f32::NEG_INFINITY } else { *s * scale };
            }
        }
        None => {
            for s in row.iter_mut() {
                *s *= scale;
            }
        }
    }
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let mut chunks = row.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (l, &s) in lanes.iter_mut().zip(chunk) {
            // A select, not `f32::max` (whose NaN rule keeps the loop scalar).
            *l = if s > *l { s } else { *l };
        }
    }
    let pick = |a: f32, &b: &f32| if b > a { b } else { a };
    let max = chunks
        .remainder()
        .iter()
        .fold(lanes.iter().fold(f32::NEG_INFINITY, pick), pick);
    if max == f32::NEG_INFINITY {
        // Every key masked: no weight anywhere (as Flex's kernel does).
        row.fill(0.0);
        return;
    }
    let mut sums = [0.0f32; LANES];
    let mut chunks = row.chunks_exact_mut(LANES);
    for chunk in &mut chunks {
        for (l, s) in sums.iter_mut().zip(chunk.iter_mut()) {
            *s = exp(*s - max);
            *l += *s;
        }
    }
    let mut sum: f32 = sums.iter().sum();
    let rest = chunks.into_remainder();
    if !rest.is_empty() {
        // The tail as one more (vectorised) chunk, padded with -inf: exp gives exactly 0.
        let mut tail = [f32::NEG_INFINITY; LANES];
        tail[..rest.len()].copy_from_slice(rest);
        for t in tail.iter_mut() {
            *t = exp(*t - max);
        }
        rest.copy_from_slice(&tail[..rest.len()]);
        sum += tail.iter().sum::<f32>();
    }
    let inv = 1.0 / sum;
    for s in row.iter_mut() {
        *s *= inv;
    }
}

/// Softmax in place over every row of `scores` (`[rows, row_len]` row-major) of
/// `scale * score`, entries where `mask` is true getting weight 0.
///
/// `mask` is `[mask_rows, row_len]` and repeats down the rows (row `r` reads mask row
/// `r % mask_rows`): attention scores `[batch, heads, n_q, n_k]` take an `[n_q, n_k]` mask.
///
/// # Panics
/// If `scores` is not whole rows, or the mask is not whole rows of `row_len` dividing the rows.
pub fn softmax_rows(scores: &mut [f32], row_len: usize, scale: f32, mask: Option<&[bool]>) {
    assert!(
        row_len > 0 && scores.len().is_multiple_of(row_len),
        "softmax_rows: {} scores are not rows of {row_len}",
        scores.len()
    );
    if let Some(m) = mask {
        let ok = !m.is_empty()
            && m.len().is_multiple_of(row_len)
            && (scores.len() / row_len).is_multiple_of(m.len() / row_len);
        assert!(
            ok,
            "softmax_rows: mask of {} is not rows of {row_len} dividing {} rows",
            m.len(),
            scores.len() / row_len
        );
    }
    for_row_blocks(scores, row_len, |first_row, rows| {
        pulp::Arch::new().dispatch(Softmax {
            rows,
            row_len,
            first_row,
            scale,
            mask,
        })
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(row: &[f32], scale: f32, mask: Option<&[bool]>) -> Vec<f64> {
        let keep = |j: usize| mask.is_none_or(|m| !m[j]);
        let max = (0..row.len())
            .filter(|&j| keep(j))
            .map(|j| row[j] as f64 * scale as f64)
            .fold(f64::NEG_INFINITY, f64::max);
        let e: Vec<f64> = (0..row.len())
            .map(|j| {
                if keep(j) {
                    (row[j] as f64 * scale as f64 - max).exp()
                } else {
                    0.0
                }
            })
            .collect();
        let sum: f64 = e.iter().sum();
        e.iter().map(|v| v / sum).collect()
    }

    #[test]
    fn softmax_rows_match_f64_with_and_without_a_repeating_mask() {
        // 3 matrices of 37 x 53 (odd sizes: remainders of the 16-lane chunks), big enough for
        // the rayon path; scores up to +-30 before the scale.
        let (nq, nk) = (37, 53);
        let scores: Vec<f32> = (0..3 * nq * nk)
            .map(|i| ((i * 104_729) % 6001) as f32 / 100.0 - 30.0)
            .collect();
        let mask: Vec<bool> = (0..nq * nk).map(|k| (k / nk + k % nk) % 3 == 0).collect();
        for mask in [None, Some(&mask[..])] {
            let mut got = scores.clone();
            softmax_rows(&mut got, nk, 0.125, mask);
            for (r, (row, out)) in scores.chunks(nk).zip(got.chunks(nk)).enumerate() {
                let m = mask.map(|m| &m[(r % nq) * nk..(r % nq + 1) * nk]);
                for (g, w) in out.iter().zip(reference(row, 0.125, m)) {
                    assert!(
                        (*g as f64 - w).abs() <= 1e-6 * w.max(1e-3),
                        "row {r}: {g} vs {w}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_fully_masked_row_weighs_nothing() {
        let mut s = [1.0, 2.0, 3.0];
        softmax_rows(&mut s, 3, 1.0, Some(&[true, true, true]));
        assert_eq!(s, [0.0; 3]);
    }

    #[test]
    #[should_panic(expected = "mask of 4")]
    fn a_mask_of_the_wrong_width_is_refused() {
        softmax_rows(&mut [0.0; 6], 3, 1.0, Some(&[false; 4]));
    }
}
