//! `dropout(activation(h))` as one autodiff op for the exact GELU
//! ([`dyad_kernels::gelu_dropout_forward`] and [`dyad_kernels::gelu_backward`]): the
//! feed-forward's activation and its dropout in one pass each way, keeping only `h`.

use burn::backend::Flex;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::nn::Dropout;
use burn::nn::activation::Activation;
use burn::tensor::Tensor;
use dyad_kernels::DropoutStream;

use super::{contiguous, fused, output, primitive, tensor, values};

#[derive(Debug)]
struct GeluDropout;

impl Backward<Flex, 1> for GeluDropout {
    /// The activation's input and the dropout.
    type State = (FlexTensor, Option<DropoutStream>);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (h, stream) = ops.state;
        let dout = contiguous(&grads.consume::<Flex>(&ops.node));
        let [parent] = ops.parents;
        if let Some(node) = parent {
            let dh = output(h.layout().shape().clone(), |dh| {
                dyad_kernels::gelu_backward(values(&h), values(&dout), stream, dh)
            });
            grads.register::<Flex>(node.id, dh);
        }
    }
}

/// `dropout(activation(h))`, fused where the activation is the exact GELU and `h` is on Flex
/// under autodiff; the dropout mask as [`crate::dropout::dropout`] draws it.
///
/// # Shapes
/// - h: any
/// - output: as h
pub(crate) fn gelu_dropout<const D: usize>(
    h: Tensor<D>,
    activation: &Activation,
    dropout: &Dropout,
) -> Tensor<D> {
    let exact = matches!(activation, Activation::Gelu(g) if !g.approximate);
    if !exact || !fused(&h) {
        return crate::dropout::dropout(dropout, activation.forward(h));
    }
    let stream = crate::dropout::stream(dropout, &h.device());
    fused_gelu_dropout(h, stream)
}

/// [`gelu_dropout`] on Flex with the dropout's stream given.
fn fused_gelu_dropout<const D: usize>(h: Tensor<D>, stream: Option<DropoutStream>) -> Tensor<D> {
    let h = primitive(h);
    let hv = contiguous(h.primitive());
    let y = output(hv.layout().shape().clone(), |y| {
        dyad_kernels::gelu_dropout_forward(values(&hv), stream, y)
    });
    let prep = GeluDropout
        .prepare::<NoCheckpointing>([h.node()])
        .compute_bound()
        .stateful();
    tensor(match prep {
        OpsKind::Tracked(prep) => prep.finish((hv, stream), y),
        OpsKind::UnTracked(prep) => prep.finish(y),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise;
    use crate::train_ops::test_util::{assert_close, values};
    use burn::nn::DropoutConfig;
    use burn::nn::Gelu;
    use burn::tensor::Device;
    use burn::tensor::activation::gelu;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn it_is_burns_gelu_then_dropout_in_values_and_gradients() {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for keep in [None, Some(0.8f32)] {
            let h = (noise::gaussian(&mut rng, [4, 9, 40], &device) * 3.0).require_grad();
            let w = noise::gaussian(&mut rng, [4, 9, 40], &device);
            let run = |fused_op: bool| {
                let y = if fused_op {
                    fused_gelu_dropout(h.clone(), keep.map(|k| DropoutStream::new(21, k)))
                } else {
                    let a = gelu(h.clone());
                    match keep {
                        Some(k) => crate::dropout::masked(a, k, 21),
                        None => a,
                    }
                };
                let grads = (y.clone() * w.clone()).sum().backward();
                (values(y), values(h.grad(&grads).unwrap()))
            };
            let (burn, ours) = (run(false), run(true));
            assert_close(&burn.0, &ours.0, 3e-6, &format!("keep {keep:?} output"));
            assert_close(&burn.1, &ours.1, 3e-6, &format!("keep {keep:?} gradient"));
        }
        // Off: the approximate GELU and non-autodiff tensors take Burn's ops.
        let off = DropoutConfig::new(0.0).init();
        let plain = Device::flex();
        let x = noise::gaussian(&mut rng, [2, 3], &plain) * 3.0;
        let approximate = Activation::Gelu(Gelu { approximate: true });
        let want = values(burn::tensor::activation::gelu_approximate(x.clone()));
        assert_close(
            &want,
            &values(gelu_dropout(x, &approximate, &off)),
            1e-7,
            "approximate",
        );
    }
}
