//! # validate: end-to-end accuracy of the imaging system against ground truth

pub mod checks;
pub mod error;
pub mod matching;
pub mod plots;
pub mod report;
pub mod run;
pub mod stats;
pub mod sweep;

pub use error::Error;
