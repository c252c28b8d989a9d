//! # dyad-model — Burn modules (SPEC 4)
//!
//! The reactive dual-stream motion denoiser, the trajectory model, the diffusion process, the
//! differentiable FK layer and the losses. Not built yet: issue "The model" adds them on Burn
//! 0.22 (pinned in the workspace). Until then this crate is empty on purpose and nothing
//! depends on it.
