//! # dyad-runtime — the real-time auto-regressive two-person generator (SPEC 6)
//!
//! Not built yet: the runtime issue adds the streaming generator on `dyad-data` and
//! `dyad-model` (never on train or eval). Until then this crate is empty on purpose.

pub mod preview;
