//! Several robots on one map: prioritised planning with space-time reservations
//! ([`TeamPlanner`]), the generators that keep the separation ([`SpaceTimeGenerator`],
//! [`Separated`]), what a team does together ([`TeamTask`]) and the team's simulation on a
//! changing map ([`simulate_team`]).

mod blocked;
mod plan;
mod reservations;
mod separated;
mod simulate;
mod space_time;
mod task;

pub use plan::{TeamConfig, TeamError, TeamExecution, TeamMember, TeamPlan, TeamPlanner};
pub use reservations::{ClosestApproach, Conflict, Reservations, closest_approach};
pub use separated::Separated;
pub use simulate::{TeamSimulateError, TeamSimulation, simulate_team};
pub use space_time::SpaceTimeGenerator;
pub use task::{Assignment, TeamTask, TeamTaskError, TeamTaskPlan};
