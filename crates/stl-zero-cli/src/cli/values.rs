//! The enumerated option values of the command line, one type per flag: `--help` lists the
//! values, and a wrong one is a usage error (exit 2) that names the values it could be.

use clap::ValueEnum;
use stl_dynamics::DynamicsKind;
use stl_plan::{EventTiming, OnRobot, ReplanMode, SimulateOptions};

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
    /// It waits until the robot has left the cell, and while the robot is too close to brake
    /// before it.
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

/// `--mode`: how a run with map events plans.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Replan when the plan fails its check.
    Replan,
    /// Follow the first plan (the baseline).
    NoReplan,
    /// The first plan made on the final map (the upper bound).
    Foresight,
}

impl From<ModeArg> for ReplanMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Replan => ReplanMode::Replan,
            ModeArg::NoReplan => ReplanMode::NoReplan,
            ModeArg::Foresight => ReplanMode::Foresight,
        }
    }
}

impl ModeArg {
    /// The simulation options of this mode.
    pub fn options(self, on_robot: OnRobot, event_timing: EventTiming) -> SimulateOptions {
        SimulateOptions {
            mode: self.into(),
            on_robot,
            event_timing,
            ..SimulateOptions::default()
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ModeArg::Replan => "replan",
            ModeArg::NoReplan => "no-replan",
            ModeArg::Foresight => "foresight",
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

/// `--pipeline`: the planner's named composition of parts ([`stl_plan::Pipeline`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PipelineArg {
    /// BFS travel times and the geometric generator: no learned parts.
    Plain,
    /// The paper's pipeline with the default models: the time predictor (BFS estimates behind
    /// it) and the Transformer (the geometric generator behind it).
    Learned,
    /// BFS travel times, the Transformer with the geometric generator behind it.
    LearnedBfs,
    /// Learned travel times and the Transformer alone (whole trajectories, then leg by leg).
    Transformer,
    /// BFS travel times and the Transformer alone.
    TransformerBfs,
}

impl Default for PipelineArg {
    /// The library's default pipeline: `learned` where this build has the learned models.
    fn default() -> Self {
        stl_plan::Pipeline::default().into()
    }
}

impl From<PipelineArg> for stl_plan::Pipeline {
    fn from(p: PipelineArg) -> Self {
        use stl_plan::Pipeline;
        match p {
            PipelineArg::Plain => Pipeline::Plain,
            PipelineArg::Learned => Pipeline::Learned,
            PipelineArg::LearnedBfs => Pipeline::LearnedBfs,
            PipelineArg::Transformer => Pipeline::Transformer,
            PipelineArg::TransformerBfs => Pipeline::TransformerBfs,
        }
    }
}

impl From<stl_plan::Pipeline> for PipelineArg {
    fn from(p: stl_plan::Pipeline) -> Self {
        use stl_plan::Pipeline;
        match p {
            Pipeline::Plain => PipelineArg::Plain,
            Pipeline::Learned => PipelineArg::Learned,
            Pipeline::LearnedBfs => PipelineArg::LearnedBfs,
            Pipeline::Transformer => PipelineArg::Transformer,
            Pipeline::TransformerBfs => PipelineArg::TransformerBfs,
        }
    }
}

impl std::fmt::Display for PipelineArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        stl_plan::Pipeline::from(*self).fmt(f)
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

/// A positive, finite number of seconds (`--dt`, `--time-budget`).
pub fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{text}` is not a positive number of seconds")),
    }
}

/// [`positive_seconds`] as a duration.
pub fn seconds_duration(text: &str) -> Result<std::time::Duration, String> {
    positive_seconds(text).map(std::time::Duration::from_secs_f64)
}

#[cfg(test)]
mod tests {
    use super::*;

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
