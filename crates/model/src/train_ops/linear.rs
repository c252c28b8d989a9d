//! `x W + b` as one autodiff op ([`dyad_kernels::matmul`], [`dyad_kernels::column_sums`]):
//! every linear layer of the training encoder.
//!
//! Burn's linear on Flex is a matmul into a zeroed output that Flex then copies once more to
//! align it, and the bias added by a second op into a third buffer; its backward runs two
//! more such matmuls. Here the forward fills the output rows with the bias and accumulates
//! the product onto them, and the backward's `dy W^T` and `x^T dy` multiply views of the
//! stored tensors straight into their gradients' buffers. What the backward keeps is what
//! Burn's keeps: `x` and `W`.

use burn::backend::Flex;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::nn::Linear;
use burn::tensor::{Shape, Tensor};
use dyad_kernels::Strided;

use super::{contiguous, from_vec, fused, primitive, tensor, values};

/// The input rows (`[rows, d_in]`, contiguous) and the weight (`[d_in, d_out]`, any strides).
#[derive(Debug, Clone)]
struct State {
    x: FlexTensor,
    weight: FlexTensor,
}

#[derive(Debug)]
struct LinearOp;

impl Backward<Flex, 3> for LinearOp {
    type State = State;

    fn backward(self, ops: Ops<State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let State { x, weight } = ops.state;
        let dy = contiguous(&grads.consume::<Flex>(&ops.node));
        let x_shape = x.layout().shape().clone();
        let d_in = x_shape[x_shape.num_dims() - 1];
        let rows = x_shape.num_elements() / d_in;
        let d_out = dy.layout().shape()[dy.layout().shape().num_dims() - 1];
        let dyv = Strided::row_major(values(&dy), rows, d_out);
        let [x_node, w_node, b_node] = ops.parents;
        if let Some(node) = x_node {
            let dx = dyad_kernels::matmul(dyv, weight_view(&weight).t(), None);
            grads.register::<Flex>(node.id, from_vec(dx, x_shape.clone()));
        }
        if let Some(node) = w_node {
            let xv = Strided::row_major(values(&x), rows, d_in);
            let dw = dyad_kernels::matmul(xv.t(), dyv, None);
            grads.register::<Flex>(node.id, from_vec(dw, Shape::new([d_in, d_out])));
        }
        if let Some(node) = b_node {
            let db = dyad_kernels::column_sums(values(&dy), d_out);
            grads.register::<Flex>(node.id, from_vec(db, Shape::new([d_out])));
        }
    }
}

/// The weight `[d_in, d_out]` as a view of its storage (Burn's column layout stores it
/// transposed; both are plain strides).
fn weight_view(weight: &FlexTensor) -> Strided<'_> {
    let layout = weight.layout();
    let shape = layout.shape();
    let strides = layout.strides();
    let stride = |s: isize| usize::try_from(s).expect("linear: a weight with negative strides");
    Strided {
        data: &weight.storage::<f32>()[layout.start_offset()..],
        rows: shape[0],
        cols: shape[1],
        row_stride: stride(strides[0]),
        col_stride: stride(strides[1]),
    }
}

/// `layer.forward(x)`: on Flex under autodiff (with a bias, `f32`) as the fused op of this
/// module, elsewhere Burn's.
///
/// # Shapes
/// - x: `[..., d_in]`
/// - output: `[..., d_out]`
pub(crate) fn linear<const D: usize>(layer: &Linear, x: Tensor<D>) -> Tensor<D> {
    let Some(bias) = layer.bias.as_ref() else {
        return layer.forward(x);
    };
    let weight = layer.weight.val();
    if !fused(&x) || !fused(&weight) {
        return layer.forward(x);
    }
    let [d_in, d_out] = weight.dims();
    assert_eq!(
        x.dims()[D - 1],
        d_in,
        "linear: input of width {} for a layer of {d_in}",
        x.dims()[D - 1]
    );
    let (x, weight, bias) = (primitive(x), primitive(weight), primitive(bias.val()));
    let xv = contiguous(x.primitive());
    let bv = contiguous(bias.primitive());
    let mut out_shape = xv.layout().shape().clone();
    let rows = out_shape.num_elements() / d_in;
    out_shape[D - 1] = d_out;
    let wv = weight.primitive().clone();
    let y = dyad_kernels::matmul(
        Strided::row_major(values(&xv), rows, d_in),
        weight_view(&wv),
        Some(values(&bv)),
    );
    let y = from_vec(y, out_shape);
    let prep = LinearOp
        .prepare::<NoCheckpointing>([x.node(), weight.node(), bias.node()])
        .compute_bound()
        .stateful();
    tensor(match prep {
        OpsKind::Tracked(prep) => prep.finish(State { x: xv, weight: wv }, y),
        OpsKind::UnTracked(prep) => prep.finish(y),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise;
    use crate::train_ops::test_util::{assert_close, values};
    use burn::nn::{LinearConfig, LinearLayout};
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn it_is_burns_linear_in_values_and_gradients_for_both_weight_layouts() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for layout in [LinearLayout::Row, LinearLayout::Col] {
            let layer = LinearConfig::new(40, 24).with_layout(layout).init(&device);
            let x = noise::gaussian(&mut rng, [3, 70, 40], &device).require_grad();
            let w = noise::gaussian(&mut rng, [3, 70, 24], &device);
            let run = |ours: bool| {
                let y = if ours {
                    linear(&layer, x.clone())
                } else {
                    layer.forward(x.clone())
                };
                let grads = (y.clone() * w.clone()).sum().backward();
                let bias = layer.bias.as_ref().unwrap();
                [
                    values(y),
                    values(x.grad(&grads).unwrap()),
                    values(layer.weight.val().grad(&grads).unwrap()),
                    values(bias.val().grad(&grads).unwrap()),
                ]
            };
            let (burn, ours) = (run(false), run(true));
            for (name, (b, o)) in ["output", "dx", "dW", "db"]
                .iter()
                .zip(burn.iter().zip(&ours))
            {
                assert_close(b, o, 2e-6, &format!("{layout:?} {name}"));
            }
        }
    }

    #[test]
    fn without_autodiff_or_bias_it_is_burns_linear() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let plain = Device::flex();
        let layer = LinearConfig::new(6, 4).init(&plain);
        let x = noise::gaussian(&mut rng, [2, 5, 6], &plain);
        assert_eq!(values(linear(&layer, x.clone())), values(layer.forward(x)));
        let device = Device::flex().autodiff();
        let layer = LinearConfig::new(6, 4).with_bias(false).init(&device);
        let x = noise::gaussian(&mut rng, [2, 5, 6], &device);
        assert_eq!(values(linear(&layer, x.clone())), values(layer.forward(x)));
    }
}
