//! # stl-plan
//!
//! The zero-shot STL planner of stl-zero (the paper's Sec. V-D): parse, positive normal form,
//! DNF, rank the branches (the [`BranchSelector`](stl_branch::BranchSelector) seam), decompose
//! the chosen branch into timed sub-tasks, schedule them (the [`TravelTime`] seam), generate a
//! nominal trajectory (the [`TrajectoryGenerator`] seam) and check it (collision-free, positive
//! robustness of the original formula), with fallbacks to a second generator and to the next
//! branch. The planner never sees the dynamics: [`execute`] runs a plan on a [`Robot`] (a
//! built-in [`Vehicle`](stl_dynamics::Vehicle) or a model and tracker of the user's own) and
//! [`score`] judges the executed trajectory.
//!
//! Planners are built from a named [`Pipeline`] or part by part with [`PlannerBuilder`]:
//!
//! ```
//! use stl_maze::Maze;
//! use stl_plan::{Pipeline, Planner};
//! let maze = Maze::from_text("#######\n#A....#\n#.###.#\n#....B#\n#######", 12.0).unwrap();
//! let planner = Planner::for_pipeline(Pipeline::Plain).unwrap();
//! let plan = planner.plan_text(&maze, [66.0, 42.0], "F[0,60] (in(A) | in(B))").unwrap();
//! assert!(plan.nominal_robustness > 0.0);
//! assert_eq!(plan.branch.to_string(), "F[0,60] in(B)"); // B is the start's own corner
//! assert_eq!(plan.parts.generator, "geometric");
//! ```
//!
//! Schedules give each leg a [`LegTime`] range `[fast, typical]` and hurry legs only as much as
//! the windows need, within [`PlannerConfig::speed_bound`]. On a map that changes while the
//! robot drives, [`Executor`] (or [`simulate`]) replans at each [`MapEvent`](stl_maze::MapEvent)
//! whose change breaks the plan, for what the formula still asks
//! ([`progress`](stl_core::progress)), from the robot's position, step and velocity.
//!
//! Feature `learned` adds the burn models of `stl-learn` behind the seams
//! ([`LearnedTravelTime`], [`LearnedGenerator`]) and the paper's pipeline with the committed
//! models ([`Planner::paper`], embedded from this package's `models/`).

#![warn(missing_docs)]

mod builder;
mod chaining;
mod error;
mod execute;
mod generator_config;
#[cfg(feature = "learned")]
mod learned;
mod outcome;
mod pipeline;
mod planner;
mod retime;
mod schedule;
mod seams;
mod serde_text;
mod signal;
mod simulate;
mod team;
mod time_shift;
mod tuning;

pub use builder::PlannerBuilder;
pub use chaining::Chaining;
pub use error::{BuildError, ExecuteError, GenerationError, PlanError, ScheduleError, Shortfall};
pub use execute::{Execution, Robot, Tracked, execute, score, score_formula};
pub use generator_config::{
    LearnedGeneratorConfig, LegwiseRollout, PostConfig, RolloutConfig, SettingError, Timing,
    WholeRollout,
};
#[cfg(feature = "learned")]
pub use learned::{
    LearnedGenerator, LearnedModels, LearnedTravelTime, PostProcess, cut_loops, eager_visits,
    fit_to_length, keep_clear, request_task, smooth, smooth_and_retime,
};
pub use outcome::{Attempt, AttemptOutcome, RejectReason, Rejection};
pub use pipeline::{Pipeline, PipelineSettings, SelectorKind, UnknownName};
pub use planner::{FallbackTimes, PipelineParts, Plan, Planner, PlannerConfig, StageTimings};
pub use retime::{TimedLeg, retime_legs, retime_to_schedule};
pub use schedule::{Hurry, Schedule, ScheduleOptions, TravelOverrides, schedule};
pub use seams::{
    AvoidWindow, BfsTravelTime, Generated, GenerationRequest, GeometricGenerator,
    GeometricTravelTime, LegTime, TrajectoryGenerator, TravelTime, Visit, bfs_path_length,
    bfs_path_lengths,
};
pub use signal::{needs_clearance, trajectory_signal, trajectory_signal_on};
pub use simulate::{
    AppliedEvent, EventTiming, Executor, OnRobot, OtherRobots, Replan, ReplanMode, ReplanReason,
    ReplanResult, SimulateError, SimulateOptions, Simulation, SimulationOutcome, StopReason,
    satisfied_on_changing_map, simulate,
};
pub use team::{
    Assignment, ClosestApproach, Conflict, Reservations, Separated, SpaceTimeGenerator, TeamConfig,
    TeamError, TeamExecution, TeamMember, TeamPlan, TeamPlanner, TeamSimulateError, TeamSimulation,
    TeamTask, TeamTaskError, TeamTaskPlan, closest_approach, simulate_team,
};
pub use time_shift::time_shifted;
pub use tuning::*;
