//! Why a metric could not be computed. Metrics never panic on data: too little of it, mismatched
//! shapes or non-finite values come back as a [`MetricError`] naming the metric.

/// Why a metric has no value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    #[error("{metric}: needs at least {need} {what}, got {got}")]
    TooFew {
        metric: &'static str,
        what: &'static str,
        need: usize,
        got: usize,
    },
    #[error("{metric}: feature dimensions differ ({a} vs {b})")]
    Dimension {
        metric: &'static str,
        a: usize,
        b: usize,
    },
    #[error("{metric}: joint `{joint}` is not in the skeleton")]
    MissingJoint { metric: &'static str, joint: String },
    #[error("{metric}: non-finite value in the input")]
    NonFinite { metric: &'static str },
    #[error("{metric}: {message}")]
    Invalid {
        metric: &'static str,
        message: String,
    },
}
