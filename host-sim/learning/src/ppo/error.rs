//! The trainer's error type: every failure is typed, nothing panics on bad input.

use std::path::PathBuf;

/// Why training (or one of its pieces) could not go on.
#[derive(Debug, thiserror::Error)]
pub enum PpoError {
    /// A configuration value is out of range (the message names it).
    #[error("invalid training configuration: {0}")]
    Config(String),
    /// Buffers of a computation do not have matching lengths.
    #[error("length mismatch in {what}: expected {expected}, got {got}")]
    Length {
        /// The computation.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A loss, gradient or parameter became NaN or infinite.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// An environment failed to reset.
    #[error("environment {env}: {message}")]
    Env {
        /// Environment index.
        env: usize,
        /// The environment's error.
        message: String,
    },
    /// A checkpoint could not be read or is not valid.
    #[error("checkpoint {path}: {problem}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// Reading or writing an output file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Threads(String),
}

/// Checks that two lengths agree.
pub fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), PpoError> {
    if expected == got {
        Ok(())
    } else {
        Err(PpoError::Length { what, expected, got })
    }
}
