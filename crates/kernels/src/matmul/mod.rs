//! `y = x W + b` (optionally `gelu(x W + b)`) on the CPU's AMX tile unit, in three bf16
//! products that together carry about 16 of `f32`'s 24 mantissa bits ("bf16x3").
//!
//! On an x86 CPU with AMX (Intel Sapphire Rapids and later) one `tdpbf16ps` multiplies a
//! `16 x 32` by a `32 x 16` bf16 tile into `16 x 16` `f32` sums: measured here about 890
//! GFLOP/s on one core with its four tile loads per four products, 2.9 TFLOP/s from loaded
//! tiles, against about 150 GFLOP/s for Flex's AVX-512 `f32` gemm. bf16 alone keeps 8
//! mantissa bits, too few for the model. Here every value is split into a high and a low bf16
//! part, `v = hi(v) + lo(v) + r` with `|r| <= 2^-17 |v|`, and the product is the sum of the
//! three terms that matter, `x_hi W_hi + x_lo W_hi + x_hi W_lo` (only `x_lo W_lo`, about
//! `2^-16` of a term, is dropped; the sums are `f32`). This is the precision JAX calls
//! `Precision.HIGH` (`bf16_3x`). Measured against an `f64` product (the tests): within
//! 1.2e-6 to 4.9e-6 of the terms' scale `sum |x| |w|` (the tests allow 2e-5), against about
//! `1e-7` for an `f32` gemm; the model's outputs move by about `1e-5` of their size
//! (`dyad-model`'s tests bound it).
//!
//! The weights are packed **once** as `[W_hi; W_lo]` (`[2 k, n]`, in the tile unit's
//! pair-interleaved layout, [`PackedMatrix`]: as many bytes as the `f32` matrix) and every
//! call converts its rows to `[x_hi | x_lo]`. A call:
//!
//! - converts `x` (`[rows, k]`) into its two parts, rows padded to a multiple of 32 with zeros
//!   (a thread-local buffer, reused);
//! - for every 32-column block of the weights (outer loop: read from memory once, then from
//!   cache) and every 32-row block of `x`, accumulates four `16 x 16` tiles over the inner
//!   dimension (per 32 of it: eight tile loads and the twelve tile products of the three
//!   terms, see `tiles::product`) and stores them;
//! - adds the bias (and the GELU) while copying the valid rows and columns out.
//!
//! The tile unit is enabled per process ([`amx_available`]: CPUID, the kernel's permission
//! for the tile data, then a product checked against a known result) and configured per
//! thread. Where it is missing (other CPUs, other systems, `qemu-user`), [`amx_available`] is
//! false and callers keep their `f32` matmul; calling [`matmul_packed`] there panics.
//! Large calls outside a single-threaded pool split their row blocks over rayon's threads;
//! a row's result does not depend on which rows share its call.

mod packing;
#[cfg(test)]
mod tests;
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
mod tiles;

/// No tile unit off x86-64 Linux: [`amx_available`] is false and nothing multiplies here.
#[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
mod tiles {
    pub(super) fn enable() -> bool {
        false
    }

    pub(super) fn product(_: &[u16], _: &[u16], _: &mut [f32], _: usize, _: usize, _: usize) {
        unreachable!("matmul_packed checks amx_available first")
    }
}

pub use packing::PackedMatrix;
use packing::split;

use crate::gelu::bias_gelu_rows;

/// Rows and columns of one block of four tiles.
const BLOCK: usize = 32;

/// bf16 values of the inner dimension per tile product.
const DEPTH: usize = 32;

/// Multiply-adds per call below which one thread does all row blocks.
const PARALLEL_MACS: usize = 1 << 22;

/// Whether this process can run [`matmul_packed`]: an x86-64 Linux CPU with AMX-TILE and
/// AMX-BF16 whose kernel grants the tile data, and a first product that gives the known
/// result. Checked once per process.
pub fn amx_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(tiles::enable)
}

/// The variable that turns a test's "skipped: no AMX" into a failure: `.ci/run` sets
/// `DYAD_REQUIRE_AMX=1` where `/proc/cpuinfo` lists `amx_tile`, so that a CI run on an AMX
/// machine cannot pass with the AMX paths (most of the project's `unsafe` code) skipped.
pub const REQUIRE_AMX_VAR: &str = "DYAD_REQUIRE_AMX";

/// For the tests of the AMX paths: `true`, after saying why on stderr (named by the test
/// thread's name, which is the test's), where this process cannot run [`matmul_packed`] (the
/// caller then skips its test); `false` where it can.
///
/// # Panics
/// Where AMX is missing but [`REQUIRE_AMX_VAR`] is set (to anything but `0`): the CPU reports
/// the tile unit, yet this process cannot use it (the kernel refused the tile data, or the
/// first product was wrong), so the test fails instead of skipping.
pub fn skip_without_amx() -> bool {
    if amx_available() {
        return false;
    }
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("this test");
    let required = std::env::var_os(REQUIRE_AMX_VAR).is_some_and(|v| v != "0");
    assert!(
        !required,
        "{test}: {REQUIRE_AMX_VAR} is set (the CPU lists amx_tile) but this process cannot use \
         AMX (no tile data permission from the kernel, or a wrong first product): the AMX \
         paths would go untested"
    );
    eprintln!(
        "{test}: skipped, no usable AMX on this CPU ({REQUIRE_AMX_VAR}=1, which .ci/run sets \
         where /proc/cpuinfo lists amx_tile, makes this a failure)"
    );
    true
}

/// `out = x W + bias`, or `gelu(x W + bias)` with `gelu` (the exact erf GELU of
/// [`crate::gelu`]); `x` `[rows, k]` and `out` `[rows, n]` row-major, `bias` `[n]`.
///
/// # Panics
/// Without AMX ([`amx_available`]); if `x` is not whole rows of `k`, `out` does not have
/// `rows * n` values or `bias` not `n`.
pub fn matmul_packed(
    x: &[f32],
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    gelu: bool,
    out: &mut [f32],
) {
    matmul_packed_parts(x, w, bias, gelu, &mut [out]);
}

/// [`matmul_packed`] with the product's columns split into `parts.len()` outputs of equal
/// width, each `[rows, n / parts]` row-major: a fused query/key/value projection writes the
/// three matrices apart, with no copy afterwards.
///
/// # Panics
/// As [`matmul_packed`], and if the parts do not split `n` evenly.
pub fn matmul_packed_parts(
    x: &[f32],
    w: &PackedMatrix,
    bias: Option<&[f32]>,
    gelu: bool,
    parts: &mut [&mut [f32]],
) {
    assert!(
        amx_available(),
        "matmul_packed needs AMX (check dyad_kernels::amx_available first)"
    );
    let (k, n) = (w.k, w.n);
    assert!(
        k > 0 && x.len().is_multiple_of(k),
        "matmul_packed: {} input values are not rows of {k}",
        x.len()
    );
    let rows = x.len() / k;
    assert!(!parts.is_empty(), "matmul_packed: no output");
    assert!(
        n.is_multiple_of(parts.len()),
        "matmul_packed: {} parts do not split {n} columns evenly",
        parts.len()
    );
    let width = n / parts.len();
    for part in parts.iter() {
        assert_eq!(
            part.len(),
            rows * width,
            "matmul_packed: output size for [{rows}, {width}]"
        );
    }
    if let Some(bias) = bias {
        assert_eq!(bias.len(), n, "matmul_packed: bias size");
    }
    if rows == 0 || n == 0 {
        return;
    }
    let threads = rayon::current_num_threads();
    if threads == 1 || rows * k * n < PARALLEL_MACS || rows <= BLOCK {
        return run(x, w, bias, gelu, parts);
    }
    use rayon::prelude::*;
    // Whole row blocks per task, about two tasks per thread.
    let block = rows.div_ceil(threads * 2).next_multiple_of(BLOCK);
    let mut columns: Vec<_> = parts
        .iter_mut()
        .map(|part| part.chunks_mut(block * width))
        .collect();
    let tasks: Vec<(usize, Vec<&mut [f32]>)> = (0..rows.div_ceil(block))
        .map(|t| {
            let outs = columns
                .iter_mut()
                .map(|c| c.next().expect("a row block"))
                .collect();
            (t, outs)
        })
        .collect();
    tasks.into_par_iter().for_each(|(t, mut outs)| {
        let x = &x[t * block * k..((t + 1) * block).min(rows) * k];
        run(x, w, bias, gelu, &mut outs);
    });
}

thread_local! {
    /// Per thread: `x'` (bf16) and the padded product (`f32`), kept between calls.
    static SCRATCH: std::cell::RefCell<(Vec<u16>, Vec<f32>)> =
        const { std::cell::RefCell::new((Vec::new(), Vec::new())) };
}

/// One thread's call.
fn run(x: &[f32], w: &PackedMatrix, bias: Option<&[f32]>, gelu: bool, parts: &mut [&mut [f32]]) {
    let (k, k_pad, n, n_pad) = (w.k, w.k_pad, w.n, w.n_pad);
    let rows = x.len() / k;
    let m_pad = rows.next_multiple_of(BLOCK);
    let depth = 2 * k_pad;
    SCRATCH.with_borrow_mut(|(lhs, product)| {
        lhs.resize(m_pad * depth, 0);
        pulp::Arch::new().dispatch(Split {
            x,
            lhs: &mut lhs[..rows * depth],
            k,
            k_pad,
        });
        // Padding rows: zero (the buffer holds an earlier call's values).
        lhs[rows * depth..].fill(0);
        product.resize(m_pad * n_pad, 0.0);
        tiles::product(lhs, w.panels(), product, m_pad, k_pad, n_pad);
        let width = n / parts.len();
        for (p, part) in parts.iter_mut().enumerate() {
            let columns = p * width..(p + 1) * width;
            let bias = bias.map(|b| &b[columns.clone()]);
            pulp::Arch::new().dispatch(Store {
                product,
                n_pad,
                columns: columns.clone(),
                bias: bias.filter(|_| !gelu),
                out: part,
            });
            match (bias, gelu) {
                (Some(b), true) => bias_gelu_rows(part, b),
                (None, true) => crate::gelu::gelu(part),
                _ => {}
            }
        }
    });
}

/// `[x_hi | x_lo]` of every row of `x`, the inner padding zero (compiled per instruction set
/// by [`pulp::Arch::dispatch`]: the split vectorises).
struct Split<'a> {
    x: &'a [f32],
    lhs: &'a mut [u16],
    k: usize,
    k_pad: usize,
}

impl pulp::WithSimd for Split<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let (k, k_pad) = (self.k, self.k_pad);
        for (row, dst) in self
            .x
            .chunks_exact(k)
            .zip(self.lhs.chunks_exact_mut(2 * k_pad))
        {
            let (hi, lo) = dst.split_at_mut(k_pad);
            // Fixed blocks of 16 vectorise (iterator chains over both outputs stayed scalar).
            let whole = k / 16 * 16;
            for ((h, l), v) in hi[..whole]
                .chunks_exact_mut(16)
                .zip(lo[..whole].chunks_exact_mut(16))
                .zip(row.chunks_exact(16))
            {
                let (h, l, v): (&mut [u16; 16], &mut [u16; 16], &[f32; 16]) = (
                    h.try_into().expect("16"),
                    l.try_into().expect("16"),
                    v.try_into().expect("16"),
                );
                for i in 0..16 {
                    (h[i], l[i]) = split(v[i]);
                }
            }
            for i in whole..k {
                (hi[i], lo[i]) = split(row[i]);
            }
            hi[k..].fill(0);
            lo[k..].fill(0);
        }
    }
}

/// The valid rows and `columns` of the padded product into `out`, plus `bias` when given
/// (compiled per instruction set by [`pulp::Arch::dispatch`]).
struct Store<'a, 'b> {
    product: &'a [f32],
    n_pad: usize,
    columns: std::ops::Range<usize>,
    bias: Option<&'a [f32]>,
    out: &'a mut &'b mut [f32],
}

impl pulp::WithSimd for Store<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let width = self.columns.len();
        let rows = self.out.chunks_exact_mut(width);
        for (dst, src) in rows.zip(self.product.chunks_exact(self.n_pad)) {
            let src = &src[self.columns.clone()];
            match self.bias {
                Some(b) => {
                    for ((d, s), b) in dst.iter_mut().zip(src).zip(b) {
                        *d = s + b;
                    }
                }
                None => dst.copy_from_slice(src),
            }
        }
    }
}
