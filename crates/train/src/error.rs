//! Typed errors of the trainer. Every message is one line that names the file, key, step or
//! term involved and, where the user can fix it, what to do.

use std::path::PathBuf;

/// A config that cannot be read or is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("config {file}: {message}")]
    Parse { file: String, message: String },
    #[error("config {file}: key `{key}`: {message}")]
    Key {
        file: String,
        key: String,
        message: String,
    },
    #[error("invalid config value `{key}` = {value}: {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    /// A model section the model crate refuses for a reason other than one key's value.
    #[error("invalid config value `{section}` = : {source}")]
    Model {
        section: String,
        #[source]
        source: dyad_model::ModelError,
    },
    #[error("override `--set {raw}`: {reason}")]
    Override { raw: String, reason: String },
    #[error("config {path} extends itself (a cycle of `extends`)")]
    Cycle { path: PathBuf },
}

/// Everything that can stop a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("data source `{source_name}` ({path}): {message}")]
    Data {
        source_name: String,
        path: PathBuf,
        message: String,
        /// The error of the data crate behind `message`, if one is.
        #[source]
        cause: Option<Cause>,
    },
    #[error(transparent)]
    Model(#[from] dyad_model::ModelError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "run folder {path} already exists; pass --resume to continue it or --overwrite to replace it"
    )]
    RunExists { path: PathBuf },
    #[error("nothing to resume in {path}: {reason}")]
    NoCheckpoint { path: PathBuf, reason: String },
    #[error(
        "cannot resume {path}: {reason}; start a new run (another -o/--output) for a different architecture"
    )]
    Architecture { path: PathBuf, reason: String },
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        path: PathBuf,
        message: String,
        /// The error of Burn's recorder or serde behind `message`, if one is.
        #[source]
        cause: Option<Cause>,
    },
    #[error(
        "cannot write the checkpoint of step {step}: {cause}. The last complete checkpoint is {last_good}; free space or make the folder writable, then run again with --auto-resume"
    )]
    CheckpointWrite {
        step: u64,
        /// What failed (creating the folder, a module's record, a file, the marker).
        #[source]
        cause: Box<TrainError>,
        last_good: String,
    },
    #[error(
        "step {step}: {what} is not finite ({value}); stopped without saving this step. The last good checkpoint is {last_good}"
    )]
    NonFinite {
        step: u64,
        what: String,
        value: f64,
        last_good: String,
    },
    #[error("backend `{name}`: {reason}")]
    Backend { name: String, reason: String },
    #[error("logging: {0}")]
    Log(#[from] crate::logging::LogError),
    /// A log write failed during training (disk full, read-only folder).
    #[error(
        "cannot write the logs at step {step}: {source}. The last complete checkpoint is {last_good}; free space or make the folder writable, then run again with --auto-resume"
    )]
    LogWrite {
        step: u64,
        #[source]
        source: crate::logging::LogError,
        last_good: String,
    },
    /// Another process trains in the same run folder.
    #[error(transparent)]
    Lock(#[from] dyad_fs::lock::LockError),
}

/// The error behind a [`TrainError`] that adds context to it (what
/// [`std::error::Error::source`] returns).
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Wraps an io error with the path it concerns.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}
