//! Errors at the file boundary, each naming its source, and the bounded readers every input
//! file goes through.
//!
//! **Input size.** A vehicle file, a cycle or a VECTO table is kilobytes to a few megabytes;
//! an input is read to at most [`max_input_bytes`] (64 MiB, `DRIVELAB_MAX_INPUT_MB` raises
//! it), so `--vehicle /dev/zero` or a mistyped path to a disk image is refused after 64 MiB
//! instead of filling the memory.

use std::io::Read;
use std::path::{Path, PathBuf};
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

/// Default limit of an input file, MiB.
pub const MAX_INPUT_MB: u64 = 64;

/// The input size limit in bytes: `DRIVELAB_MAX_INPUT_MB` if set to a positive number, else
/// [`MAX_INPUT_MB`].
pub fn max_input_bytes() -> u64 {
    std::env::var("DRIVELAB_MAX_INPUT_MB")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .filter(|&mb| mb > 0)
        .unwrap_or(MAX_INPUT_MB)
        .saturating_mul(1 << 20)
}

/// Reads an input file's bytes, refusing one larger than [`max_input_bytes`] (a device or a
/// pipe without end included) with the limit and how to raise it.
pub fn read_input(path: &Path) -> Result<Vec<u8>, IoError> {
    let limit = max_input_bytes();
    let fs = |source| IoError::Fs {
        path: path.into(),
        source,
    };
    let f = std::fs::File::open(path).map_err(fs)?;
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes).map_err(fs)?;
    if bytes.len() as u64 > limit {
        return Err(IoError::content(
            path.display().to_string(),
            format!(
                "larger than {} MiB, the limit for an input file (not a vehicle, cycle or table \
                 file?); set DRIVELAB_MAX_INPUT_MB to raise it",
                limit >> 20
            ),
        ));
    }
    Ok(bytes)
}

/// Reads an input file as UTF-8 text (bounded as [`read_input`]).
pub fn read_input_text(path: &Path) -> Result<String, IoError> {
    let bytes = read_input(path)?;
    String::from_utf8(bytes).map_err(|e| {
        IoError::content(
            path.display().to_string(),
            format!(
                "not UTF-8 text (byte {} is not valid UTF-8); expected a text file",
                e.utf8_error().valid_up_to() + 1
            ),
        )
    })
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
