//! Backend selection (`--backend flex|wgpu|cuda` of `dyad train`, `generate`, `eval` and
//! `bench`; SPEC 5) and the checks that turn a missing GPU driver into one clear line.
//!
//! In: a backend name, a device count, and optionally a float type the run computes in. Out:
//! plain (non-autodiff) devices that answered a first operation, or a [`ModelError::Backend`]
//! naming what to install or rebuild. Training wraps them with `Device::autodiff`
//! (`dyad-train`); inference uses them as they are (`dyad-runtime`).
//!
//! Flex (Burn's pure-Rust CPU backend) is always compiled; `wgpu` and `cuda` are cargo features
//! of this crate (and of `dyad-train` and the `dyad` binary): `cargo build --release --features
//! cuda`. Flex has one device per process, so `n` Flex devices are `n` handles on the same CPU
//! (the multi-device step runs on it in tests). A GPU device is checked where it is first used:
//! Burn's device enumeration lists no device when no driver is installed (no Vulkan ICD, no
//! `libcuda`) without panicking, and the first operation runs under `catch_unwind` with the
//! panic message kept out of the terminal, so a broken driver also ends in one line. On Linux
//! `wgpu` is pinned to Vulkan (`wgpu_api`): its fallback to OpenGL ES hangs on Mesa.
//!
//! Off Flex the inference encoder runs Burn's own kernels ([`crate::Kernels::for_device`]):
//! dyad's AMX/bf16x3 matmuls, its vectorised softmax/GELU and the batch split per rayon thread
//! are CPU paths.

use std::panic::{AssertUnwindSafe, catch_unwind};

use burn::tensor::{Device, FloatDType, Tensor};
use serde::{Deserialize, Serialize};

use crate::error::ModelError;

/// A Burn backend dyad can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Backend {
    /// Burn's pure-Rust CPU backend (always compiled).
    #[default]
    #[cfg_attr(feature = "clap", value(alias = "cpu"))]
    Flex,
    /// WebGPU (Vulkan, Metal, DX12); cargo feature `wgpu`.
    Wgpu,
    /// NVIDIA CUDA; cargo feature `cuda`.
    Cuda,
}

impl std::str::FromStr for Backend {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "flex" | "cpu" => Ok(Backend::Flex),
            "wgpu" => Ok(Backend::Wgpu),
            "cuda" => Ok(Backend::Cuda),
            other => Err(backend_error(other, "unknown; use flex, wgpu or cuda")),
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

fn backend_error(name: &str, reason: impl Into<String>) -> ModelError {
    ModelError::Backend {
        name: name.into(),
        reason: reason.into(),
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

    /// Whether this binary was built with the backend's cargo feature.
    pub fn is_compiled(self) -> bool {
        match self {
            Backend::Flex => true,
            Backend::Wgpu => cfg!(feature = "wgpu"),
            Backend::Cuda => cfg!(feature = "cuda"),
        }
    }

    /// The backend's first device (inference; no autodiff), checked as [`Backend::devices`].
    pub fn device(self) -> Result<Device, ModelError> {
        Ok(self.devices(1)?.remove(0))
    }

    /// `n` plain devices of this backend, each of which answered a first operation.
    pub fn devices(self, n: usize) -> Result<Vec<Device>, ModelError> {
        if n == 0 {
            return Err(backend_error(
                self.as_str(),
                "0 devices requested; use 1 or more",
            ));
        }
        let devices = match self {
            Backend::Flex => return Ok(vec![Device::flex(); n]),
            Backend::Wgpu => wgpu_devices(n)?,
            Backend::Cuda => cuda_devices(n)?,
        };
        for device in &devices {
            first_use(self, device)?;
        }
        Ok(devices)
    }

    /// What `dyad bench` and the trainer print for `device`: the backend and, on a GPU
    /// backend, the device's own name (e.g. `wgpu (llvmpipe (LLVM 19.1.7, 256 bits))`).
    pub fn describe(self, device: &Device) -> String {
        match (self, device_name(device)) {
            (Backend::Flex, _) => "flex (CPU)".to_string(),
            (_, Some(name)) => format!("{} ({name})", self.as_str()),
            (_, None) => self.as_str().to_string(),
        }
    }
}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
fn device_name(device: &Device) -> Option<String> {
    if *device == Device::flex() {
        return None;
    }
    quietly(|| device.identity().map(|i| i.name)).ok().flatten()
}

#[cfg(not(any(feature = "wgpu", feature = "cuda")))]
fn device_name(_device: &Device) -> Option<String> {
    None
}

/// Checks that `device` computes in `dtype` (the mixed-precision compute type of training):
/// Burn's own capability query, asked before any kernel of that type is compiled.
pub fn check_float_dtype(
    backend: Backend,
    device: &Device,
    dtype: FloatDType,
) -> Result<(), ModelError> {
    if dtype == FloatDType::F32 {
        return Ok(());
    }
    let supported = quietly(|| device.supports_dtype(dtype)).unwrap_or(false);
    if supported {
        return Ok(());
    }
    let name = match dtype {
        FloatDType::F16 => "f16",
        FloatDType::BF16 => "bf16",
        _ => "this float type",
    };
    let device = backend.describe(device);
    Err(backend_error(
        backend.as_str(),
        format!(
            "the device {device} cannot compute in {name} (Burn reports no {name} arithmetic on it); set train.precision = \"f32\"{}",
            if dtype == FloatDType::BF16 {
                " or \"f16\""
            } else {
                ""
            }
        ),
    ))
}

fn not_compiled(name: &str) -> ModelError {
    backend_error(
        name,
        format!(
            "not compiled into this binary; rebuild with `cargo build --release --features {name}`"
        ),
    )
}

/// What to install when a backend finds no device.
#[cfg(any(feature = "wgpu", feature = "cuda"))]
fn no_device(backend: Backend, n: usize, found: usize) -> ModelError {
    let what = match backend {
        Backend::Wgpu => {
            "no usable Vulkan, Metal or DX12 driver: install the GPU's Vulkan driver (Linux: \
             the vendor's driver, or Mesa's `mesa-vulkan-drivers` for AMD/Intel and for the \
             lavapipe software device), or check VK_ICD_FILENAMES"
        }
        Backend::Cuda => {
            "no NVIDIA driver (libcuda.so cannot be loaded) or no CUDA device visible: install \
             the NVIDIA driver and check CUDA_VISIBLE_DEVICES"
        }
        Backend::Flex => "Flex always has its device",
    };
    let found = match found {
        0 => "no device found".to_string(),
        k => format!("{k} device(s) found, {n} requested (train.devices)"),
    };
    backend_error(backend.as_str(), format!("{found}: {what}"))
}

#[cfg(feature = "wgpu")]
fn wgpu_devices(n: usize) -> Result<Vec<Device>, ModelError> {
    use burn::tensor::DeviceType;
    if n == 1 {
        return Ok(vec![wgpu_default_device()?]);
    }
    let found = quietly(|| Device::enumerate(DeviceType::Wgpu).into_vec())
        .map_err(|panic| first_use_failed(Backend::Wgpu, &panic))?;
    if found.len() < n {
        return Err(no_device(Backend::Wgpu, n, found.len()));
    }
    Ok(found.into_iter().take(n).collect())
}

/// The graphics API of `--backend wgpu`: Vulkan on Linux, pinned. Without a Vulkan driver,
/// wgpu's automatic choice falls back to OpenGL ES, and on Mesa's software GL (Debian 12,
/// llvmpipe) the first operation panics in wgpu's own poll thread ("Could not lock adapter
/// context"), out of reach of `catch_unwind`, and the process hangs (measured with
/// `VK_ICD_FILENAMES` pointing at nothing). Pinned, a missing Vulkan driver is an error at
/// initialisation. Elsewhere the automatic choice (Metal on macOS; Vulkan, then DX12 on
/// Windows).
#[cfg(feature = "wgpu")]
fn wgpu_api() -> burn::tensor::wgpu::WgpuBackend {
    use burn::tensor::wgpu::WgpuBackend;
    if cfg!(target_os = "linux") {
        WgpuBackend::Vulkan
    } else {
        WgpuBackend::Auto
    }
}

/// wgpu's default adapter (a discrete GPU when there is one, else whatever adapter exists,
/// lavapipe included) on [`wgpu_api`], initialised once per process: Burn refuses to
/// initialise a runtime twice.
#[cfg(feature = "wgpu")]
fn wgpu_default_device() -> Result<Device, ModelError> {
    static DEVICE: std::sync::OnceLock<Result<Device, String>> = std::sync::OnceLock::new();
    DEVICE
        .get_or_init(
            || match quietly(|| Device::wgpu_options().graphics_api(wgpu_api()).init()) {
                Ok(Ok(device)) => Ok(device),
                Ok(Err(e)) => Err(e.to_string()),
                Err(panic) => Err(panic),
            },
        )
        .clone()
        .map_err(|reason| {
            let reason = reason.lines().next().unwrap_or("").trim().to_string();
            backend_error(
                "wgpu",
                format!(
                    "no device ({reason}): install or update the Vulkan driver (Mesa's \
                     `mesa-vulkan-drivers` for lavapipe), or use --backend flex"
                ),
            )
        })
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_devices(_n: usize) -> Result<Vec<Device>, ModelError> {
    Err(not_compiled("wgpu"))
}

#[cfg(feature = "cuda")]
fn cuda_devices(n: usize) -> Result<Vec<Device>, ModelError> {
    use burn::tensor::DeviceType;
    let found = quietly(|| Device::enumerate(DeviceType::Cuda).into_vec())
        .map_err(|panic| first_use_failed(Backend::Cuda, &panic))?;
    if found.len() < n {
        return Err(no_device(Backend::Cuda, n, found.len()));
    }
    Ok((0..n).map(Device::cuda).collect())
}

#[cfg(not(feature = "cuda"))]
fn cuda_devices(_n: usize) -> Result<Vec<Device>, ModelError> {
    Err(not_compiled("cuda"))
}

/// One small operation on `device`, read back: where a driver that enumerates but cannot run
/// (a broken ICD, an out-of-date driver) fails, as one line instead of a panic.
fn first_use(backend: Backend, device: &Device) -> Result<(), ModelError> {
    let value = quietly(|| {
        let x = Tensor::<1>::from_floats([1.0, 2.0], device);
        (x.clone() * x).sum().into_scalar::<f32>()
    })
    .map_err(|panic| first_use_failed(backend, &panic))?;
    if value == 5.0 {
        Ok(())
    } else {
        Err(backend_error(
            backend.as_str(),
            format!(
                "the device computed 1*1 + 2*2 = {value}: its driver is broken; update it or use --backend flex"
            ),
        ))
    }
}

fn first_use_failed(backend: Backend, panic: &str) -> ModelError {
    let panic = panic.lines().next().unwrap_or("").trim();
    let install = match backend {
        Backend::Wgpu => {
            "install or update the Vulkan driver (Mesa's `mesa-vulkan-drivers` for lavapipe)"
        }
        Backend::Cuda => "install or update the NVIDIA driver",
        Backend::Flex => "report this as a bug",
    };
    backend_error(
        backend.as_str(),
        format!(
            "the device failed on its first operation ({panic}): {install}, or use --backend flex"
        ),
    )
}

/// Runs `f`, turning a panic into its message without printing it (the panic hook is swapped
/// out for the call and put back after, one caller at a time; the hook is process-wide, so a
/// panic in another thread meanwhile is not printed either).
fn quietly<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static HOOK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = HOOK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = catch_unwind(AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    result.map_err(|payload| {
        payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic without a message".into())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back() {
        for b in [Backend::Flex, Backend::Wgpu, Backend::Cuda] {
            assert_eq!(b.as_str().parse::<Backend>().unwrap(), b);
            assert_eq!(b.to_string(), b.as_str());
        }
        assert_eq!("cpu".parse::<Backend>().unwrap(), Backend::Flex);
        let err = "tpu".parse::<Backend>().unwrap_err().to_string();
        assert_eq!(err, "backend `tpu`: unknown; use flex, wgpu or cuda");
    }

    #[test]
    fn flex_gives_n_devices_and_zero_is_an_error() {
        let d = Backend::Flex.devices(2).unwrap();
        assert_eq!(d, vec![Device::flex(), Device::flex()]);
        assert_eq!(Backend::Flex.device().unwrap(), Device::flex());
        assert!(
            Backend::Flex
                .devices(0)
                .unwrap_err()
                .to_string()
                .contains("0 devices")
        );
        assert_eq!(Backend::Flex.describe(&Device::flex()), "flex (CPU)");
    }

    #[test]
    fn a_backend_not_compiled_in_names_the_cargo_feature() {
        for b in [Backend::Wgpu, Backend::Cuda] {
            if b.is_compiled() {
                continue;
            }
            let err = b.device().unwrap_err().to_string();
            assert_eq!(
                err,
                format!(
                    "backend `{b}`: not compiled into this binary; rebuild with `cargo build --release --features {b}`"
                )
            );
        }
    }

    #[test]
    fn flex_computes_in_every_float_type_and_f32_is_always_accepted() {
        let device = Device::flex();
        for dtype in [FloatDType::F32, FloatDType::F16, FloatDType::BF16] {
            check_float_dtype(Backend::Flex, &device, dtype).unwrap();
        }
    }

    #[test]
    fn a_panic_becomes_its_message() {
        assert_eq!(quietly(|| 3), Ok(3));
        let message = quietly(|| -> u8 { panic!("no adapter") }).unwrap_err();
        assert_eq!(message, "no adapter");
        let formatted = quietly(|| -> u8 { panic!("code {}", 7) }).unwrap_err();
        assert_eq!(formatted, "code 7");
    }
}
