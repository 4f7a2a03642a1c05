//! The model crate's one error type: what a rig file, a shared range check or
//! a file write can report. `sim` and `pipeline` wrap it unchanged
//! (`#[error(transparent)]`), so its messages reach the user as written here.

use thiserror::Error;

/// A bad value, a bad file or a failed write.
#[derive(Debug, Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The rig file is not valid TOML or does not have the expected fields.
    #[error("rig file: {0}")]
    RigParse(String),
    /// A settings file other than the rig (SPREAD.toml, say) is not valid
    /// TOML or does not have the expected fields; `what` names it.
    #[error("{what}: {message}")]
    Parse { what: String, message: String },
    /// An error in a named file (the rig file a user wrote, say).
    #[error("{path}: {source}")]
    InFile {
        path: String,
        #[source]
        source: Box<Error>,
    },
    /// A field holds a value outside its allowed range.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    InvalidField {
        field: String,
        value: String,
        allowed: String,
    },
}

impl Error {
    /// An out-of-range error for `field`.
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        Error::InvalidField {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}
