//! The one error type of the crate. Every message that concerns a file starts with
//! `file:line:` so that editors and terminals can jump to it.

use std::fmt;
use std::path::Path;

/// Errors from reading data, validating structures, training and the command line.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Malformed input at a known place in a file.
    #[error("{file}:{line}: {msg}")]
    Parse {
        file: String,
        line: usize,
        msg: String,
    },
    /// A file could not be opened, read or written.
    #[error("{file}: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    /// Invalid value or state that belongs to no file (bad option, shape mismatch, ...).
    #[error("{0}")]
    Invalid(String),
}

impl Error {
    pub fn parse(file: impl fmt::Display, line: usize, msg: impl Into<String>) -> Self {
        Error::Parse {
            file: file.to_string(),
            line,
            msg: msg.into(),
        }
    }

    /// A TOML error in `text` (the contents of `file`), at the line its span starts on (1 when
    /// it has none).
    pub fn toml(file: &Path, text: &str, e: &toml::de::Error) -> Self {
        let line = e
            .span()
            .map_or(1, |s| 1 + text[..s.start].matches('\n').count());
        Error::parse(file.display(), line, e.message().to_string())
    }

    pub fn io(file: &Path, source: std::io::Error) -> Self {
        Error::Io {
            file: file.display().to_string(),
            source,
        }
    }

    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
