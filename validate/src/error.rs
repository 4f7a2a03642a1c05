//! The validation crate's one error type.

use std::path::Path;

use thiserror::Error;

/// Everything that stops a validation run or a sweep.
#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Sim(#[from] sim::Error),
    #[error(transparent)]
    Pipeline(#[from] pipeline::Error),
    #[error(transparent)]
    Model(#[from] model::Error),
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("sweep: {0}")]
    Sweep(String),
    #[error("{0}")]
    Other(String),
}

impl Error {
    pub fn io(path: &Path, e: std::io::Error) -> Self {
        Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}
