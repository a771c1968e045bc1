//! The command line's error: every library error it can meet, and its own for bad arguments
//! and files.

use std::path::PathBuf;

use thiserror::Error;

/// Errors of the `stl-zero` command line.
#[derive(Debug, Error)]
pub enum CliError {
    /// An STL error (evaluation, signal).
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
    /// A dynamics or dataset error.
    #[error(transparent)]
    Dynamics(#[from] stl_dynamics::DynamicsError),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] stl_plan::PlanError),
    /// A closed-loop run could not run.
    #[error(transparent)]
    Simulate(#[from] stl_plan::SimulateError),
    /// Executing a plan failed.
    #[error(transparent)]
    Execute(#[from] stl_plan::ExecuteError),
    /// The planner could not be built (no learned models in this build, or they do not load).
    #[error(transparent)]
    Build(#[from] stl_plan::BuildError),
    /// A pipeline or selector name that does not exist.
    #[error(transparent)]
    UnknownName(#[from] stl_plan::UnknownName),
    /// A learned model's error (training, records, devices).
    #[cfg(feature = "learned")]
    #[error(transparent)]
    Learn(#[from] stl_learn::LearnError),
    /// A command-line value that means nothing.
    #[error("--{flag}: `{value}` {problem}")]
    BadValue {
        /// The flag.
        flag: &'static str,
        /// What was given.
        value: String,
        /// What is wrong with it.
        problem: String,
    },
    /// Model records given to a build without the learned models.
    #[cfg(not(feature = "learned"))]
    #[error("this build has no learned models (feature `learned`): --{0} cannot be used")]
    NoLearnedModels(&'static str),
    /// A suite file of another version.
    #[error("{} is suite version {found}, this build runs version {expected}", path.display())]
    SuiteVersion {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
        /// This build's.
        expected: u32,
    },
    /// A suite folder without suite files.
    #[error("no suite files in {}", .0.display())]
    NoSuite(PathBuf),
    /// An SVG that resvg cannot render.
    #[error("picture: {0}")]
    Picture(String),
    /// Reading or writing a file.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
}
