//! A backbone's encoder weights packed once for the AMX matmul ([`dyad_kernels::matmul_packed`],
//! bf16x3: three bf16 products, about 16 mantissa bits; issue 11).
//!
//! Flex's `gemm` multiplies in `f32` on AVX-512 and repacks a linear layer's weights on every
//! call. On a CPU with AMX (Intel Sapphire Rapids and later) the tile unit multiplies bf16
//! several times faster; [`dyad_kernels`]'s kernel splits every value into a high and a low
//! bf16 part and sums the three products that matter, so a linear layer's result stays
//! within about `1e-5` of its terms' scale (the `f32` gemm: about `1e-7`). Here every encoder
//! layer's query/key/value projection (fused into one `[d, 3d]` matrix), output projection
//! and both feed-forward matrices, and the readout, are packed the first time an inference
//! path needs them and kept with the model ([`PackCell`]); the layer arithmetic of
//! [`crate::encoder`]'s inference paths then run their matmuls on them, the biases (and the feed-forward GELU)
//! applied as the products are copied out.
//!
//! **Where it runs.** Only at inference on Flex (not on an autodiff device: training keeps
//! Burn's `f32` matmuls and their gradients), only where [`dyad_kernels::amx_available`]
//! (elsewhere, and under `qemu-user`, every path keeps Flex's gemm), and not when the
//! environment sets `DYAD_MATMUL=f32` (the exact `f32` products, for a comparison or a
//! bit-for-bit check against another machine). [`matmul_precision`] says which one a process
//! uses; `dyad bench` and `window_timing` print it.
//!
//! **When the packed copy is rebuilt.** [`PackCell`] is a field of [`Backbone`] that Burn
//! treats as a module without parameters: every operation that can change the weights goes
//! through [`Module::map`] (optimizer steps, EMA updates, loading a checkpoint, moving to a
//! device, `fork`), and there the cell comes back empty, so stale weights are never used.
//! Clones and `valid()` copies share the cell (their weights are the same tensors).

use std::fmt;
use std::sync::{Arc, OnceLock};

use burn::module::{
    Content, Devices, Module, ModuleDisplay, ModuleDisplayDefault, ModuleMapper, ModuleVisitor,
};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use dyad_kernels::{PackedMatrix, matmul_packed_parts};

use crate::backbone::Backbone;
use crate::encoder::Kernels;
use crate::error::ModelError;
use crate::fast_ops::values;

/// A linear layer's weight, packed, and its bias.
#[derive(Debug, Clone)]
pub(crate) struct PackedLinear {
    weight: PackedMatrix,
    bias: Option<Vec<f32>>,
}

impl PackedLinear {
    /// Packs the layers' weights side by side (`[d_in, sum d_out]`, in the given order) with
    /// their biases joined the same way.
    fn pack(linears: &[&Linear]) -> Self {
        let weights: Vec<Tensor<2>> = linears.iter().map(|l| l.weight.val()).collect();
        let [k, _] = weights[0].dims();
        let weight = Tensor::cat(weights, 1);
        let n = weight.dims()[1];
        let weight = PackedMatrix::pack(&values(&weight), k, n);
        let biases: Option<Vec<Tensor<1>>> = linears
            .iter()
            .map(|l| l.bias.as_ref().map(|b| b.val()))
            .collect();
        let bias = biases.map(|b| values(&Tensor::cat(b, 0)));
        Self { weight, bias }
    }

    /// `x W + b` (with `gelu`, `gelu(x W + b)`), all rows in one call; `x` is read in place
    /// when it is an unshared contiguous tensor, else copied once.
    ///
    /// # Shapes
    /// - x: `[batch, n, d_in]`
    /// - output: `[batch, n, d_out]`
    pub(crate) fn forward(&self, x: Tensor<3>, gelu: bool) -> Tensor<3> {
        let mut parts = self.forward_parts::<1>(x, gelu);
        parts.swap_remove(0)
    }

    /// [`PackedLinear::forward`] with the output's columns split into `P` equal tensors (the
    /// layers packed side by side, apart again), written in place by the matmul.
    ///
    /// # Shapes
    /// - x: `[batch, n, d_in]`
    /// - output: `P` x `[batch, n, d_out / P]`
    pub(crate) fn forward_parts<const P: usize>(&self, x: Tensor<3>, gelu: bool) -> Vec<Tensor<3>> {
        let [batch, n, _] = x.dims();
        let device = x.device();
        let width = self.weight.n() / P;
        let input = x.into_data();
        let input = input
            .as_slice::<f32>()
            .expect("the inference encoder runs in f32");
        let mut outputs: Vec<TensorData> = (0..P)
            .map(|_| Tensor::<2>::empty([batch * n, width], &device).into_data())
            .collect();
        let mut views: Vec<&mut [f32]> = outputs
            .iter_mut()
            .map(|o| o.as_mut_slice::<f32>().expect("an f32 tensor"))
            .collect();
        matmul_packed_parts(input, &self.weight, self.bias.as_deref(), gelu, &mut views);
        outputs
            .into_iter()
            .map(|o| Tensor::<2>::from_data(o, &device).reshape([batch, n, width]))
            .collect()
    }
}

/// One encoder layer's matrices.
#[derive(Debug, Clone)]
pub(crate) struct PackedLayer {
    /// Query, key and value projections side by side: `[d, 3d]`.
    pub(crate) qkv: PackedLinear,
    /// Key and value projections only (`[d, 2d]`): the condition cache's last layer.
    pub(crate) kv: PackedLinear,
    /// Attention output projection `[d, d]`.
    pub(crate) output: PackedLinear,
    /// Feed-forward `[d, d_ff]` (GELU fused) and `[d_ff, d]`.
    pub(crate) inner: PackedLinear,
    pub(crate) outer: PackedLinear,
}

/// All packed matrices of a backbone.
#[derive(Debug, Clone)]
pub(crate) struct PackedEncoder {
    pub(crate) layers: Vec<PackedLayer>,
    /// The readout `[d, d_x]`.
    pub(crate) readout: PackedLinear,
}

impl PackedEncoder {
    fn pack(backbone: &Backbone) -> Self {
        let layers = backbone
            .encoder
            .layers
            .iter()
            .map(|layer| {
                let mha = &layer.mha;
                PackedLayer {
                    qkv: PackedLinear::pack(&[&mha.query, &mha.key, &mha.value]),
                    kv: PackedLinear::pack(&[&mha.key, &mha.value]),
                    output: PackedLinear::pack(&[&mha.output]),
                    inner: PackedLinear::pack(&[&layer.pwff.linear_inner]),
                    outer: PackedLinear::pack(&[&layer.pwff.linear_outer]),
                }
            })
            .collect();
        Self {
            layers,
            readout: PackedLinear::pack(&[&backbone.output]),
        }
    }
}

/// The packed copy of a backbone's weights, filled on first use (see the module docs).
#[derive(Clone, Default)]
pub struct PackCell(Arc<OnceLock<Arc<PackedEncoder>>>);

impl fmt::Debug for PackCell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = if self.0.get().is_some() {
            "packed"
        } else {
            "empty"
        };
        write!(f, "PackCell({state})")
    }
}

impl Module for PackCell {
    fn collect_devices(&self, devices: Devices) -> Devices {
        devices
    }

    fn fork(self, _device: &Device) -> Self {
        Self::default()
    }

    fn to_device(self, _device: &Device) -> Self {
        Self::default()
    }

    fn visit<V: ModuleVisitor>(&self, _visitor: &mut V) {}

    /// Every weight change goes through `map`: the packed copy is dropped.
    fn map<M: ModuleMapper>(self, _mapper: &mut M) -> Self {
        Self::default()
    }

    fn train(self) -> Self {
        self
    }

    fn valid(&self) -> Self {
        self.clone()
    }

    fn materialize(self) -> Self {
        self
    }
}

impl ModuleDisplayDefault for PackCell {
    fn content(&self, content: Content) -> Option<Content> {
        content.add_single(&format!("{self:?}")).optional()
    }
}

impl ModuleDisplay for PackCell {}

/// Which matmul the inference paths on Flex use in this process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatmulPrecision {
    /// The AMX tile unit, three bf16 products (about 16 mantissa bits; [`crate::packed`]).
    Bf16x3,
    /// Flex's `f32` gemm: no AMX on this CPU, or `DYAD_MATMUL=f32`.
    F32,
}

impl MatmulPrecision {
    /// The name printed by the benchmarks: `bf16x3-amx` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bf16x3 => "bf16x3-amx",
            Self::F32 => "f32",
        }
    }
}

/// The matmul of the inference paths on Flex: [`MatmulPrecision::Bf16x3`] where the CPU has
/// AMX, unless the environment sets `DYAD_MATMUL=f32`.
///
/// # Panics
/// If `DYAD_MATMUL` holds anything else than `f32` or `bf16x3` (a typo must not silently pick
/// one); a program checks that up front with [`check_matmul_env`] (`dyad` does).
pub fn matmul_precision() -> MatmulPrecision {
    match check_matmul_env() {
        Ok(precision) => precision,
        Err(e) => panic!("{e}"),
    }
}

/// [`matmul_precision`], or the error naming `DYAD_MATMUL`'s unknown value. Read once per
/// process.
pub fn check_matmul_env() -> Result<MatmulPrecision, ModelError> {
    static PRECISION: OnceLock<Result<MatmulPrecision, ModelError>> = OnceLock::new();
    PRECISION
        .get_or_init(|| {
            let value = match std::env::var_os("DYAD_MATMUL") {
                None => return Ok(default_precision()),
                Some(value) => value,
            };
            match value.to_str() {
                Some("f32") => Ok(MatmulPrecision::F32),
                Some("bf16x3") => Ok(default_precision()),
                _ => Err(ModelError::Environment {
                    name: "DYAD_MATMUL",
                    value: value.to_string_lossy().into_owned(),
                    expected: "use f32 (Flex's f32 gemm) or bf16x3 (three bf16 products on the AMX \
                               tile unit, the default where the CPU has it), or unset it",
                }),
            }
        })
        .clone()
}

/// bf16x3 where the CPU has AMX, else f32 (`DYAD_MATMUL=bf16x3` cannot conjure the unit).
fn default_precision() -> MatmulPrecision {
    if dyad_kernels::amx_available() {
        MatmulPrecision::Bf16x3
    } else {
        MatmulPrecision::F32
    }
}

impl Backbone {
    /// The packed weights for the inference paths on `device`: packed on first use; `None`
    /// off Flex or on an autodiff device (those paths keep Burn's matmuls).
    pub(crate) fn packed(&self, device: &Device) -> Option<Arc<PackedEncoder>> {
        if device.is_autodiff()
            || *device != Device::flex()
            || matmul_precision() != MatmulPrecision::Bf16x3
        {
            return None;
        }
        Some(
            self.packed
                .0
                .get_or_init(|| Arc::new(PackedEncoder::pack(self)))
                .clone(),
        )
    }

    /// [`Backbone::packed`] for dyad's kernels; `None` for [`Kernels::Burn`] (the benchmark's
    /// baseline runs Burn's matmuls).
    pub(crate) fn packed_for(
        &self,
        device: &Device,
        kernels: Kernels,
    ) -> Option<Arc<PackedEncoder>> {
        match kernels {
            Kernels::Dyad => self.packed(device),
            Kernels::Burn => None,
        }
    }

    /// Whether the packed copy exists (for the tests of its life cycle).
    #[cfg(test)]
    pub(crate) fn is_packed(&self) -> bool {
        self.packed.0.get().is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::TransformerConfig;
    use burn::module::Param;

    fn backbone(device: &Device) -> Backbone {
        let config = TransformerConfig {
            d_model: 16,
            n_heads: 2,
            n_layers: 2,
            d_ff: 24,
            dropout: 0.0,
        };
        Backbone::new(&config, 5, 8, device)
    }

    /// True (and says why) where the inference paths do not run bf16x3, so the test is
    /// skipped: with `DYAD_MATMUL=f32` (a choice, `.ci/run`'s second pass), or without usable
    /// AMX (a failure instead where `DYAD_REQUIRE_AMX` is set: [`dyad_kernels::skip_without_amx`]).
    fn not_bf16x3() -> bool {
        if matmul_precision() == MatmulPrecision::Bf16x3 {
            return false;
        }
        if std::env::var_os("DYAD_MATMUL").is_some_and(|v| v == "f32") {
            eprintln!("skipped: DYAD_MATMUL=f32 keeps the inference paths on Flex's f32 gemm");
            return true;
        }
        dyad_kernels::skip_without_amx()
    }

    #[test]
    fn packed_linears_equal_burns_linears() {
        let device = Device::flex();
        device.seed(2);
        let b = backbone(&device);
        if not_bf16x3() {
            assert!(b.packed(&device).is_none(), "packed without bf16x3");
            return;
        }
        let packed = b.packed(&device).expect("bf16x3 packs the weights");
        let x = Tensor::<3>::random(
            [3, 7, 16],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &device,
        );
        let layer = &b.encoder.layers[1];
        let want = Tensor::cat(
            vec![
                layer.mha.query.forward(x.clone()),
                layer.mha.key.forward(x.clone()),
                layer.mha.value.forward(x.clone()),
            ],
            2,
        );
        // bf16x3 keeps about 16 mantissa bits: measured 1.1e-5 here on values up to about 3
        // (an f32 gemm: about 1e-6); a dropped term or a wrong part would be 1e-2 or more.
        let close = |want: Tensor<3>, got: Tensor<3>| {
            let scale: f32 = want.clone().abs().max().into_scalar();
            let diff: f32 = (want - got).abs().max().into_scalar();
            assert!(diff <= 3e-5 * scale, "{diff} vs {scale}");
        };
        close(want, packed.layers[1].qkv.forward(x.clone(), false));
        let want = burn::tensor::activation::gelu(layer.pwff.linear_inner.forward(x.clone()));
        close(want, packed.layers[1].inner.forward(x, true));
    }

    /// Adds 1 to every float parameter (an optimizer step, as far as the cell can tell).
    struct Shift;
    impl ModuleMapper for Shift {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| t + 1.0)
        }
    }

    #[test]
    fn a_weight_change_drops_the_packed_copy_and_clones_share_it() {
        let device = Device::flex();
        let b = backbone(&device);
        if not_bf16x3() {
            assert!(b.packed(&device).is_none() && !b.is_packed());
            return;
        }
        assert!(!b.is_packed());
        let first = b.packed(&device).unwrap();
        assert!(b.is_packed());
        let clone = b.clone();
        assert!(clone.is_packed() && b.valid().is_packed());
        let shifted = b.map(&mut Shift);
        assert!(!shifted.is_packed(), "new weights, no stale copy");
        let second = shifted.packed(&device).unwrap();
        let bias = |p: &PackedEncoder| p.readout.bias.clone().unwrap();
        let moved: Vec<f32> = bias(&first).iter().map(|v| v + 1.0).collect();
        assert_eq!(bias(&second), moved);
        assert!(clone.packed(&Device::flex().autodiff()).is_none());
    }
}
