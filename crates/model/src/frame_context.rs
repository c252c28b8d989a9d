//! A frame's row with its neighbours' rows beside it: the input of a temporal filter over a
//! per-frame signal, written as one linear layer over the widened rows (the aligned speech's
//! context, [`crate::MotionOptions::aligned_speech_context`]).

use burn::tensor::Tensor;

/// Each frame's row next to the rows of its `context` neighbours on each side, in frame
/// order `f - context ..= f + context`; zero rows outside the window
/// ([`crate::MotionOptions::aligned_speech_context`]). `context` 0 returns `x` itself.
///
/// # Shapes
/// - x: `[batch, F, columns]`
/// - output: `[batch, F, columns * (2 context + 1)]`
pub fn with_context(x: Tensor<3>, context: usize) -> Tensor<3> {
    if context == 0 {
        return x;
    }
    let [b, f, c] = x.dims();
    let zeros = |n: usize| Tensor::<3>::zeros([b, n, c], &x.device()).cast(x.dtype());
    let shifted = (0..=2 * context)
        .map(|k| match k.cmp(&context) {
            // Frame f reads frame f - (context - k): the first rows have no such frame.
            std::cmp::Ordering::Less => {
                let s = context - k;
                Tensor::cat(vec![zeros(s), x.clone().narrow(1, 0, f - s)], 1)
            }
            std::cmp::Ordering::Equal => x.clone(),
            std::cmp::Ordering::Greater => {
                let s = k - context;
                Tensor::cat(vec![x.clone().narrow(1, s, f - s), zeros(s)], 1)
            }
        })
        .collect();
    Tensor::cat(shifted, 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn each_row_holds_its_neighbours_in_frame_order_with_zeros_outside() {
        let d = Device::flex();
        // One sample, 4 frames, 2 columns: frame k holds (k + 1, 10 (k + 1)).
        let rows: Vec<f32> = (1..=4).flat_map(|k| [k as f32, 10.0 * k as f32]).collect();
        let x = Tensor::<3>::from_data(TensorData::new(rows, [1, 4, 2]), &d);
        let out = with_context(x, 1);
        assert_eq!(out.dims(), [1, 4, 6]);
        let got = out.into_data().try_to_vec::<f32>().unwrap();
        #[rustfmt::skip]
        let want = [
            0.0, 0.0, 1.0, 10.0, 2.0, 20.0,
            1.0, 10.0, 2.0, 20.0, 3.0, 30.0,
            2.0, 20.0, 3.0, 30.0, 4.0, 40.0,
            3.0, 30.0, 4.0, 40.0, 0.0, 0.0,
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn no_context_is_the_input_itself() {
        let d = Device::flex();
        let x = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 2.0, 3.0], [1, 3, 1]), &d);
        let got = with_context(x, 0).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(got, vec![1.0, 2.0, 3.0]);
    }
}
