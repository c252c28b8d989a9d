//! Sinusoidal embeddings of integer positions: diffusion step indices and frame times.
//!
//! In: positions (a `[n]` Int tensor, or a frame count) and an even width `d`. Out: `[n, d]`
//! with the interleaved layout of "Attention Is All You Need" (Vaswani et al. 2017, sec. 3.5)
//! as MDM's `PositionalEncoding` and `TimestepEmbedder` use it:
//! `pe[pos, 2i] = sin(pos / 10000^(2i/d))`, `pe[pos, 2i+1] = cos(pos / 10000^(2i/d))`.
//! Frequencies are computed in f64 and stored in f32.

use burn::tensor::{Device, Int, Tensor, TensorData};

/// The base of the geometric frequency progression (Vaswani et al. 2017).
const MAX_TIMESCALE: f64 = 10_000.0;

/// The `d / 2` angular frequencies `10000^(-2i/d)`, in f64.
fn frequencies(d: usize) -> Vec<f64> {
    (0..d / 2)
        .map(|i| MAX_TIMESCALE.powf(-2.0 * i as f64 / d as f64))
        .collect()
}

/// The table `[len, d]` for positions `0..len`, computed on the CPU in f64.
///
/// # Shapes
/// - output: `[len, d]`
pub fn sinusoid_table(len: usize, d: usize, device: &Device) -> Tensor<2> {
    let freqs = frequencies(d);
    let mut values = Vec::with_capacity(len * d);
    for pos in 0..len {
        for &w in &freqs {
            let angle = pos as f64 * w;
            values.push(angle.sin() as f32);
            values.push(angle.cos() as f32);
        }
    }
    Tensor::from_data(TensorData::new(values, [len, d]), device)
}

/// Embeds integer positions (e.g. diffusion step indices) on the device.
///
/// # Shapes
/// - positions: `[n]`
/// - output: `[n, d]`
pub fn sinusoid(positions: Tensor<1, Int>, d: usize) -> Tensor<2> {
    let device = positions.device();
    let [n] = positions.dims();
    let freqs: Vec<f32> = frequencies(d).into_iter().map(|w| w as f32).collect();
    let freqs = Tensor::<2>::from_data(TensorData::new(freqs, [1, d / 2]), &device);
    let angles = positions.float().reshape([n, 1]) * freqs;
    // Interleave: stack sin and cos on a new last axis, then flatten it.
    Tensor::stack::<3>(vec![angles.clone().sin(), angles.cos()], 2).reshape([n, d])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_hand_computed_values() {
        let device = Device::flex();
        let table: Vec<f32> = sinusoid_table(3, 4, &device)
            .into_data()
            .try_to_vec()
            .unwrap();
        // d = 4: frequencies 1 and 10000^(-1/2) = 0.01.
        let expected = [
            0.0,
            1.0,
            0.0,
            1.0, // pos 0
            1f64.sin(),
            1f64.cos(),
            0.01f64.sin(),
            0.01f64.cos(), // pos 1
            2f64.sin(),
            2f64.cos(),
            0.02f64.sin(),
            0.02f64.cos(), // pos 2
        ];
        for (got, want) in table.iter().zip(expected) {
            assert!((*got as f64 - want).abs() < 1e-7, "{got} vs {want}");
        }
    }

    #[test]
    fn device_embedding_equals_the_table_rows() {
        let device = Device::flex();
        let d = 16;
        let table: Vec<f32> = sinusoid_table(8, d, &device)
            .into_data()
            .try_to_vec()
            .unwrap();
        let steps = Tensor::<1, Int>::from_data(TensorData::new(vec![7i64, 0, 3], [3]), &device);
        let emb = sinusoid(steps, d);
        assert_eq!(emb.dims(), [3, d]);
        let emb: Vec<f32> = emb.into_data().try_to_vec().unwrap();
        for (row, pos) in [7usize, 0, 3].into_iter().enumerate() {
            for k in 0..d {
                let (got, want) = (emb[row * d + k], table[pos * d + k]);
                assert!(
                    (got - want).abs() < 1e-5,
                    "pos {pos} k {k}: {got} vs {want}"
                );
            }
        }
    }
}
