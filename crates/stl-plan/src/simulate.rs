//! Closed-loop execution on a map that changes while the robot drives: at each map event the
//! rest of the nominal trajectory is checked against the new map (collision, and whether the
//! formula can still be met along it) and, when the check fails, the planner plans again from
//! the robot's executed position and step for what the formula still asks
//! ([`stl_core::progress`] through the executed prefix, each stretch with the map it had).
//!
//! Success is judged on the whole executed trajectory against the original formula, every
//! step with the map as it was at that step.

use std::time::Instant;

use serde::{Serialize, Serializer};
use stl_core::{Formula, Monitor, MonitorOptions, Signal, StlError, progress};
use stl_dynamics::DynamicsError;
use stl_maze::{Cell, MapChange, MapEvent, MapEvents, Maze, MazeError};
use thiserror::Error;

use crate::error::PlanError;
use crate::execute::Robot;
use crate::planner::{HeldMargin, Planner};
use crate::signal::{needs_clearance, trajectory_signal_on};
use crate::team::Conflict;
use crate::time_shift::{failing_shift, time_shifted};
use crate::tuning::NOMINAL_ACCEL;

/// Settings of a simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct SimulateOptions {
    /// Replans allowed in one run; later events are applied without replanning.
    pub max_replans: usize,
    /// How the run plans when the map changes ([`ReplanMode::Replan`] by default).
    pub mode: ReplanMode,
    /// What to do with an event that would block the cell the robot stands in at its step.
    pub on_robot: OnRobot,
    /// Whether events with a trigger cell come when the robot reaches it.
    pub event_timing: EventTiming,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            max_replans: 16,
            mode: ReplanMode::Replan,
            on_robot: OnRobot::Refuse,
            event_timing: EventTiming::Progress,
        }
    }
}

/// How a run plans when the map changes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplanMode {
    /// Replan at every event whose check fails.
    #[default]
    Replan,
    /// Follow the first plan whatever happens: the no-replanning baseline.
    NoReplan,
    /// Make the first plan on the map as it will be after the last event and follow it (the
    /// planner is told the future: the upper bound a replanning robot is compared with).
    Foresight,
}

/// When a map event with a trigger cell ([`MapEvent::trigger`]) takes effect.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventTiming {
    /// At the first step before its own at which the robot stands in the trigger cell (no
    /// earlier than the event before it), else at its step: the event keeps to the robot's
    /// progress, so a robot that drives the scripted way faster meets it where the script's
    /// robot did.
    #[default]
    Progress,
    /// At its step, triggers ignored: the script's clock alone.
    Step,
}

/// What a run does with a map event that would block the cell the robot stands in at the
/// event's step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OnRobot {
    /// Refuse it with [`SimulateError::EventOnRobot`]: the event source should have known
    /// where the robot is.
    #[default]
    Refuse,
    /// Hold it back until the robot has left every cell it blocks and its step into the
    /// event's step crosses none of them, and while the robot, reacting to it, would still run
    /// into one closer than it can stop (an obstacle cannot appear where the robot is; a door
    /// waits for the robot to pass, and does not close in front of a robot too close to brake;
    /// the motion into a step is judged on that step's map, [`Simulation::collision`]): it
    /// takes effect at the first such step, and events after it wait behind it. Events
    /// scripted against one robot's timing (a benchmark's, drawn along its demonstration) stay
    /// meaningful for a robot that drives the same path earlier. A robot that never leaves is
    /// still refused.
    Wait,
}

/// Why the rest of the nominal trajectory failed its check after an event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReplanReason {
    /// It crosses a blocked cell at this step.
    Collision {
        /// The step.
        step: usize,
    },
    /// Followed to its end it no longer meets the formula (a moved target, a closed branch).
    FormulaAtRisk,
    /// It still meets the formula, but no longer with the margin it was accepted with
    /// ([`crate::PlannerConfig::primary_margin`]): robustness or clearance from the obstacles
    /// at or below it. A replan that finds nothing keeps the old plan.
    ThinMargin {
        /// Robustness of what the formula still asks, along the rest of the plan.
        robustness: f64,
        /// The rest of the plan's least distance from the obstacles, metres.
        clearance: f64,
        /// The margin, metres.
        margin: f64,
    },
    /// It still meets the formula, but no longer with the time margin it was accepted with
    /// ([`crate::PlannerConfig::primary_time_margin`]): the rest of the plan shifted `shift`
    /// steps (positive later) fails. A replan that finds nothing keeps the old plan.
    TimeMarginLost {
        /// Steps shifted: positive later, negative earlier.
        shift: isize,
        /// Robustness of what the formula still asks, along the shifted rest of the plan.
        robustness: f64,
    },
    /// Another robot of the team found no plan around the rest: the whole team planned again
    /// (in a team's run).
    TeamReplan {
        /// The robot that found none, its index in the team.
        robot: usize,
    },
    /// It comes closer to another robot's plan than the team keeps (in a team's run).
    TooClose {
        /// The other robot's index in the team.
        robot: usize,
        /// The step.
        step: usize,
        /// The distance, metres.
        distance: f64,
    },
}

impl ReplanReason {
    /// Whether the old plan still meets the formula (only a margin was lost), so that it is
    /// kept when no new plan comes.
    pub fn plan_still_holds(&self) -> bool {
        matches!(
            self,
            ReplanReason::ThinMargin { .. } | ReplanReason::TimeMarginLost { .. }
        )
    }
}

/// Why the robot stopped and held its position.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StopReason {
    /// The executed prefix already breaks the formula: nothing the robot does can meet it.
    Unsatisfiable,
    /// No plan exists for what the formula still asks, on the map as it is now.
    NoPlan {
        /// The planner's error.
        #[serde(serialize_with = "as_text")]
        error: PlanError,
    },
}

fn as_text<S: Serializer, T: std::fmt::Display>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&v.to_string())
}

/// What a replanning attempt did.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReplanResult {
    /// A new plan from the current step: the branch it follows.
    Planned {
        /// The branch (of the progressed formula).
        branch: String,
    },
    /// No new plan, but the old one still meets the formula (it was replanned for a
    /// [`ReplanReason::ThinMargin`]): the robot keeps following it.
    Kept {
        /// Why no new plan came.
        reason: StopReason,
    },
    /// No plan: the robot holds its position from this step.
    Stopped {
        /// Why.
        reason: StopReason,
    },
}

/// One replanning attempt.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Replan {
    /// The step it planned from.
    pub step: usize,
    /// The event (its number in step order) that triggered it.
    pub event: usize,
    /// Why the old plan failed its check.
    pub reason: ReplanReason,
    /// What the formula still asked, from this step on.
    #[serde(serialize_with = "as_text")]
    pub remaining: Formula,
    /// What came of it.
    pub result: ReplanResult,
    /// Wall-clock microseconds of the progression, the check of the old plan and the planning.
    pub micros: f64,
}

/// An event as the run met it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AppliedEvent {
    /// The step it took effect at.
    pub step: usize,
    /// The step it was given for: earlier than `step` when it waited for the robot to leave
    /// a cell it blocks ([`OnRobot::Wait`]), later when the robot reached its trigger cell
    /// first ([`EventTiming::Progress`]).
    pub due: usize,
    /// Whether the robot's reaching its trigger cell brought it forward.
    pub triggered: bool,
    /// The change (flattened in JSON, as in the events file).
    #[serde(flatten)]
    pub change: MapChange,
    /// Whether the rest of the plan passed its check afterwards (no replan needed).
    pub plan_still_good: bool,
    /// Whether a cell it blocked lay within the robot's stopping distance at that step (one
    /// step of reaction plus braking at the nominal 0.5 m/step^2 from its speed then): entering
    /// it may have been unavoidable.
    pub within_stopping_distance: bool,
}

/// The verdict of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SimulationOutcome {
    /// Collision-free, and the formula holds on the executed trajectory.
    Met,
    /// The robot stopped safely at `step` and the formula does not hold.
    Stopped {
        /// The step it stopped at.
        step: usize,
        /// Why.
        reason: StopReason,
    },
    /// The formula does not hold, or the robot collided, with no stop to explain it.
    Violated,
}

/// A closed-loop run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Simulation {
    /// The executed positions, one per step.
    pub executed: Vec<[f64; 2]>,
    /// The reference the robot followed in the end (the first plan, spliced at each replan).
    pub reference: Vec<[f64; 2]>,
    /// The events, in step order.
    pub events: Vec<AppliedEvent>,
    /// The replanning attempts.
    pub replans: Vec<Replan>,
    /// Steps at which the robot stood in a cell that a map event had blocked by then (the
    /// reaction to events; running into the initial map's walls is a `collision`).
    pub blocked_steps: Vec<usize>,
    /// Those of `blocked_steps` in a cell whose event came when the robot could still have
    /// stopped short of it: the steps a better reaction would have avoided.
    pub avoidable_blocked_steps: Vec<usize>,
    /// The first step whose motion crossed an obstacle of the map in force then.
    pub collision: Option<usize>,
    /// Whether the original formula holds on the executed trajectory (each step with its map).
    pub satisfied: bool,
    /// The verdict.
    pub outcome: SimulationOutcome,
    /// The map after the last event.
    pub final_map: Maze,
}

/// Why a simulation could not run.
#[derive(Debug, Error)]
pub enum SimulateError {
    /// No first plan on the initial map.
    #[error("no first plan: {0}")]
    Plan(#[from] PlanError),
    /// An event that cannot apply to the map as it is by its step.
    #[error(transparent)]
    Event(#[from] MazeError),
    /// An event given to [`Executor::apply`] before the previous one's step.
    #[error("map event {index} (step {step}) comes after an event of step {previous}")]
    OutOfOrder {
        /// Its number.
        index: usize,
        /// Its step.
        step: usize,
        /// The previous event's step.
        previous: usize,
    },
    /// An event that blocks the cell the robot stands in at its step.
    #[error("map event {index} (step {step}) blocks the robot's own cell {cell}")]
    EventOnRobot {
        /// The event's number in step order.
        index: usize,
        /// Its step.
        step: usize,
        /// The cell.
        cell: stl_maze::Cell,
    },
    /// The robot could not follow the reference.
    #[error("execution failed: {0}")]
    Dynamics(#[from] DynamicsError),
    /// The formula could not be evaluated or progressed.
    #[error(transparent)]
    Stl(#[from] StlError),
}

/// Which event is taking effect: its number in step order, the step it was given for, and
/// whether its trigger brought it forward.
#[derive(Clone, Copy)]
struct EventDue {
    index: usize,
    due: usize,
    triggered: bool,
}

/// The maps of a run: piece `i` holds from `pieces[i].0` until the next piece's step.
#[derive(Clone)]
struct Timeline {
    pieces: Vec<(usize, Maze)>,
}

impl Timeline {
    fn now(&self) -> &Maze {
        &self.pieces.last().expect("the initial map").1
    }

    /// The map in force at `step`.
    fn at(&self, step: usize) -> &Maze {
        let k = self.pieces.partition_point(|(s, _)| *s <= step);
        &self.pieces[k.saturating_sub(1)].1
    }
}

/// The columns of `s` from sample `from` on.
fn tail(s: &Signal, from: usize) -> Result<Signal, StlError> {
    let names = s.names().to_vec();
    let cols = names
        .iter()
        .map(|n| s.require(n).map(|c| c[from..].to_vec()))
        .collect::<Result<Vec<_>, _>>()?;
    Signal::new(names, cols)
}

/// `points` held at their last point until there are at least `n`.
fn padded(mut points: Vec<[f64; 2]>, n: usize) -> Vec<[f64; 2]> {
    if let Some(&last) = points.last() {
        let extra = n.saturating_sub(points.len());
        points.extend(std::iter::repeat_n(last, extra));
    }
    points
}

/// What `formula` still asks from step `k` of `points` on, progressed through each stretch
/// before `k` with the map it had.
fn remaining(
    options: &MonitorOptions,
    formula: &Formula,
    points: &[[f64; 2]],
    timeline: &Timeline,
    k: usize,
) -> Result<Formula, StlError> {
    let clearance = needs_clearance(formula);
    let mut f = formula.clone();
    let pieces = &timeline.pieces;
    for (i, (from, maze)) in pieces.iter().enumerate() {
        if *from >= k {
            break;
        }
        let to = pieces.get(i + 1).map_or(k, |(s, _)| (*s).min(k));
        let signal = tail(&trajectory_signal_on(maze, points, clearance)?, *from)?;
        f = progress(&f, &signal, to - from, maze, options)?;
        if matches!(f, Formula::True | Formula::False) {
            break;
        }
    }
    Ok(f)
}

/// Whether `rest` (a formula over the steps from `k` on) holds on `points` from `k`, with the
/// map `maze`.
fn holds_from(
    options: &MonitorOptions,
    rest: &Formula,
    points: &[[f64; 2]],
    maze: &Maze,
    k: usize,
) -> Result<bool, StlError> {
    match rest {
        Formula::True => Ok(true),
        Formula::False => Ok(false),
        _ => Monitor::new(rest, maze, options.clone())?
            .satisfied(&rest_signal(rest, points, maze, k)?),
    }
}

/// The signal of `points` from step `k` on, as long as `rest` looks ahead (the last point
/// held), with the map `maze`.
fn rest_signal(
    rest: &Formula,
    points: &[[f64; 2]],
    maze: &Maze,
    k: usize,
) -> Result<Signal, StlError> {
    let points = padded(points.to_vec(), k + rest.horizon() + 1);
    tail(
        &trajectory_signal_on(maze, &points, needs_clearance(rest))?,
        k,
    )
}

/// Whether `formula` holds on `points` when the map changes: `maps` are `(step, map)` pairs
/// in step order, the first at step 0, each in force from its step until the next one's; every
/// step's atoms see the map in force then (Boolean semantics with `options`).
///
/// ```
/// use stl_maze::{Cell, CellRect, MapChange, Maze};
/// use stl_plan::satisfied_on_changing_map;
/// let before = Maze::from_text("A..", 12.0).unwrap();
/// let mut after = before.clone();
/// after.apply(&MapChange::MoveRegion { region: "A".into(), to: CellRect::single(Cell::new(0, 2)) }).unwrap();
/// // Standing in the third cell: inside A only once A has moved there.
/// let points = vec![[30.0, 6.0]; 4];
/// let f = stl_core::parse("F[0,3] in(A)").unwrap();
/// let opts = stl_core::MonitorOptions::default();
/// assert!(satisfied_on_changing_map(&f, &points, &[(0, before.clone()), (2, after)], &opts).unwrap());
/// assert!(!satisfied_on_changing_map(&f, &points, &[(0, before)], &opts).unwrap());
/// ```
pub fn satisfied_on_changing_map(
    formula: &Formula,
    points: &[[f64; 2]],
    maps: &[(usize, Maze)],
    options: &MonitorOptions,
) -> Result<bool, StlError> {
    if maps.first().is_none_or(|(s, _)| *s != 0) || points.is_empty() {
        return Err(StlError::MalformedSignal(
            "a changing map needs its map at step 0 and at least one point".into(),
        ));
    }
    let timeline = Timeline {
        pieces: maps.to_vec(),
    };
    let last = timeline.pieces.last().map_or(0, |(s, _)| *s);
    let points = padded(points.to_vec(), last + 1);
    let rest = remaining(options, formula, &points, &timeline, last)?;
    holds_from(options, &rest, &points, timeline.now(), last)
}

/// The other robots of a team as one robot's run sees them: where the rest of its plan comes
/// too close to theirs, and the planner that replans it around them
/// ([`Executor::apply_among`]).
pub trait OtherRobots {
    /// Where `points` (the rest of this robot's plan, `points[0]` at step `k`) first comes
    /// closer to another robot's plan than the team keeps, if it does (steps from `k`).
    fn conflict(&self, k: usize, points: &[[f64; 2]]) -> Option<Conflict>;

    /// A planner for this robot from step `k`, around the others' plans from then on.
    fn planner_at(&self, k: usize) -> Planner;
}

/// Plans for `formula` on `maze` from `start`, then executes the plan with `robot` while the
/// `events` change the map, replanning as [`SimulateOptions`] allow: [`Executor`] fed with every
/// event in step order (checked up front against the map, so a bad event fails before the run).
///
/// ```
/// use stl_maze::{Cell, MapChange, MapEvent, MapEvents, Maze};
/// use stl_plan::{Planner, SimulateOptions, SimulationOutcome, simulate};
/// use stl_dynamics::{DynamicsKind, Vehicle};
/// // Two ways to B; the short one (row 1) closes at step 4.
/// let maze = Maze::from_text("#######\n#....B#\n#.###.#\n#.....#\n#######", 12.0).unwrap();
/// let events = MapEvents::new(vec![MapEvent::new(
///     4,
///     MapChange::Block { cells: vec![Cell::new(1, 3)] },
/// )]);
/// let start = maze.centre_of(Cell::new(1, 1));
/// let formula = stl_core::parse("F[0,80] in(B)").unwrap();
/// let robot = Vehicle::new(DynamicsKind::DoubleIntegrator);
/// let run = simulate(&Planner::plain(), &maze, start, &formula, &events, &robot,
///     &SimulateOptions::default()).unwrap();
/// assert_eq!(run.outcome, SimulationOutcome::Met);
/// assert_eq!(run.replans.len(), 1);
/// assert!(run.blocked_steps.is_empty());
/// ```
pub fn simulate(
    planner: &Planner,
    maze: &Maze,
    start: [f64; 2],
    formula: &Formula,
    events: &MapEvents,
    robot: &dyn Robot,
    options: &SimulateOptions,
) -> Result<Simulation, SimulateError> {
    let last = events.validate(maze)?;
    let mut run = if options.mode == ReplanMode::Foresight {
        let first = planner.plan(&last, start, formula)?;
        let options = SimulateOptions {
            mode: ReplanMode::NoReplan,
            ..*options
        };
        let margin = planner.margin_of(&first);
        Executor::following(
            first.nominal,
            margin,
            planner,
            maze,
            formula,
            robot,
            options,
        )?
    } else {
        Executor::new(planner, maze, start, formula, robot, *options)?
    };
    for event in events.events() {
        run.apply(event)?;
    }
    run.finish()
}

/// A closed-loop run fed one map event at a time, from any event source (a simulator, a
/// perception stack): [`Executor::apply`] each event as it becomes known, in step order, then
/// [`Executor::finish`] for the verdict.
#[derive(Clone)]
pub struct Executor<'a> {
    planner: &'a Planner,
    formula: &'a Formula,
    robot: &'a dyn Robot,
    options: SimulateOptions,
    /// The margins the plan being followed was accepted with ([`Planner::margin_of`]).
    margin: HeldMargin,
    horizon: usize,
    reference: Vec<[f64; 2]>,
    executed: Vec<[f64; 2]>,
    timeline: Timeline,
    events: Vec<AppliedEvent>,
    replans: Vec<Replan>,
    stop: Option<(usize, StopReason)>,
}

impl<'a> Executor<'a> {
    /// Plans on the initial map and starts following the plan.
    pub fn new(
        planner: &'a Planner,
        maze: &Maze,
        start: [f64; 2],
        formula: &'a Formula,
        robot: &'a dyn Robot,
        options: SimulateOptions,
    ) -> Result<Self, SimulateError> {
        let first = planner.plan(maze, start, formula)?;
        let margin = planner.margin_of(&first);
        Self::following(
            first.nominal,
            margin,
            planner,
            maze,
            formula,
            robot,
            options,
        )
    }

    /// Starts following `nominal` on `maze` (a plan made elsewhere, accepted with `margin`).
    pub(crate) fn following(
        nominal: Vec<[f64; 2]>,
        margin: HeldMargin,
        planner: &'a Planner,
        maze: &Maze,
        formula: &'a Formula,
        robot: &'a dyn Robot,
        options: SimulateOptions,
    ) -> Result<Self, SimulateError> {
        let horizon = formula.horizon() + 1;
        let reference = padded(nominal, horizon);
        let executed = robot.follow(&reference)?;
        Ok(Executor {
            planner,
            formula,
            robot,
            options,
            margin,
            horizon,
            reference,
            executed,
            timeline: Timeline {
                pieces: vec![(0, maze.clone())],
            },
            events: Vec::new(),
            replans: Vec::new(),
            stop: None,
        })
    }

    /// The map as it is now.
    pub fn map(&self) -> &Maze {
        self.timeline.now()
    }

    /// The positions the robot executes if nothing else changes.
    pub fn executed(&self) -> &[[f64; 2]] {
        &self.executed
    }

    /// The reference it follows: the first plan, spliced at each replan.
    pub fn reference(&self) -> &[[f64; 2]] {
        &self.reference
    }

    /// Whether the robot has stopped (its last replan found no plan) and not set off again.
    pub fn stopped(&self) -> bool {
        self.stop.is_some()
    }

    /// Whether a failed check may still replan: replanning on, and replans left.
    fn may_replan(&self) -> bool {
        self.options.mode == ReplanMode::Replan && self.replans.len() < self.options.max_replans
    }

    /// What the formula still asks from step `k` on, the executed prefix judged on the maps it
    /// had.
    fn rest_at(&self, k: usize) -> Result<Formula, SimulateError> {
        Ok(remaining(
            &self.planner.config().monitor,
            self.formula,
            &self.executed,
            &self.timeline,
            k,
        )?)
    }

    /// Where the robot is at step `k`, its velocity there (metres per step) and what its
    /// formula still asks from then on: what a replan from `k` starts from.
    pub(crate) fn state_at(
        &self,
        k: usize,
    ) -> Result<([f64; 2], [f64; 2], Formula), SimulateError> {
        let k = k.min(self.executed.len() - 1);
        let here = self.executed[k];
        let prev = self.executed[k.saturating_sub(1)];
        let rest = self.rest_at(k)?;
        Ok((here, [here[0] - prev[0], here[1] - prev[1]], rest))
    }

    /// Follows `nominal` from step `k` on (a plan made for this robot elsewhere, from its
    /// state at `k`, accepted with `margin`), recorded as a replan for event number `event`.
    pub(crate) fn adopt(
        &mut self,
        k: usize,
        event: usize,
        nominal: &[[f64; 2]],
        margin: HeldMargin,
        reason: ReplanReason,
        branch: String,
    ) -> Result<(), SimulateError> {
        let (_, _, rest) = self.state_at(k)?;
        self.reference.truncate(k);
        self.reference.extend_from_slice(nominal);
        self.reference = padded(std::mem::take(&mut self.reference), self.horizon.max(k + 1));
        self.executed = self.robot.follow(&self.reference)?;
        self.margin = margin;
        self.stop = None;
        self.replans.push(Replan {
            step: k,
            event,
            reason,
            remaining: rest,
            result: ReplanResult::Planned { branch },
            micros: 0.0,
        });
        Ok(())
    }

    /// The step the last event took effect at (0 before any).
    pub fn last_event_step(&self) -> usize {
        self.events.last().map_or(0, |e| e.step)
    }

    /// Applies `event` at its step (or earlier, at the first step the robot stands in its
    /// trigger cell, with [`EventTiming::Progress`]): updates the map, checks the rest of the
    /// plan, and replans when the check fails. Events must come in step order; one the map
    /// cannot take, one before the previous event's step, or one that blocks the robot's own
    /// cell is an error (and the run is as before), unless [`SimulateOptions::on_robot`] lets
    /// it wait until the robot has left the cell ([`AppliedEvent::step`] then says when it took
    /// effect). A triggered event also waits while the robot's step into it crosses a cell it
    /// blocks, whatever `on_robot` says: the robot it was scripted along never had a cell
    /// close as it left it.
    pub fn apply(&mut self, event: &MapEvent) -> Result<&AppliedEvent, SimulateError> {
        self.apply_among(event, None)
    }

    /// [`Executor::apply`] for one robot of a team: the rest of the plan is also checked
    /// against `others`' plans ([`ReplanReason::TooClose`]) and a replan plans around them.
    pub fn apply_among(
        &mut self,
        event: &MapEvent,
        others: Option<&dyn OtherRobots>,
    ) -> Result<&AppliedEvent, SimulateError> {
        let due = event.step;
        let index = self.events.len();
        let previous = self.events.last().map(|e| (e.due, e.step));
        if let Some((prev_due, _)) = previous
            && prev_due > due
        {
            return Err(SimulateError::OutOfOrder {
                index,
                step: due,
                previous: prev_due,
            });
        }
        let now = self.timeline.now();
        let mut m = now.clone();
        m.apply(&event.change).map_err(|source| MazeError::Event {
            index,
            step: due,
            source: Box::new(source),
        })?;
        // An event waits behind one that waited for the robot, and a trigger brings it no
        // earlier than the event before it.
        let earliest = previous.map_or(0, |(_, step)| step);
        let triggered_at = match (self.options.event_timing, event.trigger) {
            (EventTiming::Progress, Some(cell)) => (earliest..due).find(|&s| {
                let here = self.executed[s.min(self.executed.len() - 1)];
                now.cell_of(here) == Some(cell)
            }),
            _ => None,
        };
        let first = triggered_at.unwrap_or(due.max(earliest));
        let blocked = event.change.blocked_cells();
        let timing = EventDue {
            index,
            due,
            triggered: triggered_at.is_some(),
        };
        let mut k = self.clear_step(first, &m, blocked, timing)?;
        loop {
            // A waiting event that the robot, reacting to it, still runs into closer than it
            // can stop is held back a step: a door does not close in front of a robot too
            // close to brake.
            let undo = (self.options.on_robot == OnRobot::Wait && !blocked.is_empty())
                .then(|| self.clone());
            self.take_effect(k, m.clone(), &event.change, timing, others)?;
            let now = self.timeline.now();
            let runs_in = self
                .events
                .last()
                .is_some_and(|e| e.within_stopping_distance)
                && self.runs_into(k, |p| now.cell_of(p).is_some_and(|c| blocked.contains(&c)));
            match undo {
                Some(before) if runs_in && k + 1 < self.executed.len() => {
                    *self = before;
                    k = self.clear_step(k + 1, &m, blocked, timing)?;
                }
                _ => break,
            }
        }
        Ok(self.events.last().expect("just pushed"))
    }

    /// The first step from `k` on at which an event that changes the map to `m` (blocking
    /// `blocked`) may take effect: at once for a refused one unless it blocks the robot's
    /// cell (an error), after the robot has left its cells for a waiting or triggered one.
    fn clear_step(
        &mut self,
        mut k: usize,
        m: &Maze,
        blocked: &[Cell],
        timing: EventDue,
    ) -> Result<usize, SimulateError> {
        loop {
            if k >= self.reference.len() {
                self.reference = padded(std::mem::take(&mut self.reference), k + 1);
                self.executed = self.robot.follow(&self.reference)?;
            }
            let last = self.executed.len() - 1;
            let here = self.executed[k.min(last)];
            let now = self.timeline.now();
            let on_robot = now.cell_of(here).filter(|c| blocked.contains(c));
            let Some(cell) = on_robot else {
                // A waiting event also waits while the robot's step into k crosses a cell it
                // blocks (leaving its cell, or across a corner of one): `finish` judges the
                // motion into a step on the map of that step, so a block that came as the
                // robot left the cell would count as the robot's collision. Refused events
                // keep to the cell the robot stands in, unless a trigger brought them forward:
                // that keeps to the robot's progress, and the script's robot never crossed a
                // cell at the step it closed.
                let waits = self.options.on_robot == OnRobot::Wait || timing.triggered;
                let crosses = waits && k > 0 && {
                    let before = self.executed[(k - 1).min(last)];
                    now.segment_free(before, here) && !m.segment_free(before, here)
                };
                if !crosses {
                    return Ok(k);
                }
                k += 1;
                continue;
            };
            // Waiting only helps while the robot still moves: once it holds its last
            // position it never leaves.
            if self.options.on_robot == OnRobot::Refuse || k >= last {
                return Err(SimulateError::EventOnRobot {
                    index: timing.index,
                    step: timing.due,
                    cell,
                });
            }
            k += 1;
        }
    }

    /// The map becomes `m` at step `k` by `change`: the rest of the plan checked on it (and
    /// against `others`), the event recorded, a replan where the check fails.
    fn take_effect(
        &mut self,
        k: usize,
        m: Maze,
        change: &MapChange,
        timing: EventDue,
        others: Option<&dyn OtherRobots>,
    ) -> Result<(), SimulateError> {
        let here = self.executed[k.min(self.executed.len() - 1)];
        match self.timeline.pieces.last_mut() {
            Some((s, last)) if *s == k => *last = m,
            _ => self.timeline.pieces.push((k, m)),
        }
        let started = Instant::now();
        let rest = self.rest_at(k)?;
        let reason = self.check(k, &rest, others)?;
        let within_stopping_distance = {
            let reach = self.stopping_reach(k);
            let now = self.timeline.now();
            change.blocked_cells().iter().any(|c| {
                let shape = now.rect_shape(&stl_maze::CellRect::single(*c));
                -shape.signed_distance(here) <= reach
            })
        };
        self.events.push(AppliedEvent {
            step: k,
            due: timing.due,
            triggered: timing.triggered,
            change: change.clone(),
            plan_still_good: reason.is_none(),
            within_stopping_distance,
        });
        if let Some(reason) = reason
            && self.may_replan()
        {
            self.replan((k, timing.index, here), reason, rest, started, others)?;
        }
        Ok(())
    }

    /// How far the robot travels at step `k` before it stands, metres: one step of reaction
    /// at its speed then, plus braking at the nominal profile's rate (a planner's figure, not
    /// the vehicle's).
    fn stopping_reach(&self, k: usize) -> f64 {
        let last = self.executed.len() - 1;
        let (here, prev) = (
            self.executed[k.min(last)],
            self.executed[k.saturating_sub(1).min(last)],
        );
        let speed = (here[0] - prev[0]).hypot(here[1] - prev[1]);
        speed + speed * speed / (2.0 * NOMINAL_ACCEL)
    }

    /// Whether the executed way after step `k` reaches a position where `closed` holds within
    /// the robot's stopping reach there ([`Executor::stopping_reach`]).
    fn runs_into(&self, k: usize, closed: impl Fn([f64; 2]) -> bool) -> bool {
        let reach = self.stopping_reach(k);
        let mut travelled = 0.0;
        for w in self.executed.get(k..).unwrap_or_default().windows(2) {
            if travelled >= reach {
                return false;
            }
            if closed(w[1]) {
                return true;
            }
            travelled += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        }
        false
    }

    /// Checks the rest of the plan at step `step` again, on the map as it is, against
    /// `others`' plans as they are now (another robot replanned, or stopped), and replans when
    /// the check fails, counting the replan against event number `event`. The reason, when
    /// there was one.
    pub fn review_among(
        &mut self,
        step: usize,
        event: usize,
        others: &dyn OtherRobots,
    ) -> Result<Option<ReplanReason>, SimulateError> {
        let started = Instant::now();
        let k = step.min(self.executed.len() - 1);
        let here = self.executed[k];
        let rest = self.rest_at(k)?;
        let reason = self.check(k, &rest, Some(others))?;
        if let Some(reason) = reason
            && self.may_replan()
        {
            self.replan((k, event, here), reason, rest, started, Some(others))?;
        }
        Ok(reason)
    }

    /// Why the rest of the nominal from step `k` fails on the map as it is now (collision,
    /// then the formula along the executed prefix and the nominal rest), if it does.
    /// `rest` being what the formula still asks from step `k`.
    fn check(
        &self,
        k: usize,
        rest: &Formula,
        others: Option<&dyn OtherRobots>,
    ) -> Result<Option<ReplanReason>, SimulateError> {
        let now = self.timeline.now();
        let mut ahead = self.executed[..k].to_vec();
        ahead.extend_from_slice(&self.reference[k..]);
        if let Some(s) = now.first_collision(&ahead[k..]) {
            return Ok(Some(ReplanReason::Collision { step: s + k }));
        }
        if let Some(c) = others.and_then(|o| o.conflict(k, &ahead[k..])) {
            return Ok(Some(ReplanReason::TooClose {
                robot: c.robot,
                step: c.step + k,
                distance: c.distance,
            }));
        }
        // One monitor and one signal serve the verdict and, for a plan held to a margin, its
        // robustness (`None`: nothing is left to meet).
        let judged = match rest {
            Formula::True => None,
            Formula::False => return Ok(Some(ReplanReason::FormulaAtRisk)),
            _ => Some((
                Monitor::new(rest, now, self.planner.config().monitor.clone())?,
                rest_signal(rest, &ahead, now, k)?,
            )),
        };
        if let Some((monitor, signal)) = &judged
            && !monitor.satisfied(signal)?
        {
            return Ok(Some(ReplanReason::FormulaAtRisk));
        }
        // A plan accepted with a margin keeps being held to it: one that still passes by a
        // hair on the new map is what tracking errors undo.
        let margin = self.margin.metres;
        if margin > 0.0 {
            let robustness = match &judged {
                Some((monitor, signal)) => monitor.robustness(signal)?,
                None => f64::INFINITY,
            };
            let clearance = ahead[k..]
                .iter()
                .map(|p| now.obstacle_distance(*p))
                .fold(f64::INFINITY, f64::min);
            if robustness <= margin || clearance < margin {
                return Ok(Some(ReplanReason::ThinMargin {
                    robustness,
                    clearance,
                    margin,
                }));
            }
        }
        // And to its time margin: the rest of the plan (the executed prefix stays as it was)
        // shifted later and earlier must still pass.
        if let Some((monitor, _)) = &judged {
            let shifted_rest = |shift| {
                let mut shifted = self.executed[..k].to_vec();
                shifted.extend(time_shifted(&ahead[k..], shift));
                monitor.robustness(&rest_signal(rest, &shifted, now, k)?)
            };
            if let Some((shift, robustness)) = failing_shift(self.margin.steps, shifted_rest)? {
                return Ok(Some(ReplanReason::TimeMarginLost { shift, robustness }));
            }
        }
        Ok(None)
    }

    /// Replans at step `k` for `rest`, the progression that `started` began timing.
    fn replan(
        &mut self,
        at: (usize, usize, [f64; 2]),
        reason: ReplanReason,
        rest: Formula,
        started: Instant,
        others: Option<&dyn OtherRobots>,
    ) -> Result<(), SimulateError> {
        let (k, index, here) = at;
        let t = started;
        let now = self.timeline.now();
        let around;
        let planner = match others {
            Some(o) => {
                around = o.planner_at(k);
                &around
            }
            None => self.planner,
        };
        // The robot is moving: plan from its position with the velocity it has there.
        let prev = self.executed[k.saturating_sub(1)];
        let velocity = [here[0] - prev[0], here[1] - prev[1]];
        let planned = match &rest {
            Formula::False => Err(StopReason::Unsatisfiable),
            _ => planner
                .plan_moving(now, here, velocity, &rest)
                .map_err(|error| StopReason::NoPlan { error }),
        };
        let micros = t.elapsed().as_secs_f64() * 1e6;
        if let (true, Err(why)) = (reason.plan_still_holds(), &planned) {
            // The old plan still holds: keep it rather than stop.
            self.replans.push(Replan {
                step: k,
                event: index,
                reason,
                remaining: rest,
                result: ReplanResult::Kept {
                    reason: why.clone(),
                },
                micros,
            });
            return Ok(());
        }
        self.reference.truncate(k);
        let result = match planned {
            Ok(plan) => {
                self.reference.extend_from_slice(&plan.nominal);
                self.margin = planner.margin_of(&plan);
                self.stop = None;
                ReplanResult::Planned {
                    branch: plan.branch.to_string(),
                }
            }
            Err(reason) => {
                // Stop safely: hold the current position (the tracker brakes to it).
                self.reference.push(here);
                self.stop = Some((k, reason.clone()));
                ReplanResult::Stopped { reason }
            }
        };
        self.reference = padded(std::mem::take(&mut self.reference), self.horizon.max(k + 1));
        self.executed = self.robot.follow(&self.reference)?;
        self.replans.push(Replan {
            step: k,
            event: index,
            reason,
            remaining: rest,
            result,
            micros,
        });
        Ok(())
    }

    /// The verdict on what the robot did, every step with the map in force then.
    pub fn finish(mut self) -> Result<Simulation, SimulateError> {
        let (executed, timeline) = (&self.executed, &self.timeline);
        let n = executed.len();
        let initial = &timeline.pieces[0].1;
        let blocked_steps: Vec<usize> = (0..n)
            .filter(|&t| {
                initial.is_free_point(executed[t]) && !timeline.at(t).is_free_point(executed[t])
            })
            .collect();
        let collision = (1..n)
            .find(|&t| !timeline.at(t).segment_free(executed[t - 1], executed[t]))
            .map(|t| t - 1);
        // A blocked step is avoidable unless the event that closed its cell came within the
        // robot's stopping distance.
        let avoidable_blocked_steps: Vec<usize> = blocked_steps
            .iter()
            .copied()
            .filter(|&t| {
                let cell = initial.cell_of(executed[t]);
                !self.events.iter().rev().any(|e| {
                    e.step <= t
                        && e.within_stopping_distance
                        && cell.is_some_and(|c| e.change.blocked_cells().contains(&c))
                })
            })
            .collect();
        let last = timeline.pieces.last().map_or(0, |(s, _)| *s);
        let rest = self.rest_at(last)?;
        let satisfied = holds_from(
            &self.planner.config().monitor,
            &rest,
            executed,
            timeline.now(),
            last,
        )?;
        let outcome = match (satisfied && collision.is_none(), self.stop.take()) {
            (true, _) => SimulationOutcome::Met,
            (false, Some((step, reason))) => SimulationOutcome::Stopped { step, reason },
            (false, None) => SimulationOutcome::Violated,
        };
        Ok(Simulation {
            executed: self.executed,
            reference: self.reference,
            events: self.events,
            replans: self.replans,
            blocked_steps,
            avoidable_blocked_steps,
            collision,
            satisfied,
            outcome,
            final_map: self.timeline.pieces.pop().expect("the initial map").1,
        })
    }
}
