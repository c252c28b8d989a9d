//! Gradient bookkeeping over one or several devices' [`GradientsParams`]: the global norm
//! (logged, checked for NaN/Inf) and clipping by it.
//!
//! In: the module (to enumerate its parameters), each device's gradients. Out: the global L2
//! norm `sqrt(sum over parameters of |g_1 + ... + g_n|^2)` of the summed gradient (what the
//! optimiser applies through `step_multi`), and the gradients scaled in place by
//! `min(1, max_norm / norm)` (PyTorch's `clip_grad_norm_`). Burn's own `GradientClipping::Norm`
//! clips every parameter tensor separately, which is not the global clipping of the papers
//! this framework reproduces, so it is not used.

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

struct Ids {
    ids: Vec<(ParamId, usize)>,
}

impl ModuleVisitor for Ids {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.ids.push((param.id, D));
    }
}

fn float_params<M: Module>(module: &M) -> Vec<(ParamId, usize)> {
    let mut ids = Ids { ids: Vec::new() };
    module.visit(&mut ids);
    ids.ids
}

/// Squared L2 norm of one parameter's summed gradient, as a `[1]` tensor.
fn param_norm_sq<const D: usize>(id: ParamId, grads: &[GradientsParams]) -> Option<Tensor<1>> {
    let mut sum: Option<Tensor<D>> = None;
    for g in grads {
        if let Some(t) = g.get::<D>(id) {
            sum = Some(match sum {
                None => t,
                Some(s) => {
                    let device = s.device();
                    s + t.to_device(&device)
                }
            });
        }
    }
    sum.map(|s| s.square().sum())
}

/// The global L2 norm of the summed gradients (one device sync).
pub fn global_norm<M: Module>(module: &M, grads: &[GradientsParams]) -> f64 {
    let mut total: Option<Tensor<1>> = None;
    for (id, rank) in float_params(module) {
        let sq = match rank {
            1 => param_norm_sq::<1>(id, grads),
            2 => param_norm_sq::<2>(id, grads),
            3 => param_norm_sq::<3>(id, grads),
            4 => param_norm_sq::<4>(id, grads),
            other => panic!("parameters of rank {other} are not used by dyad's models"),
        };
        if let Some(sq) = sq {
            total = Some(match total {
                None => sq,
                Some(t) => {
                    let device = t.device();
                    t + sq.to_device(&device)
                }
            });
        }
    }
    total.map_or(0.0, |t| f64::from(t.into_scalar::<f32>()).sqrt())
}

fn scale_param<const D: usize>(id: ParamId, grads: &mut [GradientsParams], factor: f64) {
    for g in grads {
        if let Some(t) = g.remove::<D>(id) {
            g.register::<D>(id, t.mul_scalar(factor));
        }
    }
}

/// Scales every gradient of every device by `factor`.
pub fn scale<M: Module>(module: &M, grads: &mut [GradientsParams], factor: f64) {
    for (id, rank) in float_params(module) {
        match rank {
            1 => scale_param::<1>(id, grads, factor),
            2 => scale_param::<2>(id, grads, factor),
            3 => scale_param::<3>(id, grads, factor),
            4 => scale_param::<4>(id, grads, factor),
            other => panic!("parameters of rank {other} are not used by dyad's models"),
        }
    }
}

/// The clipping factor for a global norm (1 when no clipping is needed or `max_norm` is 0).
pub fn clip_factor(norm: f64, max_norm: f64) -> f64 {
    if max_norm > 0.0 && norm > max_norm {
        max_norm / (norm + 1e-6)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::Device;

    fn grads_of(model: &Linear, scale: f32) -> GradientsParams {
        let device = model.weight.val().device();
        let x = Tensor::<2>::ones([1, 2], &device).mul_scalar(scale);
        let loss = model.forward(x).sum();
        GradientsParams::from_grads(loss.backward(), model)
    }

    #[test]
    fn norm_of_a_linear_layer_matches_the_hand_value() {
        // d/dW sum(W x + b) = x for every output row, d/db = 1: with x = (s, s) and 3 outputs,
        // |g|^2 = 3 * 2 * s^2 + 3.
        let device = Device::flex().autodiff();
        let model = LinearConfig::new(2, 3).init(&device);
        let g = grads_of(&model, 2.0);
        let norm = global_norm(&model, &[g]);
        assert!(
            (norm - (3.0f64 * 2.0 * 4.0 + 3.0).sqrt()).abs() < 1e-5,
            "{norm}"
        );
    }

    #[test]
    fn two_devices_norm_is_the_norm_of_the_sum_and_scaling_applies_to_both() {
        let device = Device::flex().autodiff();
        let model = LinearConfig::new(2, 3).init(&device);
        let mut shards = vec![grads_of(&model, 1.0), grads_of(&model, 1.0)];
        // Sum: x = (2, 2) for W, 2 for b: 3*2*4 + 3*4 = 36.
        assert!((global_norm(&model, &shards) - 6.0).abs() < 1e-5);
        let f = clip_factor(6.0, 3.0);
        scale(&model, &mut shards, f);
        assert!((global_norm(&model, &shards) - 3.0).abs() < 1e-4);
        assert_eq!(clip_factor(2.0, 3.0), 1.0);
        assert_eq!(clip_factor(2.0, 0.0), 1.0);
    }
}
