//! Fused ops of the training encoder on Flex under autodiff (issue 25), each a custom Burn
//! autodiff op whose forward and backward run `dyad-kernels` over the tensors' `f32` buffers:
//!
//! - [`residual_norm`]: `norm(x + dropout(s))`, the post-norm residual (`norm`).
//! - [`gelu_dropout`]: `dropout(gelu(h))`, the feed-forward's activation (`gelu`).
//! - [`softmax_dropout`]: `dropout(softmax(scale * scores, mask))`, the attention weights
//!   (`attention`).
//! - [`linear`]: `x W + b`, every linear layer of the encoder (`linear`): the bias added
//!   where the product is written, every product (forward and backward) written straight
//!   into its output buffer instead of Flex's zeroed and re-aligned one.
//!
//! Under autodiff Burn runs each of these as its decomposition: LayerNorm as nine ops, the
//! softmax as five, the exact GELU on libm's scalar `erff`, each dropout as a mask tensor and a
//! multiply, every op a pass over a `[batch, tokens, width]` tensor forward and one or two
//! backward, with its inputs kept for the backward. The fused ops make one pass each way, keep
//! only what their backward needs (the normalised rows and one scale per row; the GELU's input;
//! the softmax output), and draw their dropout factors from the mask's stream
//! ([`dyad_kernels::DropoutStream`]) in both passes instead of storing a mask. The masks are the
//! ones [`crate::dropout::dropout`] draws for the same seed, and the seed is drawn from the
//! device RNG at the same point, so a seeded run draws the same masks as before.
//!
//! On any other device (and for a non-`f32` tensor) each op is Burn's own ops, exactly what it
//! replaces; the tests pin that both give the same values and gradients to float rounding.

mod attention;
mod gelu;
mod linear;
mod norm;

pub(crate) use attention::softmax_dropout;
pub(crate) use gelu::gelu_dropout;
pub(crate) use linear::linear;
pub(crate) use norm::residual_norm;

use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Flex};
use burn::tensor::{Bytes, DType, Device, Shape, Tensor};

/// The autodiff backend the fused ops are written for.
type Ad = Autodiff<Flex>;

/// Whether the fused op runs for `x`: Flex under autodiff, `f32`.
fn fused<const D: usize>(x: &Tensor<D>) -> bool {
    let device = x.device();
    device.is_autodiff() && device.without_autodiff() == Device::flex() && x.dtype() == DType::F32
}

/// The autodiff primitive of a tensor [`fused`] accepted.
fn primitive<const D: usize>(x: Tensor<D>) -> FloatTensor<Ad> {
    x.try_into_primitive::<Ad>()
        .expect("fused ops only run on Flex autodiff tensors (train_ops::fused)")
}

fn tensor<const D: usize>(x: FloatTensor<Ad>) -> Tensor<D> {
    Tensor::from_primitive::<Ad>(x)
}

/// `t` in row-major order from offset 0 (no copy when it already is).
fn contiguous(t: &FlexTensor) -> FlexTensor {
    match t.layout().contiguous_offsets() {
        Some((0, _)) => t.clone(),
        _ => t.to_contiguous(),
    }
}

/// The values of a [`contiguous`] `f32` tensor.
fn values(t: &FlexTensor) -> &[f32] {
    let (start, end) = t
        .layout()
        .contiguous_offsets()
        .expect("train_ops reads contiguous tensors (train_ops::contiguous)");
    &t.storage::<f32>()[start..end]
}

/// A new `f32` tensor of `shape` whose values `fill` writes (the buffer starts at zero).
fn output(shape: Shape, fill: impl FnOnce(&mut [f32])) -> FlexTensor {
    let mut data = vec![0.0f32; shape.num_elements()];
    fill(&mut data);
    from_vec(data, shape)
}

/// A tensor owning `data` (`Bytes::from_elems` keeps the `f32` buffer: no copy).
fn from_vec(data: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(data),
        burn::backend::flex::Layout::contiguous(shape),
        DType::F32,
    )
}

#[cfg(test)]
pub(crate) mod test_util {
    use burn::tensor::Tensor;

    pub(crate) fn values<const D: usize>(x: Tensor<D>) -> Vec<f32> {
        x.into_data().try_to_vec().unwrap()
    }

    /// `want` and `got` agree within `tol` of `want`'s largest magnitude.
    pub(crate) fn assert_close(want: &[f32], got: &[f32], tol: f32, what: &str) {
        assert_eq!(want.len(), got.len(), "{what}: lengths");
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let diff = want
            .iter()
            .zip(got)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            scale > 0.0 && diff <= tol * scale,
            "{what}: {diff} of {scale}"
        );
    }
}
