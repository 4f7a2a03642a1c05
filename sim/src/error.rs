//! The simulator's one error type. Range checks are the model crate's
//! (`model::limits`), so an out-of-range value reaches the user as
//! [`Error::Model`] with the workspace's one message format,
//! `field = value is out of range: allowed [lo, hi]`.

use thiserror::Error;

/// Everything that stops a simulation before it runs: a file that cannot be
/// read, a scenario that cannot be parsed, or a value outside its range.
#[derive(Debug, Error)]
pub enum Error {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A rendered image could not be encoded.
    #[error("{what}: {source}")]
    Encode {
        what: String,
        #[source]
        source: image::ImageError,
    },
    /// The scenario is not valid TOML, has an unknown key or a wrong type
    /// (`file` is the scenario's path when it was read from one).
    #[error("scenario: {}{source}", file_prefix(.file))]
    Parse {
        file: Option<String>,
        #[source]
        source: toml::de::Error,
    },
    /// A scenario could not be written as TOML.
    #[error("scenario: {0}")]
    Serialize(#[source] toml::ser::Error),
    /// Fields that are each valid but impossible together.
    #[error("{field}: {message}")]
    Inconsistent { field: String, message: String },
    /// A field outside its range (the shared range check) or a bad rig (the
    /// model crate's error, passed on unchanged).
    #[error(transparent)]
    Model(#[from] model::Error),
}

fn file_prefix(file: &Option<String>) -> String {
    file.as_ref().map(|f| format!("{f}: ")).unwrap_or_default()
}

impl Error {
    /// An out-of-range error for `field`: the model crate's, so its text is
    /// the one every range check of the workspace gives.
    pub fn invalid(field: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        Error::Model(model::Error::invalid(field, value, allowed))
    }
}
