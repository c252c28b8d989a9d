//! The `f32` matmuls of a linear layer's training step, on the `gemm` crate that Burn Flex
//! itself multiplies with, writing straight into the buffer the result is returned in.
//!
//! Flex's matmul allocates every output zeroed as bytes and then copies it once more to
//! align it (`FlexTensor::empty` -> `Bytes::from_bytes_vec`, which re-aligns any byte
//! vector), and Burn's linear adds the bias in a second op with its own output: measured in
//! the paper-size training step's profile, the copy alone was 6.3 % of the step and the zeroing
//! and page faults of fresh buffers about 8 % (issue 25). [`matmul`] multiplies strided
//! views ([`Strided`]; a transpose is a view, so `dy W^T` and `x^T dy` copy nothing) into a
//! `Vec<f32>` that `gemm` writes without reading: no zeroing, no copy; with a bias the rows
//! are first filled with it and the product is accumulated onto them (one pass for the bias,
//! no second output). [`column_sums`] is the bias gradient, in a fixed order.
//!
//! The products are `gemm`'s, with the parallelism Flex chooses for the same shape, so the
//! values are Flex's (the bias added before the sum instead of after: a rounding difference).

use rayon::prelude::*;

/// Below `m n k` of this a product runs on the calling thread (Flex's threshold).
const PARALLEL_WORK: usize = 192 * 192 * 192;

/// Rows per block of [`column_sums`] (fixed, so the sums do not depend on the threads).
const SUM_ROWS: usize = 256;

/// A `rows x cols` matrix over `data`: element `(r, c)` at `r * row_stride + c * col_stride`.
#[derive(Debug, Clone, Copy)]
pub struct Strided<'a> {
    /// The values the view indexes.
    pub data: &'a [f32],
    /// Rows of the matrix.
    pub rows: usize,
    /// Columns of the matrix.
    pub cols: usize,
    /// Elements from one row to the next.
    pub row_stride: usize,
    /// Elements from one column to the next.
    pub col_stride: usize,
}

impl<'a> Strided<'a> {
    /// A row-major `rows x cols` matrix.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self {
            data,
            rows,
            cols,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// The transpose, as a view of the same values.
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }

    /// Panics unless every element lies inside `data`.
    fn check(&self, what: &str) {
        if self.rows == 0 || self.cols == 0 {
            return;
        }
        let last = (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride;
        assert!(
            last < self.data.len(),
            "gemm: {what} ({} x {}, strides {} / {}) reaches past its {} values",
            self.rows,
            self.cols,
            self.row_stride,
            self.col_stride,
            self.data.len()
        );
    }
}

/// `a b`, plus `bias` (`[b.cols]`) on every row when given, as a new row-major
/// `[a.rows, b.cols]` buffer.
///
/// Panics if the inner dimensions differ, a view reaches past its data or the bias has the
/// wrong length.
pub fn matmul(a: Strided, b: Strided, bias: Option<&[f32]>) -> Vec<f32> {
    assert_eq!(
        a.cols, b.rows,
        "gemm: inner dimensions {} and {}",
        a.cols, b.rows
    );
    a.check("left operand");
    b.check("right operand");
    let (m, n, k) = (a.rows, b.cols, a.cols);
    let mut out: Vec<f32> = match bias {
        Some(bias) => {
            assert_eq!(
                bias.len(),
                n,
                "gemm: bias of {} for {n} columns",
                bias.len()
            );
            let mut out = Vec::with_capacity(m * n);
            for _ in 0..m {
                out.extend_from_slice(bias);
            }
            out
        }
        // Filled with zeros below when there is no product (k = 0), else written by gemm.
        None => Vec::with_capacity(m * n),
    };
    if m == 0 || n == 0 || k == 0 {
        out.resize(m * n, 0.0);
        return out;
    }
    let read_dst = bias.is_some();
    let parallelism = if m.saturating_mul(n).saturating_mul(k) >= PARALLEL_WORK {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    let stride = |s: usize| isize::try_from(s).expect("gemm: stride fits isize");
    // SAFETY: `out` has capacity for the `m x n` row-major result (filled with the bias when
    // `read_dst`, so gemm reads only initialised values); without `read_dst` gemm writes
    // every one of the `m n` elements (k > 0 here) and reads none. Both operands were
    // checked to lie inside their slices for the given shapes and strides, and they are
    // borrowed for the call. After the call all `m n` elements are initialised.
    #[allow(unsafe_code)]
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            stride(n),
            read_dst,
            a.data.as_ptr(),
            stride(a.col_stride),
            stride(a.row_stride),
            b.data.as_ptr(),
            stride(b.col_stride),
            stride(b.row_stride),
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
        out.set_len(m * n);
    }
    out
}

/// The sum of each column of the row-major `[rows, cols]` `data`: the bias gradient of a
/// linear layer. Blocks of rows are summed in parallel and the block sums added in order, so
/// the result does not depend on the thread count.
pub fn column_sums(data: &[f32], cols: usize) -> Vec<f32> {
    if cols == 0 {
        return Vec::new();
    }
    assert_eq!(
        data.len() % cols,
        0,
        "column_sums: {} values in rows of {cols}",
        data.len()
    );
    let block_sums = |block: &[f32]| {
        let mut sums = vec![0.0f32; cols];
        for row in block.chunks_exact(cols) {
            for (s, v) in sums.iter_mut().zip(row) {
                *s += v;
            }
        }
        sums
    };
    let blocks: Vec<Vec<f32>> = data.par_chunks(SUM_ROWS * cols).map(block_sums).collect();
    let mut blocks = blocks.into_iter();
    let mut sums = blocks.next().unwrap_or_else(|| vec![0.0; cols]);
    for block in blocks {
        for (s, v) in sums.iter_mut().zip(&block) {
            *s += v;
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `a b` in `f64` through the views' own indexing.
    fn reference(a: Strided, b: Strided) -> Vec<f64> {
        let at = |v: &Strided, r: usize, c: usize| v.data[r * v.row_stride + c * v.col_stride];
        let mut out = vec![0.0; a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                out[i * b.cols + j] = (0..a.cols)
                    .map(|l| at(&a, i, l) as f64 * at(&b, l, j) as f64)
                    .sum();
            }
        }
        out
    }

    /// Deterministic values in [-1, 1).
    fn values(n: usize, seed: u64) -> Vec<f32> {
        (0..n as u64)
            .map(|i| {
                let v = dyad_fs::seed::splitmix64(seed, i);
                (v >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect()
    }

    fn assert_close(want: &[f64], got: &[f32], what: &str) {
        assert_eq!(want.len(), got.len(), "{what}: lengths");
        for (i, (w, g)) in want.iter().zip(got).enumerate() {
            assert!((w - *g as f64).abs() < 1e-4, "{what}[{i}]: {g} against {w}");
        }
    }

    #[test]
    fn products_of_row_major_and_transposed_views_match_an_f64_reference() {
        // Large enough for the parallel path (m n k > 192^3) and small shapes on one thread.
        for (m, k, n) in [(3, 5, 4), (300, 200, 130), (1, 7, 1)] {
            let x = values(m * k, 1);
            let w = values(k * n, 2);
            let dy = values(m * n, 3);
            let (xv, wv) = (Strided::row_major(&x, m, k), Strided::row_major(&w, k, n));
            let dyv = Strided::row_major(&dy, m, n);
            let bias = values(n, 4);
            let mut want = reference(xv, wv);
            for (i, v) in want.iter_mut().enumerate() {
                *v += bias[i % n] as f64;
            }
            assert_close(&want, &matmul(xv, wv, Some(&bias)), "x w + b");
            assert_close(&reference(xv, wv), &matmul(xv, wv, None), "x w");
            assert_close(
                &reference(dyv, wv.t()),
                &matmul(dyv, wv.t(), None),
                "dy w^T",
            );
            assert_close(
                &reference(xv.t(), dyv),
                &matmul(xv.t(), dyv, None),
                "x^T dy",
            );
        }
    }

    #[test]
    fn an_empty_inner_dimension_gives_the_bias_or_zeros() {
        let a = Strided::row_major(&[], 2, 0);
        let b = Strided::row_major(&[], 0, 3);
        assert_eq!(matmul(a, b, None), vec![0.0; 6]);
        assert_eq!(
            matmul(a, b, Some(&[1.0, 2.0, 3.0])),
            [1.0, 2.0, 3.0, 1.0, 2.0, 3.0]
        );
    }

    #[test]
    #[should_panic(expected = "reaches past")]
    fn a_view_past_its_data_is_refused() {
        let data = [0.0f32; 5];
        let a = Strided::row_major(&data, 2, 3);
        matmul(a, Strided::row_major(&data, 3, 1), None);
    }

    #[test]
    fn column_sums_are_the_sums_of_each_column_whatever_the_blocks() {
        // More rows than one block, and a row count that is not a multiple of it.
        let (rows, cols) = (SUM_ROWS * 2 + 37, 5);
        let data = values(rows * cols, 7);
        let sums = column_sums(&data, cols);
        for (c, s) in sums.iter().enumerate() {
            let want: f64 = (0..rows).map(|r| data[r * cols + c] as f64).sum();
            assert!(
                (want - *s as f64).abs() < 1e-3,
                "column {c}: {s} against {want}"
            );
        }
        assert_eq!(column_sums(&[], 4), vec![0.0; 4]);
    }
}
