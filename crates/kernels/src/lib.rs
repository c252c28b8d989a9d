//! # dyad-kernels — CPU kernels of the inference encoder (issue 11)
//!
//! The element-wise and row-wise ops of a transformer layer that Burn Flex runs as scalar
//! code: the exact (erf) GELU, which Flex evaluates with libm's `erff` one element at a time,
//! and the attention softmax, whose `exp` runs the same way inside Flex's fused attention
//! kernel; and, for training, the dropout mask that Burn draws element by element from one
//! sequential RNG ([`dropout_mask`]: a counter-based stream, filled by all threads). Here they
//! are written as plain loops over 16-lane chunks that the compiler vectorises;
//! [`pulp::Arch::dispatch`] runs each compiled for the CPU's best instruction set (AVX-512,
//! AVX2+FMA, or the x86-64 baseline: one binary, chosen at run time). And the inference
//! matmuls on the AMX tile unit where the CPU has one ([`amx_available`]): [`matmul_packed`]
//! multiplies by a weight matrix packed once ([`PackedMatrix`]) in bf16x3, three bf16 tile
//! products that keep about 16 mantissa bits (the tile instructions are inline assembly: with
//! the call into the `gemm` crate of [`matmul`], the crate's `unsafe`). This crate is built at `opt-level = 3` even in the dev
//! profile (the workspace `Cargo.toml`): the loop vectoriser does not run at opt-level 1.
//!
//! One private module per kernel, re-exported at the root: `gelu` ([`erf`], [`gelu`],
//! [`bias_gelu_rows`]; for training [`gelu_backward`], [`gelu_dropout_forward`]), `exp`
//! ([`exp`]), `softmax` ([`softmax_rows`]; for training [`softmax_dropout_rows`],
//! [`softmax_backward_rows`]), `dropout` ([`dropout_mask`], [`DropoutStream`], [`splitmix64`],
//! the workspace's one from `dyad_fs::seed`), `layer_norm` (for training: the post-norm
//! residual with its dropout, [`layer_norm_forward`] and [`layer_norm_backward`]) and `matmul` ([`matmul_packed`], [`PackedMatrix`],
//! [`amx_available`], and [`skip_without_amx`] for the tests of the AMX paths; its `packing`,
//! `tiles` and `tests` submodules); and `gemm` ([`matmul`] of [`Strided`] views and
//! [`column_sums`]: a linear layer's training matmuls on the `gemm` crate, written straight
//! into their output buffers).
//!
//! Data flow: `dyad-model`'s inference encoder takes a tensor's `f32` buffer out of Burn
//! (`into_data`, zero-copy for a freshly computed tensor), runs a kernel in place and wraps
//! the buffer back into a tensor. Large buffers are split over rayon's threads by rows.
//!
//! Accuracy (pinned by the tests against `f64` references): [`erf`] within 5e-7 absolute,
//! [`exp`] within 2e-7 relative; so [`gelu`] (2e-6) and [`softmax_rows`] (1e-6) agree with
//! Burn's ops far inside the 1e-5 relative the encoder tests allow; [`matmul_packed`] is
//! within 5e-6 of an `f64` product's term scale (`sum |x| |w|`; an `f32` gemm: about 1e-7).

mod dropout;
mod exp;
mod gelu;
mod gemm;
mod layer_norm;
mod matmul;
mod softmax;

pub use dropout::{DropoutStream, dropout_mask, splitmix64};
pub use exp::exp;
pub use gelu::{bias_gelu_rows, erf, gelu, gelu_backward, gelu_dropout_forward, gelu_scalar};
pub use gemm::{Strided, column_sums, matmul};
pub use layer_norm::{NormGrads, Residual, layer_norm_backward, layer_norm_forward};
pub use matmul::{
    PackedMatrix, REQUIRE_AMX_VAR, amx_available, matmul_packed, matmul_packed_parts,
    skip_without_amx,
};
pub use softmax::{softmax_backward_rows, softmax_dropout_rows, softmax_rows};

/// Rows per rayon task: below this many elements a buffer is processed on one thread.
const PARALLEL_ELEMENTS: usize = 1 << 15;

/// Lanes of the chunks the kernels are written in (one AVX-512 register of f32).
const LANES: usize = 16;

/// Splits `data` (`rows` rows of `row_len`) into row blocks for rayon when it is large, and
/// runs `f(first_row, block)` on each; small buffers run on the calling thread.
fn for_row_blocks(data: &mut [f32], row_len: usize, f: impl Fn(usize, &mut [f32]) + Sync + Send) {
    use rayon::prelude::*;
    if row_len == 0 || data.is_empty() {
        return;
    }
    let rows = data.len() / row_len;
    let threads = rayon::current_num_threads();
    if data.len() < PARALLEL_ELEMENTS || threads == 1 || rows < 2 {
        f(0, data);
        return;
    }
    // A few blocks per thread, so an unevenly loaded machine still balances.
    let block_rows = rows.div_ceil(threads * 4).max(1);
    data.par_chunks_mut(block_rows * row_len)
        .enumerate()
        .for_each(|(i, block)| f(i * block_rows, block));
}
