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
    /// A team could not be planned (or its file asks for what cannot be).
    #[error(transparent)]
    Team(#[from] stl_plan::TeamError),
    /// A team task (team formula, exclusive regions) could not be planned.
    #[error(transparent)]
    TeamTask(#[from] stl_plan::TeamTaskError),
    /// A team's run on a changing map could not run.
    #[error(transparent)]
    TeamSimulate(#[from] stl_plan::TeamSimulateError),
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
    /// A file that cannot be read or written, by name.
    #[error("{}: {source}", file.display())]
    File {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A settings file (`--config`) that does not parse or sets what cannot be, by name.
    #[error("{}: {problem}", file.display())]
    Settings {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A JSON file that does not describe what it should, by name.
    #[error("{}: JSON: {source}", file.display())]
    JsonFile {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        source: serde_json::Error,
    },
    /// A map or regions file whose content the map refuses, by name.
    #[error("{}: {source}", file.display())]
    MapFile {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        source: stl_maze::MazeError,
    },
    /// A ROS map_server map that does not load.
    #[error(transparent)]
    RosMap(#[from] stl_maze::RosMapError),
    /// A formula that does not parse, shown with a caret under the offending part.
    #[error("{source}\n{}", source.caret(text))]
    Formula {
        /// The formula as given.
        text: String,
        /// Where and why it does not parse.
        source: stl_core::ParseError,
    },
}

/// The exit status of `stl-zero`: what a script reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The specification is met (or the command did what it was asked).
    Met = 0,
    /// An error: a file that does not read, a map or model that does not load.
    Error = 1,
    /// A usage error: an option or value that means nothing (clap's own errors exit 2 too).
    Usage = 2,
    /// No plan exists: no branch of the formula gave a valid plan.
    NoPlan = 3,
    /// A plan exists, but the executed run fails: it collides, or the verdict is NOT MET.
    NotMet = 4,
}

impl CliError {
    /// The exit status this error ends the program with.
    pub fn exit(&self) -> Exit {
        match self {
            CliError::BadValue { .. } | CliError::UnknownName(_) | CliError::Formula { .. } => {
                Exit::Usage
            }
            CliError::Parse(_) => Exit::Usage,
            #[cfg(not(feature = "learned"))]
            CliError::NoLearnedModels(_) => Exit::Usage,
            CliError::Plan(stl_plan::PlanError::NoPlan { .. }) => Exit::NoPlan,
            CliError::Team(
                stl_plan::TeamError::NoOrder { .. }
                | stl_plan::TeamError::Robot {
                    error: stl_plan::PlanError::NoPlan { .. },
                    ..
                },
            ) => Exit::NoPlan,
            CliError::TeamTask(stl_plan::TeamTaskError::NoPlan(_)) => Exit::NoPlan,
            CliError::TeamSimulate(stl_plan::TeamSimulateError::Plan(
                stl_plan::TeamError::NoOrder { .. }
                | stl_plan::TeamError::Robot {
                    error: stl_plan::PlanError::NoPlan { .. },
                    ..
                },
            )) => Exit::NoPlan,
            CliError::Simulate(stl_plan::SimulateError::Plan(stl_plan::PlanError::NoPlan {
                ..
            })) => Exit::NoPlan,
            _ => Exit::Error,
        }
    }
}

/// Parses a formula given on the command line; an error shows where it went wrong.
pub fn parse_formula(text: &str) -> Result<stl_core::Formula, CliError> {
    parse_formula_with(text, &stl_core::ParseOptions::default())
}

/// [`parse_formula`] with its bounds read as `options` says (seconds at a sampling period).
pub fn parse_formula_with(
    text: &str,
    options: &stl_core::ParseOptions,
) -> Result<stl_core::Formula, CliError> {
    stl_core::parse_with(text, options).map_err(|source| CliError::Formula {
        text: text.to_string(),
        source,
    })
}
