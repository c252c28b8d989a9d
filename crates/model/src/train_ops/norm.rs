//! `norm(x + dropout(s))` as one autodiff op ([`dyad_kernels::layer_norm_forward`] and
//! [`dyad_kernels::layer_norm_backward`]): the post-norm residual of every encoder layer.

use burn::backend::Flex;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::nn::{Dropout, LayerNorm};
use burn::tensor::{Shape, Tensor};
use dyad_kernels::{DropoutStream, Residual};

use super::{contiguous, from_vec, fused, output, primitive, tensor, values};

/// What the backward keeps: the normalised rows, one reciprocal standard deviation per row,
/// gamma, and the residual's dropout.
#[derive(Debug, Clone)]
struct State {
    xhat: FlexTensor,
    rstd: Vec<f32>,
    gamma: FlexTensor,
    dropout: Option<DropoutStream>,
}

#[derive(Debug)]
struct ResidualNorm;

impl Backward<Flex, 4> for ResidualNorm {
    type State = State;

    fn backward(self, ops: Ops<State, 4>, grads: &mut Gradients, _: &mut Checkpointer) {
        let state = ops.state;
        let dy = contiguous(&grads.consume::<Flex>(&ops.node));
        let shape = dy.layout().shape().clone();
        let [x, s, gamma, beta] = ops.parents;
        let mut ds = s.as_ref().map(|_| vec![0.0f32; shape.num_elements()]);
        let mut sums = None;
        let dx = output(shape.clone(), |dx| {
            sums = Some(dyad_kernels::layer_norm_backward(
                values(&dy),
                values(&state.xhat),
                &state.rstd,
                values(&state.gamma),
                state.dropout,
                dx,
                ds.as_deref_mut(),
            ));
        });
        let sums = sums.expect("the backward kernel ran");
        let d = sums.gamma.len();
        if let Some(node) = x {
            grads.register::<Flex>(node.id, dx);
        }
        if let (Some(node), Some(ds)) = (s, ds) {
            grads.register::<Flex>(node.id, from_vec(ds, shape));
        }
        if let Some(node) = gamma {
            grads.register::<Flex>(node.id, from_vec(sums.gamma, Shape::new([d])));
        }
        if let Some(node) = beta {
            grads.register::<Flex>(node.id, from_vec(sums.beta, Shape::new([d])));
        }
    }
}

/// `norm(x + dropout(s))` with `eps` the norm's epsilon (Burn keeps it private; the encoder's
/// is its config's `layer_norm_eps`): the dropout mask as [`crate::dropout::dropout`] draws it.
///
/// # Shapes
/// - x, s: `[batch, n, d]`
/// - output: `[batch, n, d]`
pub(crate) fn residual_norm(
    x: Tensor<3>,
    s: Tensor<3>,
    dropout: &Dropout,
    norm: &LayerNorm,
    eps: f64,
) -> Tensor<3> {
    if norm.beta.is_none() || !fused(&x) || !fused(&s) {
        return norm.forward(x + crate::dropout::dropout(dropout, s));
    }
    let stream = crate::dropout::stream(dropout, &x.device());
    fused_residual_norm(x, s, stream, norm, eps)
}

/// [`residual_norm`] on Flex with the dropout's stream given.
fn fused_residual_norm(
    x: Tensor<3>,
    s: Tensor<3>,
    stream: Option<DropoutStream>,
    norm: &LayerNorm,
    eps: f64,
) -> Tensor<3> {
    let beta = norm.beta.as_ref().expect("residual_norm checked the shift");
    let (x, s) = (primitive(x), primitive(s));
    let (gamma, beta) = (primitive(norm.gamma.val()), primitive(beta.val()));
    let shape = x.primitive().layout().shape().clone();
    let d = shape[shape.num_dims() - 1];
    let rows = shape.num_elements() / d;
    let (xv, sv) = (contiguous(x.primitive()), contiguous(s.primitive()));
    let (gv, bv) = (contiguous(gamma.primitive()), contiguous(beta.primitive()));
    let mut rstd = vec![0.0f32; rows];
    let mut xhat = None;
    let y = output(shape.clone(), |y| {
        xhat = Some(output(shape.clone(), |xhat| {
            dyad_kernels::layer_norm_forward(
                values(&xv),
                Some(Residual {
                    sublayer: values(&sv),
                    dropout: stream,
                }),
                values(&gv),
                values(&bv),
                eps as f32,
                y,
                xhat,
                &mut rstd,
            )
        }));
    });
    let prep = ResidualNorm
        .prepare::<NoCheckpointing>([x.node(), s.node(), gamma.node(), beta.node()])
        .compute_bound()
        .stateful();
    tensor(match prep {
        OpsKind::Tracked(prep) => prep.finish(
            State {
                xhat: xhat.expect("the forward kernel ran"),
                rstd,
                gamma: gv,
                dropout: stream,
            },
            y,
        ),
        OpsKind::UnTracked(prep) => prep.finish(y),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise;
    use crate::train_ops::test_util::{assert_close, values};
    use burn::nn::{DropoutConfig, LayerNormConfig};
    use burn::tensor::Device;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Values and the gradients of `x`, `s`, gamma and beta of `sum(w * f(x, s))`, with the
    /// dropout of `keep` on stream `seed` (explicit: the device RNG is shared by the tests).
    fn run(fused_op: bool, keep: Option<f32>, norm: &LayerNorm) -> [Vec<f32>; 5] {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let x = noise::gaussian(&mut rng, [3, 7, 24], &device).require_grad();
        let s = (noise::gaussian(&mut rng, [3, 7, 24], &device) * 2.0).require_grad();
        let w = noise::gaussian(&mut rng, [3, 7, 24], &device);
        let seed = 77;
        let y = if fused_op {
            let stream = keep.map(|k| DropoutStream::new(seed, k));
            fused_residual_norm(x.clone(), s.clone(), stream, norm, 1e-5)
        } else {
            let dropped = match keep {
                Some(k) => crate::dropout::masked(s.clone(), k, seed),
                None => s.clone(),
            };
            norm.forward(x.clone() + dropped)
        };
        let grads = (y.clone() * w).sum().backward();
        let beta = norm.beta.as_ref().unwrap().val();
        [
            values(y),
            values(x.grad(&grads).unwrap()),
            values(s.grad(&grads).unwrap()),
            values(norm.gamma.val().grad(&grads).unwrap()),
            values(beta.grad(&grads).unwrap()),
        ]
    }

    #[test]
    fn it_is_burns_norm_of_the_dropped_residual_in_values_and_gradients() {
        let device = Device::flex().autodiff();
        // Non-trivial gamma and beta: one training step's worth of change from 1 and 0.
        let mut norm = LayerNormConfig::new(24).init(&device);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        norm.gamma = norm.gamma.map(|g| {
            (g + noise::gaussian(&mut rng, [24], &device) * 0.3)
                .detach()
                .require_grad()
        });
        for keep in [None, Some(0.7)] {
            let burn = run(false, keep, &norm);
            let ours = run(true, keep, &norm);
            for (i, what) in ["output", "dx", "ds", "dgamma", "dbeta"].iter().enumerate() {
                assert_close(&burn[i], &ours[i], 2e-5, &format!("keep {keep:?} {what}"));
            }
        }
        // The wrapper: no dropout when it is off, Burn's ops without autodiff.
        let off = DropoutConfig::new(0.0).init();
        let plain = Device::flex();
        let norm = LayerNormConfig::new(24).init(&plain);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let x = noise::gaussian(&mut rng, [2, 5, 24], &plain);
        let s = noise::gaussian(&mut rng, [2, 5, 24], &plain);
        let want = values(norm.forward(x.clone() + s.clone()));
        assert_close(
            &want,
            &values(residual_norm(x, s, &off, &norm, 1e-5)),
            1e-6,
            "plain",
        );
    }
}
