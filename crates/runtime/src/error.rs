//! Typed errors of the runtime: bad inputs, models that cannot be read, audio that cannot be
//! used, and non-finite outputs. Each message is one line naming the thing and what to do.

use std::path::PathBuf;

/// Everything that can go wrong when generating.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Store(#[from] dyad_model::stored::StoreError),
    #[error(transparent)]
    Model(#[from] dyad_model::ModelError),
    #[error(transparent)]
    Audio(#[from] dyad_data::audio::AudioError),
    #[error("{0}")]
    Input(String),
    #[error("{0}")]
    NonFinite(String),
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
