//! The crate's one error type.

use thiserror::Error;

/// A tray row or a working width that cannot be used.
#[derive(Debug, Error)]
pub enum Error {
    /// A value outside its allowed range, or inconsistent with the row.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    InvalidField {
        field: String,
        value: String,
        allowed: String,
    },
}

impl Error {
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        Error::InvalidField {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}
