//! The error type of the facade crate.

use thiserror::Error;

/// Errors of the planner facade and its file formats.
#[derive(Debug, Error)]
pub enum ZeroError {
    /// An STL error (parse, evaluation, signal).
    #[error(transparent)]
    Stl(#[from] stl_core::StlError),
    /// A formula text that does not parse.
    #[error(transparent)]
    Parse(#[from] stl_core::ParseError),
    /// A CSV signal file that is malformed; `line` is 1-based, the header is line 1.
    #[error("CSV line {line}: {reason}")]
    Csv {
        /// Line of the file.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A JSON file that does not describe what it should.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A map error.
    #[error(transparent)]
    Maze(#[from] stl_maze::MazeError),
    /// A branch, DNF or decomposition error.
    #[error(transparent)]
    Branch(#[from] stl_branch::BranchError),
    /// A dynamics or dataset error.
    #[error(transparent)]
    Dynamics(#[from] stl_dynamics::DynamicsError),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] crate::planner::PlanError),
    /// A bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// Reading or writing a file.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
}
