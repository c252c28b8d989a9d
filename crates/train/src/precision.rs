//! The devices of a run and the float type its forward and backward passes compute in
//! (`train.precision`; mixed precision with f32 master weights).
//!
//! In: the backend, `train.devices` and `train.precision`. Out: checked autodiff devices
//! ([`training_devices`]), and per step the compute copy of a model ([`compute_copy`]).
//!
//! Mixed precision is built from what Burn 0.22.1 has: `Tensor::cast`, whose backward casts
//! the gradient back to the input's type (burn-autodiff `float_cast`), and a `ModuleMapper`
//! over the parameters. The trained weights, the EMA, the AdamW moments and the checkpoints
//! stay f32 (the master weights). Each step maps the weights through `cast(f16|bf16)` into a
//! compute copy whose parameters are nodes of the autodiff graph, not leaves; the objective
//! runs on that copy (the models cast their inputs to their parameters' type at the token
//! projections and cast the prediction back to the input's type, so the losses, the FK layer
//! and the reductions stay f32; Burn's LayerNorm widens f16/bf16 to f32 itself), and
//! `GradientsParams::from_grads` on the master weights finds the gradients cast back to f32
//! on the leaves. There is no loss scaling (Burn has no grad scaler): bf16 has f32's range
//! and needs none; f16 gradients below about 6e-8 flush to zero, which is why bf16 is the
//! recommended setting where the device has it. Validation and sampling run the f32 EMA.
//!
//! A device that cannot compute in the chosen type is refused before the first step with one
//! line (Burn's `Device::supports_dtype`, [`dyad_model::check_float_dtype`]).

use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::{Device, FloatDType, Tensor};
use dyad_model::Backend;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::error::TrainError;

/// `train.precision`: the float type of the forward and backward passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in f32 (the default).
    #[default]
    F32,
    /// bfloat16 compute, f32 master weights (no loss scaling needed: f32's exponent range).
    Bf16,
    /// IEEE half compute, f32 master weights (no loss scaling: tiny gradients flush to 0).
    F16,
}

impl Precision {
    /// The config value.
    pub fn as_str(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
            Precision::F16 => "f16",
        }
    }

    /// Burn's float type of the compute copy.
    pub fn dtype(self) -> FloatDType {
        match self {
            Precision::F32 => FloatDType::F32,
            Precision::Bf16 => FloatDType::BF16,
            Precision::F16 => FloatDType::F16,
        }
    }
}

/// The run's autodiff devices: `train.devices` devices of `backend`, each checked for a first
/// operation and for `train.precision` (one clear line when either fails).
pub fn training_devices(backend: Backend, train: &TrainConfig) -> Result<Vec<Device>, TrainError> {
    let devices = backend.devices(train.devices)?;
    for device in &devices {
        dyad_model::check_float_dtype(backend, device, train.precision.dtype())?;
    }
    Ok(devices.into_iter().map(Device::autodiff).collect())
}

/// Casts every float parameter to one type, keeping its id (the cast is recorded by autodiff).
struct CastParams(FloatDType);

impl ModuleMapper for CastParams {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let dtype = self.0;
        param.map(|t| t.cast(dtype))
    }
}

/// The copy of `model` the objective runs on: `model` itself in f32, else its parameters cast
/// to the compute type (gradients flow back through the casts to `model`'s f32 leaves; read
/// them with `GradientsParams::from_grads(grads, model)`).
pub fn compute_copy<M: Module + Clone>(model: &M, precision: Precision) -> M {
    match precision {
        Precision::F32 => model.clone(),
        half => model.clone().map(&mut CastParams(half.dtype())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::GradientsParams;
    use burn::tensor::{DType, TensorData};

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec().unwrap()
    }

    #[test]
    fn config_names_round_trip_and_f32_is_the_default() {
        assert_eq!(Precision::default(), Precision::F32);
        for p in [Precision::F32, Precision::Bf16, Precision::F16] {
            let text = serde_json::to_string(&p).unwrap();
            assert_eq!(text, format!("\"{}\"", p.as_str()));
            assert_eq!(serde_json::from_str::<Precision>(&text).unwrap(), p);
        }
        assert!(serde_json::from_str::<Precision>("\"fp8\"").is_err());
    }

    #[test]
    fn the_compute_copy_is_half_and_its_gradients_reach_the_f32_master_weights() {
        let device = Device::flex().autodiff();
        // y = x W + b with W = [[1, 2], [3, 4]], b = [0.5, -0.5], x = [1, 1]: the gradient of
        // sum(y) is dW = x^T 1 = all ones, db = [1, 1]; all exact in bf16 and f16.
        let mut linear: Linear = LinearConfig::new(2, 2).init(&device);
        linear.weight = Param::from_data(
            TensorData::new(vec![1.0f32, 2.0, 3.0, 4.0], [2, 2]),
            &device,
        );
        linear.bias = Some(Param::from_data(
            TensorData::new(vec![0.5f32, -0.5], [2]),
            &device,
        ));
        for precision in [Precision::Bf16, Precision::F16] {
            let half = compute_copy(&linear, precision);
            assert_eq!(half.weight.val().dtype(), DType::from(precision.dtype()));
            assert_eq!(linear.weight.val().dtype(), DType::F32);
            let x = Tensor::<2>::ones([1, 2], &device).cast(precision.dtype());
            let y = half.forward(x);
            assert_eq!(values(y.clone()), vec![4.5, 5.5]);
            let grads = y.sum().backward();
            let grads = GradientsParams::from_grads(grads, &linear);
            let dw = grads
                .get::<2>(linear.weight.id)
                .expect("the master weight has a gradient");
            assert_eq!(dw.dtype(), DType::F32);
            assert_eq!(values(dw), vec![1.0; 4]);
        }
        // f32: the copy is the model itself (no cast in the graph).
        let same = compute_copy(&linear, Precision::F32);
        assert_eq!(same.weight.id, linear.weight.id);
        assert_eq!(same.weight.val().dtype(), DType::F32);
    }
}
