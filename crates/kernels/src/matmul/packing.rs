//! The bf16x3 operands: every `f32` split into a high and a low bf16 part, and a weight
//! matrix packed once as `[W_hi; W_lo]` in the tile unit's layout ([`PackedMatrix`]).

use super::{BLOCK, DEPTH};

/// Bytes of the alignment the packed weights start at (a cache line).
const ALIGN: usize = 64;

/// The high bf16 part of `v` (round to nearest even), as bits.
#[inline(always)]
pub(super) fn bf16_bits(v: f32) -> u16 {
    let bits = v.to_bits();
    // Wrapping: no overflow check in the dev profile's loop (it kept the split from
    // vectorising); finite values never wrap, NaN stays NaN and the largest values round to
    // infinity, as round-to-nearest-even does.
    (bits.wrapping_add(0x7fff + ((bits >> 16) & 1)) >> 16) as u16
}

/// The value of bf16 bits.
#[inline(always)]
pub(super) fn bf16_value(b: u16) -> f32 {
    f32::from_bits((b as u32) << 16)
}

/// `(hi, lo)`: `v`'s high bf16 part and the bf16 of the rest.
#[inline(always)]
pub(super) fn split(v: f32) -> (u16, u16) {
    let hi = bf16_bits(v);
    (hi, bf16_bits(v - bf16_value(hi)))
}

/// A `[k, n]` weight matrix packed for [`super::matmul_packed`]: `[W_hi; W_lo]`, the inner
/// dimension padded to a multiple of 32 per part and the columns to a multiple of 32, in
/// panels of 16 columns, each `[k_pad][16][2]` bf16 (pairs of consecutive inner
/// indices side by side, the tile unit's layout for the right-hand tile).
#[derive(Debug)]
pub struct PackedMatrix {
    pub(super) k: usize,
    pub(super) n: usize,
    /// `k` rounded up to [`DEPTH`].
    pub(super) k_pad: usize,
    /// `n` rounded up to [`BLOCK`].
    pub(super) n_pad: usize,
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

    /// The packed panels (from the aligned start).
    pub(super) fn panels(&self) -> &[u16] {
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
