//! The validation crate's one error type.

use std::path::Path;

use thiserror::Error;

/// A boxed cause, for the parsers and serialisers whose error types differ
/// (TOML, JSON) but are only ever reported.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// Everything that stops a validation run or a sweep. Each variant keeps
/// the error it came from as its source.
#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Sim(#[from] sim::Error),
    #[error(transparent)]
    Pipeline(#[from] pipeline::Error),
    /// A range check (`model::limits`) or an atomic write (`model::io`).
    #[error(transparent)]
    Model(#[from] model::Error),
    /// A file that could not be read.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A sweep file, base scenario, case record or manifest that does not
    /// parse; `what` names it.
    #[error("sweep: {what}: {source}")]
    SweepParse {
        what: String,
        #[source]
        source: Cause,
    },
    /// A sweep value that could not be written as TOML or JSON.
    #[error("sweep: {0}")]
    SweepWrite(#[source] Cause),
    /// A sweep file whose content is refused (no axis, a bad axis, too many
    /// cases, a shard outside the grid, parts of different sweeps).
    #[error("sweep: {0}")]
    Sweep(String),
    /// A report value that could not be serialised.
    #[error("{0}")]
    Report(#[source] Cause),
    /// A budget file that does not parse.
    #[error("budget file: {0}")]
    BudgetParse(#[source] Cause),
    /// A budget whose content is refused (an unknown quantity, a rig the
    /// perturbation makes invalid, a journal of another budget).
    #[error("budget: {0}")]
    Budget(String),
    /// A plot that could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
}

impl Error {
    /// A failed read of `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.display().to_string(),
            source,
        }
    }

    /// A sweep input named `what` that does not parse.
    pub fn sweep_parse(what: impl std::fmt::Display, source: impl Into<Cause>) -> Self {
        Error::SweepParse {
            what: what.to_string(),
            source: source.into(),
        }
    }

    /// A sweep output that could not be written as text.
    pub fn sweep_write(source: impl Into<Cause>) -> Self {
        Error::SweepWrite(source.into())
    }
}
