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

/// A trimming CSV reader over `text` and its header row (errors name `source_name`, line 1).
/// Refuses a header with a column named twice, or (with `allowed`) a column that is none of
/// `allowed`: a misspelt `grade_pct` would otherwise be dropped without a word.
pub(crate) fn check_columns(
    headers: &csv::StringRecord,
    allowed: Option<&[&str]>,
    source_name: &str,
) -> Result<(), IoError> {
    for (i, h) in headers.iter().enumerate() {
        if let Some(j) = headers.iter().take(i).position(|x| x == h) {
            return Err(IoError::content(
                source_name,
                format!(
                    "line 1: column `{h}` appears twice (columns {} and {}); each column once",
                    j + 1,
                    i + 1
                ),
            ));
        }
        if let Some(a) = allowed {
            if !a.contains(&h) {
                return Err(IoError::content(
                    source_name,
                    format!(
                        "line 1, column {}: `{h}` is not a column of this file; expected {}",
                        i + 1,
                        a.join(", ")
                    ),
                ));
            }
        }
    }
    Ok(())
}

pub(crate) fn csv_with_headers<'a>(
    text: &'a str,
    source_name: &str,
) -> Result<(csv::Reader<&'a [u8]>, csv::StringRecord), IoError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| IoError::content(source_name, format!("line 1: {e}")))?
        .clone();
    Ok((rdr, headers))
}
