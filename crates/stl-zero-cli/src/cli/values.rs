//! The enumerated option values of the command line, one type per flag: `--help` lists the
//! values, and a wrong one is a usage error (exit 2) that names the values it could be.

use clap::ValueEnum;
use stl_bench::suite::Split;
use stl_dynamics::DynamicsKind;
use stl_plan::{EventTiming, OnRobot, SimulateOptions};

/// `--dynamics`: the motion model that executes the plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DynamicsArg {
    /// The double integrator.
    #[value(alias = "double-integrator")]
    Di,
    /// The unicycle.
    #[value(alias = "unicycle")]
    Uni,
}

impl From<DynamicsArg> for DynamicsKind {
    fn from(d: DynamicsArg) -> Self {
        match d {
            DynamicsArg::Di => DynamicsKind::DoubleIntegrator,
            DynamicsArg::Uni => DynamicsKind::Unicycle,
        }
    }
}

/// `bench --dynamics`: one motion model, or each in turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DynamicsChoice {
    /// The double integrator.
    Di,
    /// The unicycle.
    Uni,
    /// Both.
    All,
}

impl DynamicsChoice {
    /// The models this choice names.
    pub fn kinds(self) -> Vec<DynamicsKind> {
        match self {
            DynamicsChoice::Di => vec![DynamicsKind::DoubleIntegrator],
            DynamicsChoice::Uni => vec![DynamicsKind::Unicycle],
            DynamicsChoice::All => DynamicsKind::ALL.to_vec(),
        }
    }
}

/// `--on-robot`: an event that would block the robot's own cell at its step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OnRobotArg {
    /// Refused: the run fails.
    Refuse,
    /// It waits until the robot has left the cell.
    Wait,
}

impl From<OnRobotArg> for OnRobot {
    fn from(o: OnRobotArg) -> Self {
        match o {
            OnRobotArg::Refuse => OnRobot::Refuse,
            OnRobotArg::Wait => OnRobot::Wait,
        }
    }
}

/// `--event-timing`: when an event with a trigger cell comes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EventTimingArg {
    /// When the robot reaches the trigger cell, at the event's step at the latest.
    Progress,
    /// At the event's step, whatever the robot does.
    Step,
}

impl From<EventTimingArg> for EventTiming {
    fn from(e: EventTimingArg) -> Self {
        match e {
            EventTimingArg::Progress => EventTiming::Progress,
            EventTimingArg::Step => EventTiming::Step,
        }
    }
}

/// `bench --mode`: how a run with map events plans.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ReplanMode {
    /// Replan when the plan fails its check.
    Replan,
    /// Follow the first plan (the baseline).
    NoReplan,
    /// The first plan made on the final map (the upper bound).
    Foresight,
}

impl ReplanMode {
    /// The simulation options of this mode.
    pub fn options(self, on_robot: OnRobot, event_timing: EventTiming) -> SimulateOptions {
        let base = SimulateOptions {
            on_robot,
            event_timing,
            ..SimulateOptions::default()
        };
        match self {
            ReplanMode::Replan => base,
            ReplanMode::NoReplan => SimulateOptions {
                replan: false,
                ..base
            },
            ReplanMode::Foresight => SimulateOptions {
                foresight: true,
                ..base
            },
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ReplanMode::Replan => "replan",
            ReplanMode::NoReplan => "no-replan",
            ReplanMode::Foresight => "foresight",
        }
    }
}

/// `suite --split`: which demonstration calibrates the windows, on which maps
/// ([`Split`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    /// The nominal cruise.
    Standard,
    /// The speed bound.
    Tight,
    /// The nominal cruise with 1 to 3 cells closing on the demonstration's path (M and L).
    Dynamic,
    /// Rooms with doors, a map family the models never saw (9x9, 13x13, 17x17).
    Rooms,
    /// Braided mazes of 21x21, 31x31, 41x41.
    Large,
    /// Recurrence, patrol and response tasks on the standard maps.
    Patterns,
    /// The same on the large maps.
    PatternsLarge,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Standard => Split::Standard,
            SplitArg::Tight => Split::Tight,
            SplitArg::Dynamic => Split::Dynamic,
            SplitArg::Rooms => Split::Rooms,
            SplitArg::Large => Split::Large,
            SplitArg::Patterns => Split::Patterns,
            SplitArg::PatternsLarge => Split::PatternsLarge,
        }
    }
}

/// `--device`: the burn backend that trains or evaluates a model.
#[cfg(feature = "learned")]
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DeviceArg {
    /// burn's flex backend (the default).
    Flex,
    /// burn's ndarray backend.
    Ndarray,
}

#[cfg(feature = "learned")]
impl DeviceArg {
    /// The backend's name, as `stl_learn::device` takes it.
    pub fn name(self) -> &'static str {
        match self {
            DeviceArg::Flex => "flex",
            DeviceArg::Ndarray => "ndarray",
        }
    }
}

#[cfg(feature = "learned")]
impl std::fmt::Display for DeviceArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `bench --selector`: one branch selector, or each in turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SelectorChoice {
    /// The paper's heuristic.
    Heuristic,
    /// The seeded, unguided baseline.
    Random,
    /// Both.
    All,
}

impl SelectorChoice {
    /// The selectors this choice names.
    pub fn kinds(self) -> Vec<stl_plan::SelectorKind> {
        match self {
            SelectorChoice::Heuristic => vec![stl_plan::SelectorKind::Heuristic],
            SelectorChoice::Random => vec![stl_plan::SelectorKind::Random],
            SelectorChoice::All => stl_plan::SelectorKind::ALL.to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_split_has_a_value_named_as_the_suite_names_it() {
        for v in SplitArg::value_variants() {
            let name = v.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Split::from(*v).name(), name);
        }
        assert_eq!(SplitArg::value_variants().len(), Split::ALL.len());
    }

    #[test]
    fn dynamics_take_their_long_names_too() {
        assert_eq!(
            DynamicsArg::from_str("unicycle", false),
            Ok(DynamicsArg::Uni)
        );
        assert_eq!(
            DynamicsKind::from(DynamicsArg::Di),
            DynamicsKind::DoubleIntegrator
        );
    }
}
