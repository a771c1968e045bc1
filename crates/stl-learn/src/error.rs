//! The error type of `stl-learn`.

use thiserror::Error;

/// Every error that `stl-learn` reports.
#[derive(Debug, Error)]
pub enum LearnError {
    /// A device name this build does not offer.
    #[error("unknown or disabled device `{0}` (this build offers: {1})")]
    Device(String, String),
    /// A model record that cannot be read (missing, corrupt, wrong tensors).
    #[error("model record {path}: {reason}")]
    Record {
        /// The record file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// A record whose stored configuration differs from the one asked for.
    #[error("model record {path} was saved with another configuration: {reason}")]
    ConfigMismatch {
        /// The record file.
        path: String,
        /// The difference.
        reason: String,
    },
    /// A generation task that does not fit its map.
    #[error("generation task: {0}")]
    Task(String),
    /// Training data that cannot be used.
    #[error("training data: {0}")]
    Data(String),
    /// Reading or writing a file.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
    /// A JSON side file that does not parse.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}
