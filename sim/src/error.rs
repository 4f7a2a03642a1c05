//! The simulator's one error type.

use thiserror::Error;

/// Everything that stops a simulation before it runs: a file that cannot be
/// read, a scenario that cannot be parsed, or a value outside its range.
#[derive(Debug, Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// The scenario is not valid TOML, has an unknown key or a wrong type.
    #[error("scenario: {0}")]
    Parse(String),
    /// A field holds a value outside its allowed range.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    InvalidField {
        field: String,
        value: String,
        allowed: String,
    },
    /// Fields that are each valid but impossible together.
    #[error("{field}: {message}")]
    Inconsistent { field: String, message: String },
    /// A shared range check or the rig failed (the model crate's error,
    /// passed on unchanged).
    #[error(transparent)]
    Model(#[from] model::Error),
    /// The camera or the rig it implies is unusable.
    #[error("camera: {0}")]
    Camera(String),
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

/// Checks `lo <= value <= hi` and finiteness.
pub fn check_closed(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(Error::invalid(field, value, format!("[{lo}, {hi}]")))
    }
}

/// Checks `lo < value <= hi` and finiteness.
pub fn check_left_open(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    if value.is_finite() && value > lo && value <= hi {
        Ok(())
    } else {
        Err(Error::invalid(field, value, format!("({lo}, {hi}]")))
    }
}

/// Checks `lo <= value < hi` and finiteness.
pub fn check_right_open(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), Error> {
    if value.is_finite() && value >= lo && value < hi {
        Ok(())
    } else {
        Err(Error::invalid(field, value, format!("[{lo}, {hi})")))
    }
}
