//! # stl-zero
//!
//! Zero-shot Signal Temporal Logic planning on variable maps. This crate is the facade: it
//! only re-exports the workspace's crates, so that one dependency brings the planner and what
//! it is built from. The command line is the `stl-zero-cli` package.
//!
//! ```
//! use stl_zero::{Maze, Pipeline, Planner, Vehicle, DynamicsKind};
//! let maze = Maze::from_text("#######\n#A....#\n#.###.#\n#....B#\n#######", 12.0).unwrap();
//! let planner = Planner::for_pipeline(Pipeline::Plain).unwrap();
//! let plan = planner.plan_text(&maze, [66.0, 42.0], "F[0,60] (in(A) | in(B))").unwrap();
//! let run = planner.execute(&plan, &maze, &Vehicle::new(DynamicsKind::Unicycle)).unwrap();
//! assert!(run.success);
//! ```
//!
//! Features: `learned` (default) adds the burn models ([`learn`], [`Planner::paper`]);
//! `proptest` adds random formulas and signals with `check_equivalent` and
//! `check_strengthening` ([`core::strategies`]); `bench` adds the benchmark suite ([`bench`]).

pub use stl_branch as branch;
pub use stl_core as core;
pub use stl_dynamics as dynamics;
pub use stl_maze as maze;
pub use stl_plan as plan;

#[cfg(feature = "bench")]
pub use stl_bench as bench;
#[cfg(feature = "learned")]
pub use stl_learn as learn;

pub use stl_core::{Formula, Monitor, MonitorOptions, Signal, parse};
pub use stl_dynamics::{Dynamics, DynamicsKind, Tracker, Vehicle};
pub use stl_maze::Maze;
pub use stl_plan::{
    Attempt, AttemptOutcome, Execution, Pipeline, Plan, PlanError, Planner, PlannerBuilder, Robot,
    SelectorKind, Tracked, TrajectoryGenerator, TravelTime, execute, score,
};
