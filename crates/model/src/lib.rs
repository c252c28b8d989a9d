//! # dyad-model — Burn modules (SPEC 4)
//!
//! The reactive dual-stream motion denoiser G_m ([`MotionDenoiser`]), the trajectory model
//! G_traj ([`TrajectoryModel`]), the diffusion process ([`Diffusion`]), the differentiable FK
//! layer ([`ForwardKinematics`]) and the losses ([`MotionLoss`], [`trajectory_loss`]).
//! Everything is backend-free Burn 0.22: the backend is the [`burn::tensor::Device`] the
//! modules are built on (`Device::flex()` in tests; `.autodiff()` for training).
//!
//! Data flow in training (the trainer, crate `dyad-train`, owns the loop and all RNGs):
//! `x0 [batch, F, 395]` -> [`Diffusion::q_sample`] ([`diffusion`]) with noise and uniform
//! steps ([`noise`]) -> [`MotionDenoiser::forward`] ([`denoiser`]) with [`MotionConditions`]
//! (partner mask drawn by the caller) -> x0 prediction -> [`MotionLoss::forward`] ([`loss`],
//! positions through [`fk`]) -> named, weighted [`LossTerms`]. Inside the denoiser and
//! [`TrajectoryModel`] ([`trajectory`]): every condition group becomes tokens with its own
//! projection and group embedding ([`tokens`]; step and frame-time positions from
//! [`sinusoid`]), and the [`Backbone`] ([`backbone`]) runs `[step | conditions | x_t]` through
//! the transformer encoder ([`encoder`]) and reads out the `x_t` rows. In inference:
//! [`Diffusion::sample`] around [`MotionDenoiser::forward_guided`] (classifier-free guidance
//! over the partner groups, [`guidance`]: both persons and both guidance halves in one
//! batch), or, per window, a [`GuidedPredictor`] ([`predictor`]; [`TrajectoryPredictor`] for
//! G_traj) whose `predict` the sampler calls per step. Sequence-level baselines (LDA-single,
//! LDA-dual; `model.architecture`) denoise whole sequences with
//! [`MotionDenoiser::forward_sequence`] ([`sequence`]). The diffusion's noise levels are the
//! paper's cosine schedule or, as an option, Karras et al.'s ([`diffusion::Schedule`]); the
//! sampler can fit every x0 prediction locally quadratic along the frames ([`smoothing`],
//! `diffusion.x0_smoothing`), both from issue 24's investigation (`docs/training.md`), as are
//! two ways of reading the network's output as x0 in training and sampling alike
//! ([`Diffusion::x0_from_output`]): Karras et al.'s preconditioning (`diffusion.precondition`)
//! and the band-limited output on low DCT bases ([`band_limit`], `diffusion.x0_dct_bases`).
//!
//! The encoder ([`encoder`]) defines the layer once and holds its execution paths side by
//! side: training with the dropout masks drawn in parallel (`encoder::train`, `dropout`), on
//! Flex under autodiff through fused ops whose forward and backward are one pass each
//! (`train_ops`: the post-norm residual, GELU with its dropout, the attention's softmax with
//! its dropout); full inference on the vectorised attention and GELU kernels of `dyad-kernels`
//! (`fast_ops`) and, where the CPU has AMX, matmuls on weights packed once per model in
//! bf16x3, three bf16 tile products of about 16 mantissa bits (`packed`,
//! [`matmul_precision`], `DYAD_MATMUL=f32` to keep Flex's f32 gemm; `encoder::inference`);
//! with the `cacheable_conditions` option the condition tokens attend only to each other and
//! the predictor runs them through the encoder once per window (`encoder::cached`) and only
//! the step and `x_t` tokens per step; and Burn's own encoder, the reference of the tests. On
//! Flex the inference batch is cut into one chunk per rayon thread, each chunk's tokens,
//! encoder and readout serially on its own core (`batch_split`).
//!
//! What an experiment chooses for each model is [`MotionOptions`] and [`TrajectoryOptions`]
//! ([`options`]: declared, documented and defaulted once; the trainer's config takes them as
//! they are); [`MotionOptions::config`] and [`TrajectoryOptions::config`] add the window
//! length and what training decides.
//!
//! Trained models on disk (checkpoints of a run, inference bundles) are read and written by
//! [`stored`], without the trainer. Every config or shape error is a [`ModelError`]
//! ([`error`]). An inference binary should call [`allocator::keep_freed_memory`] once at start
//! ([`allocator`]: freed tensor buffers stay in the heap, about 17 % less CPU per window here).
//!
//! Where the models run: [`Backend`] (`flex`, `wgpu`, `cuda`; [`backend`]) gives checked
//! devices for training and inference (a backend not compiled in, or a GPU without its driver,
//! is one [`ModelError::Backend`] line). Off Flex the inference paths run Burn's kernels
//! ([`Kernels::for_device`]), and the models compute in their parameters' float
//! type, so a mixed-precision training step can run them on f16/bf16 copies of f32 weights
//! (`dyad_train::precision`).
//!
//! Cargo features: `x86-v4` is on by default (Flex's AVX-512 gemm kernels, selected at run
//! time only on CPUs that have AVX-512; other CPUs run the AVX2/SSE kernels of the same
//! binary). Off by default: `ndarray` (NdArray, deprecated upstream, kept for the one
//! benchmark comparison SPEC 1 asks for), `wgpu`, `cuda` (GPU backends with fusion and
//! autotune), `clap` (`clap::ValueEnum` for [`Backend`]). Flex with SIMD and rayon is always
//! compiled and is what the tests use. The
//! benchmark (`benches/model.rs`, `cargo bench --workspace --profile dev --bench model`) times one denoiser
//! forward, one 8-step two-person window with guidance on the full and the cached path, and a
//! square matmul as the backend's ceiling.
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
//!     speech_masked: None,
//! };
//! let x_t = Tensor::zeros([2, 3, 395], &device);
//! let x0 = model.forward(x_t, noise::constant_timestep(7, 2, &device), &conditions).unwrap();
//! assert_eq!(x0.dims(), [2, 3, 395]);
//! ```

pub mod allocator;
pub mod backbone;
pub mod backend;
pub mod band_limit;
mod batch_split;
pub mod denoiser;
pub mod diffusion;
mod dropout;
pub mod encoder;
pub mod error;
mod fast_ops;
pub mod fk;
mod frame_context;
pub mod guidance;
pub mod loss;
pub mod motion_conditions;
pub mod noise;
pub mod options;
mod packed;
pub mod path_stats;
pub mod predictor;
pub mod sequence;
pub mod sinusoid;
pub mod smoothing;
mod standardise;
pub mod stored;
pub mod tokens;
mod train_ops;
pub mod trajectory;

pub use backbone::{Backbone, TransformerConfig};
pub use backend::{Backend, check_float_dtype};
pub use denoiser::{ConditionTokens, MotionConditions, MotionDenoiser, MotionDenoiserConfig};
pub use diffusion::{Diffusion, DiffusionConfig, Schedule};
pub use encoder::{ConditionCache, Kernels};
pub use error::ModelError;
pub use fk::ForwardKinematics;
pub use loss::{LossTerm, LossTerms, LossWeights, MotionLoss};
pub use options::{MotionOptions, TrajectoryOptions};
pub use packed::{MatmulPrecision, PackCell, check_matmul_env, matmul_precision};
pub use path_stats::PathStats;
pub use predictor::{GuidedPredictor, InferencePath, TrajectoryPredictor};
pub use sequence::{MotionArchitecture, SequenceConditions};
pub use trajectory::{
    TrajectoryConditions, TrajectoryLoss, TrajectoryModel, TrajectoryModelConfig, trajectory_loss,
};
