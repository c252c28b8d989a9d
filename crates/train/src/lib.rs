//! # dyad-train — experiment configs, the training loop, checkpoints, logging, sweeps (SPEC 5)
//!
//! Not built yet: issue "The trainer" adds it on top of `dyad-data` and `dyad-model`. Until
//! then this crate is empty on purpose and nothing depends on it.
