//! Errors at the file boundary, each naming its source.

use std::path::PathBuf;
use thiserror::Error;

/// An error reading or writing a drivelab file.
#[derive(Debug, Error)]
pub enum IoError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Fs {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file's content is not what drivelab expects.
    #[error("{source_name}: {message}")]
    Content {
        source_name: String,
        message: String,
    },
    /// A name that is neither a preset/cycle nor a file.
    #[error("{message}")]
    NotFound { message: String },
}

impl IoError {
    /// A content error in `source_name`.
    pub fn content(source_name: impl Into<String>, message: impl Into<String>) -> Self {
        IoError::Content {
            source_name: source_name.into(),
            message: message.into(),
        }
    }
}
