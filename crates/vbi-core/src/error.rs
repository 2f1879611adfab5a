//! The crate's error type: every fallible operation returns [`Result`].

use std::path::PathBuf;

/// Everything that can go wrong inside vbi-cosim. Converted to an fmi2 status only at the C boundary
/// and to a one-line message only in the CLI.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A physical or numerical parameter is out of range; `field` names it as the user wrote it.
    #[error("invalid parameter `{field}`: {reason}")]
    InvalidParameter { field: String, reason: String },
    /// A scenario or system file could not be read or parsed.
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    /// A solver could not proceed (singular matrix, step size underflow, ...).
    #[error("solver: {0}")]
    Solver(String),
    /// An FMI-level failure (export side or importer side).
    #[error("FMI: {0}")]
    Fmi(String),
    /// I/O with context.
    #[error("{context}: {source}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },
    /// Anything else, already formatted.
    #[error("{0}")]
    Msg(String),
}

/// Crate-wide result alias.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn param(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            field: field.into(),
            reason: reason.into(),
        }
    }
    /// Shorthand for [`Error::Io`].
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            context: context.into(),
            source,
        }
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn check_positive(field: &str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::param(field, format!("must be finite, got {value}")));
    }
    if value <= 0.0 {
        return Err(Error::param(field, format!("must be > 0, got {value}")));
    }
    Ok(())
}

/// Checks that `value` is finite and not negative.
pub fn check_non_negative(field: &str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::param(field, format!("must be finite, got {value}")));
    }
    if value < 0.0 {
        return Err(Error::param(field, format!("must be >= 0, got {value}")));
    }
    Ok(())
}

/// Checks that `value` is finite.
pub fn check_finite(field: &str, value: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::param(field, format!("must be finite, got {value}")));
    }
    Ok(())
}
