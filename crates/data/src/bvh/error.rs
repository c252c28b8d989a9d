//! Errors of the BVH reader and writer.
//!
//! In: whatever went wrong while lexing, parsing, validating or doing file I/O.
//! Out: one [`BvhError`] whose message names the line (or file) and what was expected.
//! Messages are self-contained: the wrapped cause is part of the text, not a separate
//! `source()`, so printing the error once says everything.

use std::path::{Path, PathBuf};

/// Why a BVH could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum BvhError {
    /// Malformed text: `line` is 1-based.
    #[error("line {line}: {message}")]
    Syntax { line: usize, message: String },
    /// A [`super::Bvh`] value that breaks an invariant ([`super::Bvh::validate`]).
    #[error("invalid BVH: {0}")]
    Invalid(String),
    /// An error while reading or writing the file at `path`.
    #[error("{}: {inner}", path.display())]
    File { path: PathBuf, inner: Box<BvhError> },
    /// The operating system refused (`action` is e.g. "read", "write", "rename").
    #[error("cannot {action} {}: {cause}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        cause: std::io::Error,
    },
}

impl BvhError {
    /// A syntax error at 1-based `line`.
    pub(crate) fn syntax(line: usize, message: impl Into<String>) -> Self {
        BvhError::Syntax {
            line,
            message: message.into(),
        }
    }

    /// Attaches the file path to an error from parsing that file's text.
    pub(crate) fn in_file(self, path: &Path) -> Self {
        match self {
            already @ (BvhError::File { .. } | BvhError::Io { .. }) => already,
            other => BvhError::File {
                path: path.to_path_buf(),
                inner: Box::new(other),
            },
        }
    }

    /// The 1-based line of a syntax error, looking through the file wrapper.
    pub fn line(&self) -> Option<usize> {
        match self {
            BvhError::Syntax { line, .. } => Some(*line),
            BvhError::File { inner, .. } => inner.line(),
            BvhError::Invalid(_) | BvhError::Io { .. } => None,
        }
    }
}

/// Shows a token from the input in a message: quoted, control characters escaped and cut
/// to a readable length so a line of garbage cannot flood the terminal.
pub(crate) fn show(token: &str) -> String {
    const MAX_CHARS: usize = 40;
    let mut out = String::from("'");
    for (n, c) in token.chars().enumerate() {
        if n == MAX_CHARS {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out.push('\'');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_is_found_through_the_file_wrapper() {
        let e = BvhError::syntax(7, "expected '{'").in_file(Path::new("walk.bvh"));
        assert_eq!(e.line(), Some(7));
        assert_eq!(e.to_string(), "walk.bvh: line 7: expected '{'");
        assert_eq!(BvhError::Invalid("x".into()).line(), None);
    }

    #[test]
    fn shown_tokens_are_escaped_and_cut() {
        assert_eq!(show("a\u{0}b"), "'a\\u{0}b'");
        let long = "x".repeat(100);
        assert_eq!(show(&long), format!("'{}...'", "x".repeat(40)));
    }
}
