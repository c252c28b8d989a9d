//! Typed errors of the model crate: invalid configs, inputs of the wrong shape, and backends
//! that are not compiled in or have no working device.
//!
//! In: a config field or an input tensor's dimensions. Out: a [`ModelError`] that names the
//! offending key or input, what was found and what was expected, so the caller (the trainer,
//! the runtime, the CLI) can print one clear line.

/// Everything that can go wrong when building or calling a model of this crate.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ModelError {
    /// A config value is out of its valid range.
    #[error("invalid model config `{key}` = {value}: {reason}")]
    Config {
        /// Dotted config key, e.g. `transformer.n_heads`.
        key: &'static str,
        /// The rejected value, printed.
        value: String,
        /// What the value must satisfy.
        reason: String,
    },
    /// An input tensor does not have the shape the model was built for.
    #[error("input `{name}` has shape {actual:?}, expected {expected}")]
    Shape {
        /// Name of the input (the field of the conditions struct).
        name: &'static str,
        /// The shape that was passed.
        actual: Vec<usize>,
        /// The expected shape, written out with its symbols, e.g. `[batch=4, 10, 395]`.
        expected: String,
    },
    /// An environment variable the model reads holds a value it does not know.
    #[error("environment variable {name}={value:?}: {expected}")]
    Environment {
        /// The variable, e.g. `DYAD_MATMUL`.
        name: &'static str,
        /// What it holds.
        value: String,
        /// The values it accepts and what they mean.
        expected: &'static str,
    },
    /// A backend that is unknown, not compiled in, has no working device, or cannot compute
    /// in the requested float type ([`crate::Backend`]).
    #[error("backend `{name}`: {reason}")]
    Backend {
        /// The backend's name (`flex`, `wgpu`, `cuda`).
        name: String,
        /// What is wrong and what to install or rebuild.
        reason: String,
    },
}

/// Checks that `dims` equals `expected` (a `None` entry accepts any size).
pub(crate) fn check_shape(
    name: &'static str,
    dims: &[usize],
    expected: &[Option<usize>],
) -> Result<(), ModelError> {
    let matches = dims.len() == expected.len()
        && dims
            .iter()
            .zip(expected)
            .all(|(d, e)| e.is_none_or(|e| e == *d));
    if matches {
        return Ok(());
    }
    let expected = expected
        .iter()
        .map(|e| e.map_or_else(|| "any".to_string(), |e| e.to_string()))
        .collect::<Vec<_>>()
        .join(", ");
    Err(ModelError::Shape {
        name,
        actual: dims.to_vec(),
        expected: format!("[{expected}]"),
    })
}

/// Returns a [`ModelError::Config`] unless `ok`.
pub(crate) fn ensure(
    ok: bool,
    key: &'static str,
    value: impl std::fmt::Display,
    reason: &str,
) -> Result<(), ModelError> {
    if ok {
        Ok(())
    } else {
        Err(ModelError::Config {
            key,
            value: value.to_string(),
            reason: reason.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_check_names_the_input_and_both_shapes() {
        assert!(check_shape("x_t", &[4, 45, 395], &[None, Some(45), Some(395)]).is_ok());
        let err = check_shape("x_t", &[4, 44, 395], &[None, Some(45), Some(395)]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "input `x_t` has shape [4, 44, 395], expected [any, 45, 395]"
        );
        assert!(check_shape("x_t", &[4, 45], &[None, Some(45), Some(395)]).is_err());
    }
}
