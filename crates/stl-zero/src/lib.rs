//! # stl-zero
//!
//! Zero-shot Signal Temporal Logic planning on variable maps. This crate is the facade: it
//! re-exports the lower crates and hosts the `stl-zero` command line.

#![warn(missing_docs)]

pub mod bench;
mod error;
mod map_file;
pub mod planner;
mod signal_csv;
pub mod suite;
pub mod svg;

pub use error::ZeroError;
pub use map_file::load_map;
pub use planner::{Execution, Plan, PlanError, Planner, PlannerConfig, execute};
pub use signal_csv::read_signal_csv;
pub use stl_branch as branch;
pub use stl_core as core;
pub use stl_dynamics as dynamics;
pub use stl_maze as maze;
