//! Row softmax of attention scores, `softmax(scale * s)` with masked entries at weight 0:
//! Burn's `softmax(scale * QK^T)` with the mask applied as `-inf` before it (what Flex's fused
//! attention kernel does), on [`crate::exp`] and 16-lane partial max/sum, so it vectorises.
//!
//! For training, [`softmax_dropout_rows`] also writes the weights after the attention dropout
//! (`w = y * m`, `m` the mask's factors from its stream, never stored) next to the softmax
//! `y` the backward needs, and [`softmax_backward_rows`] gives the scores' gradient
//! `ds = scale * y * (dy - sum_row(dy * y))` with `dy = m * dw`, one pass per row.

use rayon::prelude::*;

use crate::{DropoutStream, LANES, exp, for_row_blocks};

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

/// Rows per block of the training kernels.
const TRAIN_ROWS: usize = 64;

/// Checks the shapes shared by the training kernels.
fn check(what: &str, len: usize, other: usize, row_len: usize) {
    assert!(
        row_len > 0 && len.is_multiple_of(row_len) && len == other,
        "{what}: buffers of {len} and {other} values are not equal rows of {row_len}"
    );
}

/// The training forward's body for a block of rows, compiled per instruction set by pulp.
struct ForwardDropout<'a> {
    rows: &'a mut [f32],
    dropped: &'a mut [f32],
    row_len: usize,
    first_row: usize,
    scale: f32,
    mask: Option<&'a [bool]>,
    dropout: DropoutStream,
}

impl pulp::WithSimd for ForwardDropout<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.row_len;
        let mask_rows = self.mask.map_or(1, |m| m.len() / n);
        let rows = self
            .rows
            .chunks_exact_mut(n)
            .zip(self.dropped.chunks_exact_mut(n));
        for (i, (row, dropped)) in rows.enumerate() {
            let r = self.first_row + i;
            let mask = self
                .mask
                .map(|m| &m[(r % mask_rows) * n..(r % mask_rows + 1) * n]);
            softmax_row(row, self.scale, mask);
            self.dropout.fill(r * n, dropped);
            for (w, &y) in dropped.iter_mut().zip(row.iter()) {
                *w *= y;
            }
        }
    }
}

/// The attention softmax in training: `scores` becomes `y = softmax(scale * scores)` in place
/// (masked as [`softmax_rows`]) and `dropped` gets `y * m`, `m` the factors of `dropout`'s
/// mask at the same element index.
///
/// # Panics
/// As [`softmax_rows`], or if `dropped` is not as long as `scores`.
pub fn softmax_dropout_rows(
    scores: &mut [f32],
    row_len: usize,
    scale: f32,
    mask: Option<&[bool]>,
    dropout: DropoutStream,
    dropped: &mut [f32],
) {
    check("softmax_dropout_rows", scores.len(), dropped.len(), row_len);
    if let Some(m) = mask {
        assert!(
            !m.is_empty()
                && m.len().is_multiple_of(row_len)
                && (scores.len() / row_len).is_multiple_of(m.len() / row_len),
            "softmax_dropout_rows: mask of {} is not rows of {row_len} dividing the rows",
            m.len()
        );
    }
    let block = TRAIN_ROWS * row_len;
    scores
        .par_chunks_mut(block)
        .zip(dropped.par_chunks_mut(block))
        .enumerate()
        .for_each(|(b, (rows, dropped))| {
            pulp::Arch::new().dispatch(ForwardDropout {
                rows,
                dropped,
                row_len,
                first_row: b * TRAIN_ROWS,
                scale,
                mask,
                dropout,
            })
        });
}

/// The training backward's body for a block of rows, compiled per instruction set by pulp.
struct Backward<'a> {
    y: &'a [f32],
    dw: &'a [f32],
    ds: &'a mut [f32],
    row_len: usize,
    first_row: usize,
    scale: f32,
    dropout: Option<DropoutStream>,
}

impl pulp::WithSimd for Backward<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.row_len;
        let rows = self.ds.chunks_exact_mut(n).zip(self.y.chunks_exact(n));
        for (i, ((ds, y), dw)) in rows.zip(self.dw.chunks_exact(n)).enumerate() {
            // dy = m * dw, kept in ds until the row's sum is known.
            match &self.dropout {
                Some(stream) => {
                    stream.fill((self.first_row + i) * n, ds);
                    for (d, &g) in ds.iter_mut().zip(dw) {
                        *d *= g;
                    }
                }
                None => ds.copy_from_slice(dw),
            }
            let mut lanes = [0.0f32; LANES];
            let mut chunks = ds.chunks_exact(LANES).zip(y.chunks_exact(LANES));
            for (d, y) in &mut chunks {
                for ((l, &d), &y) in lanes.iter_mut().zip(d).zip(y) {
                    *l += d * y;
                }
            }
            let tail = (n / LANES) * LANES;
            let dot = lanes.iter().sum::<f32>()
                + ds[tail..]
                    .iter()
                    .zip(&y[tail..])
                    .map(|(&d, &y)| d * y)
                    .sum::<f32>();
            for (d, &y) in ds.iter_mut().zip(y) {
                *d = self.scale * y * (*d - dot);
            }
        }
    }
}

/// The gradient of the scores from the gradient `dw` of the (dropped) weights and the saved
/// softmax `y` (module docs); `dropout` is the forward's mask (`None`: the weights were `y`).
///
/// # Panics
/// If the buffers are not equal whole rows of `row_len`.
pub fn softmax_backward_rows(
    y: &[f32],
    dw: &[f32],
    row_len: usize,
    scale: f32,
    dropout: Option<DropoutStream>,
    ds: &mut [f32],
) {
    check("softmax_backward_rows", y.len(), dw.len(), row_len);
    check("softmax_backward_rows", y.len(), ds.len(), row_len);
    let block = TRAIN_ROWS * row_len;
    ds.par_chunks_mut(block).enumerate().for_each(|(b, ds)| {
        let span = b * block..b * block + ds.len();
        pulp::Arch::new().dispatch(Backward {
            y: &y[span.clone()],
            dw: &dw[span],
            ds,
            row_len,
            first_row: b * TRAIN_ROWS,
            scale,
            dropout,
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
    fn the_training_softmax_drops_the_weights_and_its_backward_is_the_gradient() {
        // 150 rows of 21 (odd: rows start at odd mask indices), mask repeating every 5 rows.
        let (rows, n, scale) = (150, 21, 0.3f32);
        let scores: Vec<f32> = (0..rows * n)
            .map(|i| ((i * 104_729) % 6001) as f32 / 300.0 - 10.0)
            .collect();
        let dw: Vec<f32> = (0..rows * n)
            .map(|i| ((i * 7919) % 2001) as f32 / 1000.0 - 1.0)
            .collect();
        let mask: Vec<bool> = (0..5 * n).map(|k| (k / n + k % n) % 4 == 0).collect();
        let stream = DropoutStream::new(17, 0.8);
        let mut factors = vec![0.0; rows * n];
        crate::dropout_mask(17, 0.8, &mut factors);
        let mut y = scores.clone();
        let mut w = vec![0.0; rows * n];
        softmax_dropout_rows(&mut y, n, scale, Some(&mask), stream, &mut w);
        let mut plain = scores.clone();
        softmax_rows(&mut plain, n, scale, Some(&mask));
        assert_eq!(y, plain, "y is the softmax");
        for i in 0..rows * n {
            assert_eq!(w[i], y[i] * factors[i], "{i}");
        }
        for dropout in [None, Some(stream)] {
            let mut ds = vec![0.0; rows * n];
            softmax_backward_rows(&y, &dw, n, scale, dropout, &mut ds);
            for r in 0..rows {
                let row = r * n..(r + 1) * n;
                let m = |i: usize| {
                    if dropout.is_some() {
                        factors[i] as f64
                    } else {
                        1.0
                    }
                };
                // L = sum_j dw_j m_j softmax(scale s)_j; dL/ds_k by central differences in f64.
                let mrow = &mask[(r % 5) * n..(r % 5 + 1) * n];
                let loss = |s: &[f32]| -> f64 {
                    reference(s, scale, Some(mrow))
                        .iter()
                        .zip(row.clone())
                        .map(|(p, i)| p * dw[i] as f64 * m(i))
                        .sum()
                };
                for k in 0..n {
                    let e = 1e-3;
                    let mut up = scores[row.clone()].to_vec();
                    let mut down = up.clone();
                    up[k] += e;
                    down[k] -= e;
                    let num = (loss(&up) - loss(&down)) / (2.0 * e as f64);
                    let got = ds[r * n + k] as f64;
                    assert!((got - num).abs() < 1e-4, "row {r} col {k}: {got} vs {num}");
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
