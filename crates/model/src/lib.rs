//! # dyad-model — Burn modules (SPEC 4)
//!
//! The reactive dual-stream motion denoiser G_m ([`MotionDenoiser`]), the trajectory model
//! G_traj ([`TrajectoryModel`]), the diffusion process ([`Diffusion`]), the differentiable FK
//! layer ([`ForwardKinematics`]) and the losses ([`MotionLoss`], [`trajectory_loss`]).
//! Everything is backend-free Burn 0.22: the backend is the [`burn::tensor::Device`] the
//! modules are built on (`Device::flex()` in tests; `.autodiff()` for training).
//!
//! Data flow in training (the trainer, crate `dyad-train`, owns the loop and all RNGs):
//! `x0 [batch, F, 395]` -> [`Diffusion::q_sample`] with noise and uniform steps ([`noise`]) ->
//! [`MotionDenoiser::forward`] with [`MotionConditions`] (partner mask drawn by the caller) ->
//! x0 prediction -> [`MotionLoss::forward`] -> named, weighted [`LossTerms`]. In inference:
//! [`Diffusion::sample`] around [`MotionDenoiser::forward_guided`] (classifier-free guidance,
//! both persons and both guidance halves in one batch).
//!
//! Cargo features (all off by default; Flex with SIMD and rayon is always compiled and is
//! what the tests use): `x86-v4` (AVX-512 kernels in Flex's gemm), `ndarray` (NdArray,
//! deprecated upstream, kept for the one benchmark comparison SPEC 1 asks for), `wgpu`,
//! `cuda` (GPU backends with fusion and autotune). The benchmark (`benches/model.rs`,
//! `cargo bench -p dyad-model [--features x86-v4,ndarray]`) times one denoiser forward and
//! one 8-step two-person window with guidance, and a square matmul as the backend's ceiling.
//!
//! ```
//! use burn::tensor::{Device, Tensor};
//! use dyad_model::{MotionConditions, MotionDenoiserConfig, TransformerConfig, noise};
//!
//! let device = Device::flex();
//! let config = MotionDenoiserConfig {
//!     transformer: TransformerConfig { d_model: 32, n_heads: 2, n_layers: 1, d_ff: 64, dropout: 0.0 },
//!     past_frames: 2,
//!     future_frames: 3,
//!     ..Default::default()
//! };
//! let model = config.init(&device).unwrap();
//! let conditions = MotionConditions {
//!     past_motion: Tensor::zeros([2, 2, 395], &device),
//!     trajectory: Tensor::zeros([2, 3, 8], &device),
//!     speech: Tensor::zeros([2, 3, 29], &device),
//!     partner_motion: Tensor::zeros([2, 2, 395], &device),
//!     partner_speech: Tensor::zeros([2, 3, 29], &device),
//!     partner_masked: None,
//! };
//! let x_t = Tensor::zeros([2, 3, 395], &device);
//! let x0 = model.forward(x_t, noise::constant_timestep(7, 2, &device), &conditions).unwrap();
//! assert_eq!(x0.dims(), [2, 3, 395]);
//! ```

pub mod backbone;
pub mod denoiser;
pub mod diffusion;
pub mod error;
pub mod fk;
pub mod guidance;
pub mod loss;
pub mod noise;
pub mod sinusoid;
pub mod stored;
pub mod tokens;
pub mod trajectory;

pub use backbone::{Backbone, TransformerConfig};
pub use denoiser::{ConditionTokens, MotionConditions, MotionDenoiser, MotionDenoiserConfig};
pub use diffusion::{Diffusion, DiffusionConfig};
pub use error::ModelError;
pub use fk::ForwardKinematics;
pub use loss::{LossTerm, LossTerms, LossWeights, MotionLoss};
pub use trajectory::{
    TrajectoryConditions, TrajectoryLoss, TrajectoryModel, TrajectoryModelConfig, trajectory_loss,
};
