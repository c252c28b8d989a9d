//! The attention weights of training as one autodiff op: `dropout(softmax(scores / sqrt(d_k)))`
//! with the condition mask, on [`dyad_kernels::softmax_dropout_rows`] and
//! [`dyad_kernels::softmax_backward_rows`]; it keeps only the softmax output.

use burn::backend::Flex;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::nn::attention::MultiHeadAttention;
use burn::tensor::Tensor;
use burn::tensor::activation::{quiet_softmax, softmax};
use dyad_kernels::DropoutStream;

use crate::encoder::attention::Mask;

use super::{contiguous, fused, output, primitive, tensor, values};

/// What the backward keeps: the softmax output and how the weights were made from it.
#[derive(Debug, Clone)]
struct State {
    y: FlexTensor,
    scale: f32,
    stream: Option<DropoutStream>,
}

#[derive(Debug)]
struct SoftmaxDropout;

impl Backward<Flex, 1> for SoftmaxDropout {
    type State = State;

    fn backward(self, ops: Ops<State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let State { y, scale, stream } = ops.state;
        let dw = contiguous(&grads.consume::<Flex>(&ops.node));
        let [parent] = ops.parents;
        if let Some(node) = parent {
            let shape = y.layout().shape().clone();
            let n_k = shape[shape.num_dims() - 1];
            let ds = output(shape, |ds| {
                dyad_kernels::softmax_backward_rows(values(&y), values(&dw), n_k, scale, stream, ds)
            });
            grads.register::<Flex>(node.id, ds);
        }
    }
}

/// Burn's `MultiHeadAttention` weights in training: `scores / sqrt(d_k)`, masked scores filled
/// with `min_float`, softmax (quiet softmax when the module says so), then its dropout. Fused
/// on Flex under autodiff for the plain softmax (masked entries at weight 0, as `min_float`
/// gives them); the dropout mask as [`crate::dropout::dropout`] draws it.
///
/// # Shapes
/// - scores: `[batch, heads, n_q, n_k]` (`q k^T`, unscaled)
/// - mask: `[n_q, n_k]` (true = masked), the same for every sample and head
/// - output: `[batch, heads, n_q, n_k]`
pub(crate) fn softmax_dropout(
    scores: Tensor<4>,
    mha: &MultiHeadAttention,
    mask: Option<&Mask>,
) -> Tensor<4> {
    let scale = 1.0 / (mha.d_k as f32).sqrt();
    if mha.quiet_softmax || !fused(&scores) {
        let mut scores = scores.div_scalar((mha.d_k as f32).sqrt());
        if let Some(mask) = mask {
            let dims = scores.dims();
            let mask = mask
                .tensor()
                .clone()
                .unsqueeze_dims::<4>(&[0, 1])
                .expand(dims);
            scores = scores.mask_fill(mask, mha.min_float);
        }
        let weights = if mha.quiet_softmax {
            quiet_softmax(scores, 3)
        } else {
            softmax(scores, 3)
        };
        return crate::dropout::dropout(&mha.dropout, weights);
    }
    let stream = crate::dropout::stream(&mha.dropout, &scores.device());
    fused_softmax_dropout(scores, scale, mask.map(Mask::values), stream)
}

/// [`softmax_dropout`] on Flex with the mask's values and the dropout's stream given.
fn fused_softmax_dropout(
    scores: Tensor<4>,
    scale: f32,
    mask: Option<&[bool]>,
    stream: Option<DropoutStream>,
) -> Tensor<4> {
    let n_k = scores.dims()[3];
    let scores = primitive(scores);
    let shape = scores.primitive().layout().shape().clone();
    let source = contiguous(scores.primitive());
    let mut w = None;
    let y = output(shape.clone(), |y| {
        y.copy_from_slice(values(&source));
        match stream {
            Some(stream) => {
                w = Some(output(shape, |w| {
                    dyad_kernels::softmax_dropout_rows(y, n_k, scale, mask, stream, w)
                }))
            }
            None => dyad_kernels::softmax_rows(y, n_k, scale, mask),
        }
    });
    let w = w.unwrap_or_else(|| y.clone());
    let prep = SoftmaxDropout
        .prepare::<NoCheckpointing>([scores.node()])
        .compute_bound()
        .stateful();
    tensor(match prep {
        OpsKind::Tracked(prep) => prep.finish(State { y, scale, stream }, w),
        OpsKind::UnTracked(prep) => prep.finish(w),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise;
    use crate::train_ops::test_util::{assert_close, values};
    use burn::nn::attention::MultiHeadAttentionConfig;
    use burn::tensor::{Bool, Device, TensorData};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn it_is_burns_masked_softmax_then_dropout_in_values_and_gradients() {
        let device = Device::flex().autodiff();
        let mha = MultiHeadAttentionConfig::new(32, 4).init(&device);
        let (b, h, n) = (2, 4, 13);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mask: Vec<bool> = (0..n * n)
            .map(|k| (k / n) % 3 == 1 && (k % n) % 4 == 0)
            .collect();
        let mask_tensor =
            Tensor::<2, Bool>::from_data(TensorData::new(mask.clone(), [n, n]), &device);
        for (masked, keep) in [(false, None), (true, None), (true, Some(0.8f32))] {
            let scores = (noise::gaussian(&mut rng, [b, h, n, n], &device) * 8.0).require_grad();
            let w = noise::gaussian(&mut rng, [b, h, n, n], &device);
            let run = |fused_op: bool| {
                let y = if fused_op {
                    let stream = keep.map(|k| DropoutStream::new(5, k));
                    let m = masked.then_some(&mask[..]);
                    fused_softmax_dropout(scores.clone(), 1.0 / (mha.d_k as f32).sqrt(), m, stream)
                } else {
                    // Burn's chain with this mask, then the explicit mask of the stream.
                    let mut s = scores.clone().div_scalar((mha.d_k as f32).sqrt());
                    if masked {
                        let m = mask_tensor
                            .clone()
                            .unsqueeze_dims::<4>(&[0, 1])
                            .expand([b, h, n, n]);
                        s = s.mask_fill(m, mha.min_float);
                    }
                    let y = softmax(s, 3);
                    match keep {
                        Some(k) => crate::dropout::masked(y, k, 5),
                        None => y,
                    }
                };
                let grads = (y.clone() * w.clone()).sum().backward();
                (values(y), values(scores.grad(&grads).unwrap()))
            };
            let (burn, ours) = (run(false), run(true));
            let what = format!("masked {masked} keep {keep:?}");
            assert_close(&burn.0, &ours.0, 2e-6, &format!("{what} output"));
            assert_close(&burn.1, &ours.1, 2e-5, &format!("{what} gradient"));
        }
        // The wrapper without dropout and off autodiff: Burn's chain.
        let plain = Device::flex();
        let mha = MultiHeadAttentionConfig::new(32, 4)
            .with_dropout(0.0)
            .init(&plain);
        let scores = noise::gaussian(&mut rng, [1, 4, n, n], &plain);
        let mask_tensor = Tensor::<2, Bool>::from_data(TensorData::new(mask, [n, n]), &plain);
        let m4 = mask_tensor
            .clone()
            .unsqueeze_dims::<4>(&[0, 1])
            .expand([1, 4, n, n]);
        let want = softmax(
            scores
                .clone()
                .div_scalar((mha.d_k as f32).sqrt())
                .mask_fill(m4, mha.min_float),
            3,
        );
        let got = softmax_dropout(
            scores,
            &mha,
            Some(&Mask::new(mask_tensor, crate::encoder::Kernels::Dyad)),
        );
        assert_close(&values(want), &values(got), 1e-6, "plain");
    }
}
