//! The error type of `stl-dynamics`.

use thiserror::Error;

/// Every error that `stl-dynamics` reports.
#[derive(Debug, Error)]
pub enum DynamicsError {
    /// A reference with no points.
    #[error("the reference trajectory is empty")]
    EmptyReference,
    /// A reference point that is NaN or infinite.
    #[error("the reference trajectory is not finite at step {step}")]
    NonFiniteReference {
        /// The step.
        step: usize,
    },
    /// A map error (generation, BFS).
    #[error(transparent)]
    Maze(#[from] stl_maze::MazeError),
    /// A dataset configuration that cannot be met.
    #[error("dataset configuration: {0}")]
    Config(String),
    /// A dataset file that is not one, or of another format version.
    #[error("not a stl-zero dataset file of version {expected}: {found}")]
    Format {
        /// The version this build reads.
        expected: u32,
        /// What the file holds instead.
        found: String,
    },
    /// A dataset file that ends early or whose records do not add up.
    #[error("dataset file is corrupt or truncated: {0}")]
    Corrupt(String),
    /// Reading or writing a file.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
}
