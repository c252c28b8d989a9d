//! Backend selection (`--backend flex|wgpu|cuda`, SPEC 5) and the devices of a run.
//!
//! In: a backend name and the number of data-parallel devices (`train.devices`). Out: the
//! autodiff devices, or an error naming what to rebuild. Flex (Burn's pure-Rust CPU backend) is
//! always compiled; `wgpu` and `cuda` are cargo features of `dyad-train` (and of the `dyad`
//! binary): `cargo build --release --features cuda`. Flex has one device per process, so
//! `devices = N` on Flex runs N data-parallel copies on the same CPU: the same code path as
//! several GPUs, which is how the multi-device step is tested here.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;

/// A Burn backend dyad can train on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Backend {
    /// Burn's pure-Rust CPU backend (always compiled).
    #[cfg_attr(feature = "clap", value(alias = "cpu"))]
    Flex,
    /// WebGPU (Vulkan, Metal, DX12); cargo feature `wgpu`.
    Wgpu,
    /// NVIDIA CUDA; cargo feature `cuda`.
    Cuda,
}

impl std::str::FromStr for Backend {
    type Err = TrainError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "flex" | "cpu" => Ok(Backend::Flex),
            "wgpu" => Ok(Backend::Wgpu),
            "cuda" => Ok(Backend::Cuda),
            other => Err(TrainError::Backend {
                name: other.into(),
                reason: "unknown; use flex, wgpu or cuda".into(),
            }),
        }
    }
}

impl Backend {
    /// The name used on the command line and in `run.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Wgpu => "wgpu",
            Backend::Cuda => "cuda",
        }
    }

    /// `n` autodiff devices of this backend.
    pub fn devices(self, n: usize) -> Result<Vec<Device>, TrainError> {
        let plain: Vec<Device> = match self {
            Backend::Flex => vec![Device::flex(); n],
            Backend::Wgpu => wgpu_devices(n)?,
            Backend::Cuda => cuda_devices(n)?,
        };
        Ok(plain.into_iter().map(Device::autodiff).collect())
    }
}

fn not_compiled(name: &str) -> TrainError {
    TrainError::Backend {
        name: name.into(),
        reason: format!(
            "not compiled into this binary; rebuild with `cargo build --release --features {name}`"
        ),
    }
}

#[cfg(feature = "wgpu")]
fn wgpu_devices(n: usize) -> Result<Vec<Device>, TrainError> {
    use burn::tensor::DeviceKind;
    Ok(if n == 1 {
        vec![Device::wgpu(DeviceKind::DefaultDevice)]
    } else {
        (0..n)
            .map(|i| Device::wgpu(DeviceKind::DiscreteGpu(i)))
            .collect()
    })
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_devices(_n: usize) -> Result<Vec<Device>, TrainError> {
    Err(not_compiled("wgpu"))
}

#[cfg(feature = "cuda")]
fn cuda_devices(n: usize) -> Result<Vec<Device>, TrainError> {
    Ok((0..n).map(Device::cuda).collect())
}

#[cfg(not(feature = "cuda"))]
fn cuda_devices(_n: usize) -> Result<Vec<Device>, TrainError> {
    Err(not_compiled("cuda"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_flex_gives_autodiff_devices() {
        assert_eq!("flex".parse::<Backend>().unwrap(), Backend::Flex);
        assert!(
            "tpu"
                .parse::<Backend>()
                .unwrap_err()
                .to_string()
                .contains("flex, wgpu or cuda")
        );
        let d = Backend::Flex.devices(2).unwrap();
        assert_eq!(d.len(), 2);
        assert!(d[0].is_autodiff());
    }
}
