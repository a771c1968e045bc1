//! The planner's errors: planning ([`PlanError`]), execution ([`ExecuteError`]), building a
//! planner ([`BuildError`]), and the seams' own ([`ScheduleError`], [`GenerationError`]).

use serde::{Deserialize, Serialize};
use stl_branch::BranchError;
use stl_core::{Interval, ParseError, StlError};
use stl_dynamics::DynamicsError;
use thiserror::Error;

use crate::outcome::Attempt;
use crate::pipeline::Pipeline;

/// Why planning failed. Execution has its own error, [`ExecuteError`].
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PlanError {
    /// The formula text does not parse.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// The start lies outside the map.
    #[error("start ({}, {}) lies outside the map", .0[0], .0[1])]
    StartOutside([f64; 2]),
    /// The start lies in an obstacle cell.
    #[error("start ({}, {}) lies in an obstacle cell", .0[0], .0[1])]
    StartBlocked([f64; 2]),
    /// The formula's horizon exceeds the planner's limit.
    #[error("the formula's horizon {horizon} exceeds the limit of {limit} steps")]
    HorizonTooLong {
        /// The formula's horizon.
        horizon: usize,
        /// The limit.
        limit: usize,
    },
    /// The formula names a region that the map does not have.
    #[error("unknown region `{0}`")]
    UnknownRegion(String),
    /// DNF (too many branches) or ranking (every branch needs an unreachable region).
    #[error(transparent)]
    Branch(BranchError),
    /// The formula cannot be evaluated on the map's trajectories (a missing component, say).
    #[error(transparent)]
    Stl(StlError),
    /// Every branch tried failed; each attempt says why.
    #[error("no branch gave a valid plan ({} tried): {}", attempts.len(), attempts.iter().map(|a| format!("[{}] {}", a.branch, a.outcome)).collect::<Vec<_>>().join("; "))]
    NoPlan {
        /// The branches tried, then the ones ruled out.
        attempts: Vec<Attempt>,
    },
}

impl From<StlError> for PlanError {
    fn from(e: StlError) -> Self {
        match e {
            StlError::UnknownRegion(r) => PlanError::UnknownRegion(r),
            StlError::Parse(p) => PlanError::Parse(p),
            e => PlanError::Stl(e),
        }
    }
}

impl From<BranchError> for PlanError {
    fn from(e: BranchError) -> Self {
        match e {
            BranchError::UnknownRegion(r) => PlanError::UnknownRegion(r),
            e => PlanError::Branch(e),
        }
    }
}

/// Why executing or scoring a plan failed.
#[derive(Debug, Error)]
pub enum ExecuteError {
    /// The robot could not run the nominal trajectory.
    #[error("execution failed: {0}")]
    Dynamics(#[from] DynamicsError),
    /// The robot's executed trajectory has no points.
    #[error("the executed trajectory is empty")]
    EmptyTrajectory,
    /// The formula cannot be evaluated on the executed trajectory.
    #[error(transparent)]
    Stl(#[from] StlError),
}

/// Why a planner could not be built.
#[derive(Debug, Error)]
pub enum BuildError {
    /// The pipeline needs the learned models, and this build has no `learned` feature.
    #[error("pipeline `{0}` needs the learned models, and this build has none (feature `learned`)")]
    LearnedUnavailable(Pipeline),
    /// A learned model did not load.
    #[cfg(feature = "learned")]
    #[error("the {what} did not load: {source}")]
    Model {
        /// Which model.
        what: &'static str,
        /// The loader's error.
        source: stl_learn::LearnError,
    },
}

/// How much time the first visit that cannot be made on time is short of.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shortfall {
    /// The visit's number in the tried order (0 is the first).
    pub visit: usize,
    /// Its region.
    pub region: String,
    /// The absolute steps in which the visit must arrive (a reach: its window; a stay: at the
    /// latest by the stay's start).
    pub window: Interval,
    /// The soonest arrival the travel estimates allow.
    pub earliest: usize,
}

impl Shortfall {
    /// Steps missing: how late the soonest arrival is.
    pub fn missing(&self) -> usize {
        self.earliest.saturating_sub(self.window.end())
    }
}

impl std::fmt::Display for Shortfall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "visit {} ({}) can arrive at step {} at the soonest, {} steps after its window {} closes",
            self.visit + 1,
            self.region,
            self.earliest,
            self.missing(),
            self.window
        )
    }
}

/// Why no schedule exists for a decomposition.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ScheduleError {
    /// A sub-task names a region that the map does not have.
    #[error("unknown region `{region}`")]
    UnknownRegion {
        /// The region.
        region: String,
    },
    /// A sequence step whose parent is not a visit (an avoid task, say).
    #[error("sub-task {task} depends on a sub-task that is not a visit")]
    DetachedStep {
        /// The step's sub-task id.
        task: usize,
    },
    /// A visit's region is unreachable from where the visit before it ends.
    #[error("{region} is unreachable")]
    Unreachable {
        /// The region.
        region: String,
    },
    /// The windows leave too little time for the travel between visits.
    #[error("the windows leave too little time for the travel between visits{}", match shortfall { Some(s) => format!(": {s}"), None => String::new() })]
    TooLittleTime {
        /// The first visit found short of time, where a forward pass over the order finds one
        /// (constraints that reach backwards, such as a later stay, can make an order fail
        /// without one visit being late on its own).
        shortfall: Option<Shortfall>,
    },
    /// An `in(R) U ...` visit that is not the first of the order.
    #[error("an in(R) until must be the first visit")]
    CorridorNotFirst,
    /// A sequence step ordered before its parent.
    #[error("a sequence step before its parent")]
    StepBeforeParent,
    /// Fixing the times one by one met a contradiction (a bug if it ever shows).
    #[error("inconsistent schedule")]
    Inconsistent,
}

/// Why a generator made no trajectory.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GenerationError {
    /// A visit's position or target lies outside the map.
    #[error("visit {}: outside the map", .visit + 1)]
    OutsideMap {
        /// The visit (0 is the first).
        visit: usize,
    },
    /// No route to a visit's region on the map as the leg sees it (obstacles, active avoid
    /// regions, the corridor).
    #[error("no route to {region} for visit {}", .visit + 1)]
    NoRoute {
        /// The region.
        region: String,
        /// The visit (0 is the first).
        visit: usize,
    },
    /// A request names a region that the map does not have.
    #[error("unknown region `{region}`")]
    UnknownRegion {
        /// The region.
        region: String,
    },
    /// More sub-tasks than the model takes.
    #[error("{count} sub-tasks, the model takes at most {max}")]
    TooManySubTasks {
        /// Sub-tasks of the request.
        count: usize,
        /// The model's limit.
        max: usize,
    },
    /// The request does not make a valid task for the model.
    #[error("invalid task: {reason}")]
    InvalidTask {
        /// What the model's validation said.
        reason: String,
    },
    /// The generator returned no candidate.
    #[error("no trajectory")]
    Empty,
    /// The plan's time budget ran out before the generator had a trajectory
    /// ([`crate::PlannerConfig::time_budget`]).
    #[error("the plan's time budget is spent")]
    TimeBudgetSpent,
    /// The draw needed more model tokens than its budget
    /// ([`crate::LearnedGeneratorConfig::tokens_per_step`]).
    #[error("the draw needed more than its {budget} model tokens")]
    TokenBudgetSpent {
        /// The budget.
        budget: u64,
    },
    /// Every trajectory came closer to another robot than the team's separation
    /// ([`crate::Reservations`]).
    #[error("robot {robot} is within {distance:.2} m at step {step}")]
    TooClose {
        /// The other robot's index in the team.
        robot: usize,
        /// The first step too close.
        step: usize,
        /// The distance then, metres.
        distance: f64,
    },
    /// A user generator's own reason.
    #[error("{reason}")]
    Custom {
        /// What went wrong.
        reason: String,
    },
}
