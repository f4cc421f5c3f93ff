//! Typed errors of the core. Every variant names what was wrong and what was expected, so
//! that the I/O layer only has to add the file and field it came from.

use thiserror::Error;

/// Errors raised when building core objects from user data.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A look-up table axis or value set is unusable.
    #[error("{what}: {problem}")]
    Table { what: String, problem: String },
    /// A signal name does not follow `Component_Description_Unit`.
    #[error("signal name `{name}`: {problem}")]
    SignalName { name: String, problem: String },
    /// A signal was registered twice (each signal has exactly one writer).
    #[error("signal `{name}` already has the writer `{existing}`; `{new}` cannot also write it")]
    DuplicateWriter {
        name: String,
        existing: String,
        new: String,
    },
    /// A signal named by the user does not exist.
    #[error("unknown signal `{name}`{hint}")]
    UnknownSignal { name: String, hint: String },
    /// A parameter is outside its valid range.
    #[error("{field} = {value}: expected {expected}")]
    Param {
        field: String,
        value: String,
        expected: String,
    },
}

impl CoreError {
    /// Shorthand for a parameter range error.
    pub fn param(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        CoreError::Param {
            field: field.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}
