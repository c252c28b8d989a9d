//! The AMX tile unit (x86-64 Linux): enabling it for the process ([`enable`]) and the blocked
//! bf16 product ([`product`]).
//!
//! The AMX half of this crate's `unsafe` (the other: `gemm::matmul`'s call): the tile instructions are inline assembly (Rust
//! has no stable AMX intrinsics), and the permission is a system call. Each block says why it
//! is sound.
#![allow(unsafe_code)]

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
