//! Exponential moving average of model weights (SPEC 5: EMA weights are saved and used for
//! sampling by default).
//!
//! In: the EMA copy (a `valid()` module: no autodiff, dropout off), the trained module, and
//! the decay. Out: the updated EMA copy, `ema <- decay * ema + (1 - decay) * weights`, matched
//! parameter by parameter through their [`ParamId`]s, which `valid()`, `fork` and loading a
//! record all keep. A decay of 0 makes the EMA equal to the weights.

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::Tensor;

/// Collects every float parameter, flattened and without autodiff, by id.
struct Collect {
    params: HashMap<ParamId, Tensor<1>>,
}

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val().detach().inner();
        let n = value.shape().num_elements();
        self.params.insert(param.id, value.reshape([n]));
    }
}

/// Blends each parameter with the collected one of the same id.
struct Blend {
    params: HashMap<ParamId, Tensor<1>>,
    decay: f64,
    missing: usize,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(current) = self.params.remove(&param.id) else {
            self.missing += 1;
            return param;
        };
        let decay = self.decay;
        param.map(|ema| {
            let dims = ema.dims();
            let current = current.to_device(&ema.device()).reshape(dims);
            if decay == 0.0 {
                current
            } else {
                ema.mul_scalar(decay) + current.mul_scalar(1.0 - decay)
            }
        })
    }
}

/// One EMA update of `ema` towards `model`.
///
/// # Panics
/// If the two modules do not share parameter ids (the EMA must be made from the model with
/// [`Module::valid`] or loaded from the same run's checkpoint).
pub fn update<M: Module>(ema: M, model: &M, decay: f64) -> M {
    let mut collect = Collect {
        params: HashMap::new(),
    };
    model.visit(&mut collect);
    let mut blend = Blend {
        params: collect.params,
        decay,
        missing: 0,
    };
    let ema = ema.map(&mut blend);
    assert!(
        blend.missing == 0 && blend.params.is_empty(),
        "EMA and model parameters must match by id ({} EMA-only, {} model-only)",
        blend.missing,
        blend.params.len()
    );
    ema
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::Device;

    fn values(m: &Linear) -> Vec<f32> {
        m.weight.val().into_data().iter::<f32>().collect()
    }

    #[test]
    fn ema_moves_towards_the_weights_by_the_decay() {
        let device = Device::flex().autodiff();
        let model = LinearConfig::new(3, 2).init(&device);
        let ema = model.valid();
        let before = values(&ema);
        // Move the model's weights by +1 everywhere.
        let moved = model.clone().map(&mut Shift);
        let ema = update(ema, &moved, 0.9);
        for (b, a) in before.iter().zip(values(&ema)) {
            assert!((a - (b + 0.1)).abs() < 1e-6, "{a} vs {b} + 0.1");
        }
        assert!(!ema.weight.val().device().is_autodiff());
        let ema = update(ema, &moved, 0.0);
        assert_eq!(values(&ema), values(&moved));
    }

    struct Shift;
    impl ModuleMapper for Shift {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| t.add_scalar(1.0))
        }
    }

    #[test]
    #[should_panic(expected = "match by id")]
    fn unrelated_modules_are_refused() {
        let device = Device::flex();
        let a = LinearConfig::new(3, 2).init(&device);
        let b = LinearConfig::new(3, 2).init(&device);
        update(a, &b, 0.5);
    }
}
