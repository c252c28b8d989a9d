//! Shared helpers of the data crate's integration tests.
pub mod signals;
