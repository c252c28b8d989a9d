//! Integration tests of the trainer on the synthetic dataset (one binary, one shared cache).

mod common;
mod config_files;
mod errors;
mod multi_device;
mod precision;
mod training;
