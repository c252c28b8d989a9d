//! The bf16x3 matmul against `f64` references, its row independence, parts and layout.

use super::packing::{bf16_bits, bf16_value};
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

/// Per output of `x W` (no bias): its distance from the `f64` product over the terms' scale.
fn errors(got: &[f32], x: &[f32], w: &[f32], k: usize, n: usize) -> Vec<f64> {
    let want = reference(x, w, &vec![0.0; n], k, n);
    let scale = scale(x, w, k, n);
    (0..got.len())
        .map(|i| (got[i] as f64 - want[i]).abs() / scale[i])
        .collect()
}

/// True (and says so) where the CPU has no AMX: the test is skipped (a failure instead where
/// `DYAD_REQUIRE_AMX` is set; [`skip_without_amx`]).
fn no_amx() -> bool {
    skip_without_amx()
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
    if no_amx() {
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
    if no_amx() {
        return;
    }
    let (rows, k, n) = (64, 256, 64);
    let (x, w) = (values(rows * k, 11), values(k * n, 12));
    let mut got = vec![0.0; rows * n];
    matmul_packed(&x, &PackedMatrix::pack(&w, k, n), None, false, &mut got);
    let worst = errors(&got, &x, &w, k, n).into_iter().fold(0.0, f64::max);
    assert!(worst < 2e-5, "{worst}");
    assert!(worst > 1e-9, "{worst}");
}

#[test]
fn a_long_call_on_one_thread_runs_in_row_chunks_and_matches() {
    // 600 rows of k = 512 on one thread: three chunks of 256 rows in `tiles::product`.
    if no_amx() {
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
    for (i, error) in errors(&got, &x, &w, k, n).into_iter().enumerate() {
        assert!(error <= 2e-5, "at {i}: {} off by {error:.2e}", got[i]);
    }
    // And the rows split over threads give the same bits.
    let mut split = vec![f32::NAN; rows * n];
    matmul_packed(&x, &packed, None, false, &mut split);
    assert_eq!(got, split);
}

#[test]
fn a_row_gives_the_same_bits_alone_and_among_others() {
    if no_amx() {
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
    if no_amx() {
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
    if no_amx() {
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
