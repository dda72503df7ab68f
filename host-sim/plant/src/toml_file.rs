//! Why a TOML file the host reads (robot.toml, a sensors file, a `check` spec) cannot be
//! used: each error names the file, and a bad value its dotted field.

use std::path::PathBuf;

/// Why a TOML file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed, a field is missing or has the wrong type (the message names it).
    #[error("{file}: {message}")]
    Toml {
        /// The file.
        file: PathBuf,
        /// The parser's message (names the field and the line).
        message: String,
    },
    /// A field has a value out of its allowed range.
    #[error("{file}: field `{field}`: {problem}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted field path, e.g. `control.kp` or `joints[3]`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}
