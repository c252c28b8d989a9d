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

use crate::gelu::bias_gelu_rows;

/// Rows and columns of one block of four tiles.
const BLOCK: usize = 32;

/// bf16 values of the inner dimension per tile product.
const DEPTH: usize = 32;

/// Multiply-adds per call below which one thread does all row blocks.
const PARALLEL_MACS: usize = 1 << 22;

/// Bytes of the alignment the packed weights start at (a cache line).
const ALIGN: usize = 64;

/// The high bf16 part of `v` (round to nearest even), as bits.
#[inline(always)]
fn bf16_bits(v: f32) -> u16 {
    let bits = v.to_bits();
    // Wrapping: no overflow check in the dev profile's loop (it kept the split from
    // vectorising); finite values never wrap, NaN stays NaN and the largest values round to
    // infinity, as round-to-nearest-even does.
    (bits.wrapping_add(0x7fff + ((bits >> 16) & 1)) >> 16) as u16
}

/// The value of bf16 bits.
#[inline(always)]
fn bf16_value(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// `(hi, lo)`: `v`'s high bf16 part and the bf16 of the rest.
#[inline(always)]
fn split(v: f32) -> (u16, u16) {
    let hi = bf16_bits(v);
    (hi, bf16_bits(v - bf16_value(hi)))
}

/// A `[k, n]` weight matrix packed for [`matmul_packed`]: `[W_hi; W_lo]`, the inner
/// dimension padded to a multiple of 32 per part and the columns to a multiple of 32, in
/// panels of 16 columns, each `[k_pad][16][2]` bf16 (pairs of consecutive inner
/// indices side by side, the tile unit's layout for the right-hand tile).
#[derive(Debug)]
pub struct PackedMatrix {
    k: usize,
    n: usize,
    /// `k` rounded up to [`DEPTH`].
    k_pad: usize,
    /// `n` rounded up to [`BLOCK`].
    n_pad: usize,
    buffer: Vec<u16>,
    start: usize,
}

impl Clone for PackedMatrix {
    fn clone(&self) -> Self {
        // A new allocation has its own alignment: place the panels again.
        let mut copy = Self::zeroed(self.k, self.n);
        copy.panels_mut().copy_from_slice(self.panels());
        copy
    }
}

impl PartialEq for PackedMatrix {
    fn eq(&self, other: &Self) -> bool {
        (self.k, self.n) == (other.k, other.n) && self.panels() == other.panels()
    }
}

impl PackedMatrix {
    /// Packs `w`, `[k, n]` row-major (a Burn `Linear`'s weight is `[d_in, d_out]`). Packing
    /// needs no AMX; multiplying does.
    ///
    /// # Panics
    /// If `w.len() != k * n`.
    pub fn pack(w: &[f32], k: usize, n: usize) -> Self {
        assert_eq!(
            w.len(),
            k * n,
            "PackedMatrix::pack: {} values for [{k}, {n}]",
            w.len()
        );
        let mut packed = Self::zeroed(k, n);
        let (k_pad, depth) = (packed.k_pad, 2 * packed.k_pad);
        let panels = packed.panels_mut();
        for (i, row) in w.chunks_exact(n.max(1)).enumerate().take(k) {
            for (j, &v) in row.iter().enumerate() {
                let (hi, lo) = split(v);
                let (panel, column) = (j / 16, j % 16);
                // Inner index `d` of W' sits at pair row d / 2, slot d % 2.
                for (d, value) in [(i, hi), (k_pad + i, lo)] {
                    let at = panel * depth * 16 + (d / 2) * 32 + column * 2 + d % 2;
                    panels[at] = value;
                }
            }
        }
        packed
    }

    /// All zeros, the panels placed on a cache line of the buffer.
    fn zeroed(k: usize, n: usize) -> Self {
        let (k_pad, n_pad) = (k.next_multiple_of(DEPTH), n.next_multiple_of(BLOCK));
        let len = 2 * k_pad * n_pad;
        let slack = ALIGN / size_of::<u16>();
        let buffer = vec![0u16; len + slack];
        let misalignment = buffer.as_ptr() as usize % ALIGN / size_of::<u16>();
        let start = (slack - misalignment) % slack;
        Self {
            k,
            n,
            k_pad,
            n_pad,
            buffer,
            start,
        }
    }

    fn panels(&self) -> &[u16] {
        &self.buffer[self.start..self.start + 2 * self.k_pad * self.n_pad]
    }

    fn panels_mut(&mut self) -> &mut [u16] {
        let len = 2 * self.k_pad * self.n_pad;
        &mut self.buffer[self.start..self.start + len]
    }

    /// Rows of the matrix (the inner dimension of the product).
    pub fn k(&self) -> usize {
        self.k
    }

    /// Columns of the matrix (of the product).
    pub fn n(&self) -> usize {
        self.n
    }
}

/// Whether this process can run [`matmul_packed`]: an x86-64 Linux CPU with AMX-TILE and
/// AMX-BF16 whose kernel grants the tile data, and a first product that gives the known
/// result. Checked once per process.
pub fn amx_available() -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVAILABLE.get_or_init(tiles::enable)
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

/// The tile unit: enabling it and the blocked product.
///
/// The one place with `unsafe` in this crate: the tile instructions are inline assembly (Rust
/// has no stable AMX intrinsics), and the permission is a system call. Each block says why it
/// is sound.
#[cfg(all(target_arch = "x86_64", target_os = "linux"))]
#[allow(unsafe_code)]
mod tiles {
    use std::arch::asm;
    use std::arch::x86_64::__cpuid_count;
    use std::cell::Cell;

    use super::{BLOCK, DEPTH};

    /// `arch_prctl` request for permission to use an extended state component.
    const ARCH_REQ_XCOMP_PERM: i32 = 0x1023;
    /// The AMX tile data state component.
    const XFEATURE_XTILEDATA: usize = 18;

    thread_local! {
        /// Whether this thread has loaded the tile configuration.
        static CONFIGURED: Cell<bool> = const { Cell::new(false) };
    }

    /// The tile configuration: palette 1, tiles 0-7 all 16 rows of 64 bytes.
    #[repr(C, align(64))]
    struct Config([u8; 64]);

    fn configure() {
        if CONFIGURED.get() {
            return;
        }
        let mut config = Config([0; 64]);
        config.0[0] = 1;
        for tile in 0..8 {
            config.0[16 + 2 * tile] = 64;
            config.0[48 + tile] = 16;
        }
        // SAFETY: the tile unit is enabled for this process (`enable` ran and succeeded
        // before any caller reaches here); the configuration is 64 valid bytes.
        unsafe { asm!("ldtilecfg [{c}]", c = in(reg) config.0.as_ptr(), options(nostack)) };
        CONFIGURED.set(true);
    }

    /// CPUID, the kernel's permission, then one product against its known result.
    pub(super) fn enable() -> bool {
        if std::env::var_os("DYAD_NO_AMX").is_some() {
            return false;
        }
        // CPUID leaf 7 (on CPUs without it the leaf reads as zeros).
        let leaf7 = __cpuid_count(7, 0);
        let (amx_bf16, amx_tile) = (leaf7.edx >> 22 & 1 == 1, leaf7.edx >> 24 & 1 == 1);
        if !(amx_bf16 && amx_tile) {
            return false;
        }
        // SAFETY: a plain system call; it fails (non-zero) where the kernel lacks AMX.
        let granted = unsafe {
            libc::syscall(
                libc::SYS_arch_prctl,
                ARCH_REQ_XCOMP_PERM,
                XFEATURE_XTILEDATA,
            )
        };
        if granted != 0 {
            return false;
        }
        // A 32 x 32 block, inner dimension 32, all parts ones: every sum is three terms of
        // 32 products of one.
        let lhs = vec![0x3f80u16; BLOCK * 2 * DEPTH];
        let rhs = vec![0x3f80u16; 2 * DEPTH * BLOCK];
        let mut out = vec![0.0f32; BLOCK * BLOCK];
        product(&lhs, &rhs, &mut out, BLOCK, DEPTH, BLOCK);
        out.iter().all(|&v| v == 3.0 * DEPTH as f32)
    }

    /// `product = x_hi W_hi + x_lo W_hi + x_hi W_lo`: `lhs` `[m_pad][x_hi | x_lo]` bf16
    /// row-major (`2 k_pad` per row), `rhs` panels of 16 columns `[W_hi; W_lo]` as
    /// `[k_pad][16][2]` pairs, `product` `[m_pad, n_pad]` `f32`; `m_pad` and `n_pad`
    /// multiples of 32, `k_pad` of 32.
    ///
    /// Per 32 of the inner dimension, with the four accumulators `tmm0-3` of a `32 x 32`
    /// block: load `x_lo` (two tiles) and `W_hi` (two), four products; load `x_hi` over
    /// `x_lo`, four products against the `W_hi` still loaded; load `W_lo` over `W_hi`, four
    /// products against the `x_hi` still loaded. Eight tile loads per twelve products (the
    /// tile loads, not the products, bound this unit's speed: measured here, four products
    /// run at about 2.9 TFLOP/s from loaded tiles, and at 0.9 with four loads beside them).
    pub(super) fn product(
        lhs: &[u16],
        rhs: &[u16],
        product: &mut [f32],
        m_pad: usize,
        k_pad: usize,
        n_pad: usize,
    ) {
        assert!(m_pad.is_multiple_of(BLOCK) && n_pad.is_multiple_of(BLOCK));
        assert!(k_pad.is_multiple_of(DEPTH) && k_pad > 0);
        let depth = 2 * k_pad;
        assert!(lhs.len() >= m_pad * depth && rhs.len() >= depth * n_pad);
        assert!(product.len() >= m_pad * n_pad);
        configure();
        let lhs_stride = depth * 2;
        // Rows in chunks whose converted input stays in a core's L2 cache (about 512 KB of
        // it) while every column block passes over them: without the chunks a long call (804
        // rows of the full path on one thread) re-read 1.7 MB of input from L3 per column block
        // and ran 3x slower than two threads on half the rows each.
        let blocks = (CHUNK_BYTES / (BLOCK * lhs_stride)).max(1);
        for first in (0..m_pad / BLOCK).step_by(blocks) {
            let rows = first..(first + blocks).min(m_pad / BLOCK);
            for block_column in 0..n_pad / BLOCK {
                // SAFETY: the asserts above hold the sizes `product_rows` reads and writes
                // within; `rows` and `block_column` stay inside `m_pad` and `n_pad` by these
                // loops.
                unsafe {
                    product_rows(lhs, rhs, product, rows.clone(), block_column, k_pad, n_pad);
                }
            }
        }
    }

    /// Input bytes per row chunk of [`product`] (about a quarter of a core's L2 cache here).
    const CHUNK_BYTES: usize = 512 * 1024;

    /// One column block of [`product`] over the row blocks `rows`.
    ///
    /// # Safety
    /// `lhs`, `rhs` and `product` hold at least what [`product`] asserts for `m_pad`,
    /// `k_pad` and `n_pad`; `rows` lie below `m_pad / 32` and `block_column` below
    /// `n_pad / 32`; the tile unit is enabled and configured on this thread.
    unsafe fn product_rows(
        lhs: &[u16],
        rhs: &[u16],
        product: &mut [f32],
        rows: std::ops::Range<usize>,
        block_column: usize,
        k_pad: usize,
        n_pad: usize,
    ) {
        let depth = 2 * k_pad;
        let lhs_stride = depth * 2;
        let out_stride = n_pad * 4;
        // A panel: 16 columns of W_hi then of W_lo, `depth / 2` pair rows of 64 bytes.
        let panel = depth * 16;
        // From a panel's W_hi rows to its W_lo rows, and from x_hi to x_lo, in bytes.
        let (low_rhs, low_lhs) = (k_pad * 32, k_pad * 2);
        {
            let right = &rhs[2 * block_column * panel..];
            for block_row in rows {
                let left = &lhs[block_row * BLOCK * depth..];
                let out = &mut product[block_row * BLOCK * n_pad + block_column * BLOCK..];
                // SAFETY: the caller's sizes (see # Safety) keep every tile access inside the slices: the
                // left tiles read rows `block_row * 32 ..+ 32` of `lhs` (`depth` values each,
                // 32 per load, both halves), the right tiles panels `2 block_column` and `+ 1`
                // (`depth * 16` values each); the stores write rows `..+ 32`, columns
                // `block_column * 32 ..+ 32` of `product`. The tile configuration is loaded on
                // this thread (`configure`).
                unsafe {
                    asm!(
                        "tilezero tmm0",
                        "tilezero tmm1",
                        "tilezero tmm2",
                        "tilezero tmm3",
                        "2:",
                        // x_lo W_hi
                        "tileloadd tmm4, [{a0} + {a_stride}*1]",
                        "tileloadd tmm5, [{a1} + {a_stride}*1]",
                        "tileloadd tmm6, [{b0} + {b_stride}*1]",
                        "tileloadd tmm7, [{b1} + {b_stride}*1]",
                        "tdpbf16ps tmm0, tmm4, tmm6",
                        "tdpbf16ps tmm1, tmm4, tmm7",
                        "tdpbf16ps tmm2, tmm5, tmm6",
                        "tdpbf16ps tmm3, tmm5, tmm7",
                        // x_hi W_hi
                        "sub {a0}, {low_lhs}",
                        "sub {a1}, {low_lhs}",
                        "tileloadd tmm4, [{a0} + {a_stride}*1]",
                        "tileloadd tmm5, [{a1} + {a_stride}*1]",
                        "tdpbf16ps tmm0, tmm4, tmm6",
                        "tdpbf16ps tmm1, tmm4, tmm7",
                        "tdpbf16ps tmm2, tmm5, tmm6",
                        "tdpbf16ps tmm3, tmm5, tmm7",
                        // x_hi W_lo
                        "add {b0}, {low_rhs}",
                        "add {b1}, {low_rhs}",
                        "tileloadd tmm6, [{b0} + {b_stride}*1]",
                        "tileloadd tmm7, [{b1} + {b_stride}*1]",
                        "tdpbf16ps tmm0, tmm4, tmm6",
                        "tdpbf16ps tmm1, tmm4, tmm7",
                        "tdpbf16ps tmm2, tmm5, tmm6",
                        "tdpbf16ps tmm3, tmm5, tmm7",
                        // Next 32 of the inner dimension: x_lo again, W_hi again.
                        "add {a0}, {low_lhs}",
                        "add {a1}, {low_lhs}",
                        "add {a0}, 64",
                        "add {a1}, 64",
                        "sub {b0}, {low_rhs}",
                        "sub {b1}, {low_rhs}",
                        "add {b0}, 1024",
                        "add {b1}, 1024",
                        "dec {steps}",
                        "jnz 2b",
                        "tilestored [{c0} + {c_stride}*1], tmm0",
                        "add {c0}, 64",
                        "tilestored [{c0} + {c_stride}*1], tmm1",
                        "tilestored [{c1} + {c_stride}*1], tmm2",
                        "add {c1}, 64",
                        "tilestored [{c1} + {c_stride}*1], tmm3",
                        a0 = inout(reg) left.as_ptr().add(k_pad) => _,
                        a1 = inout(reg) left.as_ptr().add(16 * depth + k_pad) => _,
                        b0 = inout(reg) right.as_ptr() => _,
                        b1 = inout(reg) right.as_ptr().add(panel) => _,
                        c0 = inout(reg) out.as_mut_ptr() => _,
                        c1 = inout(reg) out.as_mut_ptr().add(16 * n_pad) => _,
                        steps = inout(reg) k_pad / DEPTH => _,
                        a_stride = in(reg) lhs_stride,
                        b_stride = in(reg) 64usize,
                        c_stride = in(reg) out_stride,
                        low_lhs = in(reg) low_lhs,
                        low_rhs = in(reg) low_rhs,
                        options(nostack),
                    );
                }
            }
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gelu::gelu_scalar;

    /// `x W + b` in f64, the reference.
    fn reference(x: &[f32], w: &[f32], bias: &[f32], k: usize, n: usize) -> Vec<f64> {
        let rows = x.len() / k;
        let mut y = vec![0.0f64; rows * n];
        for i in 0..rows {
            for j in 0..n {
                let mut s = bias[j] as f64;
                for l in 0..k {
                    s += x[i * k + l] as f64 * w[l * n + j] as f64;
                }
                y[i * n + j] = s;
            }
        }
        y
    }

    /// `sum |x_l| |w_lj|` per output: the scale of a dot product's rounding.
    fn scale(x: &[f32], w: &[f32], k: usize, n: usize) -> Vec<f64> {
        let abs = |v: &[f32]| v.iter().map(|v| v.abs()).collect::<Vec<_>>();
        reference(&abs(x), &abs(w), &vec![0.0; n], k, n)
    }

    fn values(count: usize, seed: usize) -> Vec<f32> {
        (0..count)
            .map(|i| (((i + seed) * 7919) % 2003) as f32 / 1001.5 - 1.0)
            .collect()
    }

    #[test]
    fn the_split_keeps_sixteen_bits() {
        for v in values(5000, 9).into_iter().chain([1e-30, 3.0e38, -7.25]) {
            let (hi, lo) = split(v);
            let rest = v as f64 - bf16_value(hi) as f64 - bf16_value(lo) as f64;
            assert!(rest.abs() <= v.abs() as f64 * 2f64.powi(-16), "{v}: {rest}");
        }
        // Round to nearest even: 1 + 2^-8 lies halfway between bf16 1 and 1 + 2^-7.
        assert_eq!(bf16_bits(1.0 + 2f32.powi(-8)), 0x3f80);
        assert_eq!(bf16_bits(1.0 + 3.0 * 2f32.powi(-8)), 0x3f82);
    }

    #[test]
    fn packed_product_matches_f64_on_ragged_shapes() {
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        // Rows, k and n not multiples of the blocks (32 rows, 32 columns, 32 deep), and one
        // large enough for the rayon split.
        for (rows, k, n) in [
            (1, 1, 1),
            (5, 7, 33),
            (13, 64, 31),
            (46, 96, 70),
            (200, 130, 161),
            (92, 512, 1536),
        ] {
            let (x, w, bias) = (values(rows * k, 1), values(k * n, 2), values(n, 3));
            let packed = PackedMatrix::pack(&w, k, n);
            assert_eq!((packed.k(), packed.n()), (k, n));
            let want = reference(&x, &w, &bias, k, n);
            let scale = scale(&x, &w, k, n);
            let mut worst = 0.0f64;
            for gelu in [false, true] {
                let mut got = vec![f32::NAN; rows * n];
                matmul_packed(&x, &packed, Some(&bias), gelu, &mut got);
                for (i, (&g, &y)) in got.iter().zip(&want).enumerate() {
                    let y = if gelu {
                        gelu_scalar(y as f32) as f64
                    } else {
                        y
                    };
                    let error = (g as f64 - y).abs() / scale[i].max(1.0);
                    worst = worst.max(error);
                    assert!(
                        error <= 2e-5,
                        "[{rows}, {k}, {n}] gelu {gelu} at {i}: {g} vs {y}"
                    );
                }
            }
            eprintln!("[{rows}, {k}, {n}]: worst error {worst:.2e} of the terms' scale");
        }
    }

    #[test]
    fn the_dropped_term_is_what_separates_it_from_f32() {
        // With bf16 alone (no low parts) the error would be about 2^-9 of the scale; the
        // three-term product must be far below that, and not exact either (the test can fail
        // both ways: a kernel that dropped a term, or a reference that is not independent).
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        let (rows, k, n) = (64, 256, 64);
        let (x, w) = (values(rows * k, 11), values(k * n, 12));
        let mut got = vec![0.0; rows * n];
        matmul_packed(&x, &PackedMatrix::pack(&w, k, n), None, false, &mut got);
        let want = reference(&x, &w, &vec![0.0; n], k, n);
        let scale = scale(&x, &w, k, n);
        let worst = (0..rows * n)
            .map(|i| (got[i] as f64 - want[i]).abs() / scale[i])
            .fold(0.0, f64::max);
        assert!(worst < 2e-5, "{worst}");
        assert!(worst > 1e-9, "{worst}");
    }

    #[test]
    fn a_long_call_on_one_thread_runs_in_row_chunks_and_matches() {
        // 600 rows of k = 512 on one thread: three chunks of 256 rows in `tiles::product`.
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        let (rows, k, n) = (600, 512, 64);
        let (x, w) = (values(rows * k, 14), values(k * n, 15));
        let packed = PackedMatrix::pack(&w, k, n);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let mut got = vec![f32::NAN; rows * n];
        pool.install(|| matmul_packed(&x, &packed, None, false, &mut got));
        let want = reference(&x, &w, &vec![0.0; n], k, n);
        let scale = scale(&x, &w, k, n);
        for i in 0..rows * n {
            let error = (got[i] as f64 - want[i]).abs() / scale[i];
            assert!(error <= 2e-5, "at {i}: {} vs {}", got[i], want[i]);
        }
        // And the rows split over threads give the same bits.
        let mut split = vec![f32::NAN; rows * n];
        matmul_packed(&x, &packed, None, false, &mut split);
        assert_eq!(got, split);
    }

    #[test]
    fn a_row_gives_the_same_bits_alone_and_among_others() {
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        let (k, n) = (40, 50);
        let (x, w) = (values(30 * k, 4), values(k * n, 5));
        let packed = PackedMatrix::pack(&w, k, n);
        let mut all = vec![0.0; 30 * n];
        matmul_packed(&x, &packed, None, false, &mut all);
        let mut one = vec![0.0; n];
        matmul_packed(&x[17 * k..18 * k], &packed, None, false, &mut one);
        assert_eq!(&all[17 * n..18 * n], &one[..]);
    }

    #[test]
    fn parts_hold_the_columns_of_the_whole_product() {
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        let (rows, k, n) = (29, 48, 3 * 40);
        let (x, w, bias) = (values(rows * k, 6), values(k * n, 7), values(n, 8));
        let packed = PackedMatrix::pack(&w, k, n);
        let mut whole = vec![0.0; rows * n];
        matmul_packed(&x, &packed, Some(&bias), true, &mut whole);
        let mut parts = vec![vec![f32::NAN; rows * 40]; 3];
        let mut views: Vec<&mut [f32]> = parts.iter_mut().map(|p| p.as_mut_slice()).collect();
        matmul_packed_parts(&x, &packed, Some(&bias), true, &mut views);
        for (i, part) in parts.iter().enumerate() {
            for r in 0..rows {
                assert_eq!(
                    &part[r * 40..(r + 1) * 40],
                    &whole[r * n + i * 40..r * n + (i + 1) * 40]
                );
            }
        }
    }

    #[test]
    fn parts_must_split_the_columns_evenly() {
        if !amx_available() {
            eprintln!("skipped: no AMX on this CPU");
            return;
        }
        let packed = PackedMatrix::pack(&[0.0; 2 * 41], 2, 41);
        let (mut a, mut b) = (vec![0.0; 20], vec![0.0; 20]);
        let call = std::panic::catch_unwind(move || {
            matmul_packed_parts(&[0.0; 2], &packed, None, false, &mut [&mut a, &mut b])
        });
        let message = call.expect_err("41 columns do not split in two");
        let message = message.downcast_ref::<String>().expect("a formatted panic");
        assert!(message.contains("evenly"), "{message}");
    }

    #[test]
    fn packing_places_the_parts_where_the_tiles_read_them() {
        // Independent of AMX: the layout itself, read back by its definition.
        let (k, n) = (3, 20);
        let w = values(k * n, 13);
        let packed = PackedMatrix::pack(&w, k, n);
        let (k_pad, depth) = (32, 64);
        assert_eq!((packed.k_pad, packed.n_pad), (k_pad, 32));
        let at = |d: usize, j: usize| {
            packed.panels()[(j / 16) * depth * 16 + (d / 2) * 32 + (j % 16) * 2 + d % 2]
        };
        for i in 0..k {
            for j in 0..n {
                let (hi, lo) = split(w[i * n + j]);
                assert_eq!((at(i, j), at(k_pad + i, j)), (hi, lo));
            }
            // Padding columns are zero.
            assert_eq!(at(i, 25), 0);
        }
        assert_eq!(at(k, 3), 0);
    }
}
