//! The planning loop: parse -> PNF -> DNF -> rank branches -> decompose -> schedule ->
//! generate -> check, with fallback to a second generator and to the next-ranked branch.

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use stl_branch::{
    BranchScore, BranchSelector, Decomposition, Ranking, SelectionContext, branch_count, decompose,
    dnf,
};
use stl_core::{Formula, Monitor, MonitorOptions, Workspace, pnf};
use stl_maze::Maze;

use crate::builder::PlannerBuilder;
use crate::error::{BuildError, ExecuteError, PlanError};
use crate::execute::{Execution, Robot, execute};
use crate::outcome::{Attempt, AttemptOutcome, RejectReason, Rejection};
use crate::pipeline::Pipeline;
use crate::schedule::{Schedule, ScheduleOptions, TravelOverrides, schedule};
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator, TravelTime};
use crate::serde_text;
use crate::signal::{needs_clearance, trajectory_signal_on};
use crate::time_shift::{failing_shift, time_shifted};
use crate::tuning::{DEFAULT_MAX_HORIZON, DEFAULT_SPEED_BOUND};

/// Planner settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Largest DNF built whole; a larger one is ranked lazily (best first, without building
    /// it): its best `branch_budget` branches, or with schedulable-first ranking its best
    /// `max_branches`.
    pub max_branches: usize,
    /// Branches tried before giving up (at least 1).
    pub branch_budget: usize,
    /// Largest formula horizon accepted, in steps (the default, 65536, covers a patrol of
    /// several far targets on a 128 x 128 map at the nominal cruise).
    pub max_horizon: usize,
    /// Rounds of re-scheduling with the generated legs' real durations.
    pub repair_rounds: usize,
    /// Extra rounds of sampling, for a generator that resamples
    /// ([`crate::TrajectoryGenerator::resamples`]), when no candidate passes and no leg ran
    /// late (so that a repair would not change the request). 0 by default; a named pipeline
    /// sets its own ([`crate::PipelineSettings::resample_rounds`]).
    #[serde(default)]
    pub resample_rounds: usize,
    /// Semantics for the checks.
    pub monitor: MonitorOptions,
    /// Margin (metres) that a trajectory of the primary generator must keep when a fallback
    /// generator stands behind it: nominal robustness above it and every point at least this
    /// far from obstacles, so that tracking errors do not undo a barely passing plan. The
    /// fallback's (or a lone generator's) trajectories need only pass (margin 0).
    pub primary_margin: f64,
    /// Time margin, steps, that a trajectory of the primary generator must keep when a fallback
    /// generator stands behind it: shifted this many steps later and this many earlier
    /// ([`crate::time_shifted`]) it must still meet the formula (robustness above 0). A
    /// tracker runs a little behind or ahead of its reference, and the spatial margin does not
    /// see a plan that meets a window only at its edge or stays in a region by driving through
    /// it. 0: off (the fallback's and a lone generator's trajectories are never shifted).
    /// Held after map events as the spatial margin is ([`crate::ReplanReason::TimeMarginLost`]).
    #[serde(default)]
    pub primary_time_margin: usize,
    /// Schedulable-first ranking: before trying branches, move those whose sub-tasks cannot be
    /// scheduled with the planner's own travel estimates (and their fallback) behind the others,
    /// keeping the selector's order within each group, so that a budget of one goes to a branch
    /// that can be scheduled. Off by default: the paper's heuristic alone decides.
    pub schedulable_first: bool,
    /// The fastest cruise, metres per step, that schedules may assume of a leg and generators
    /// may use to keep them: from the offline data (its fastest observed cruise) or set by hand,
    /// never read from the dynamics, which the planner does not know.
    #[serde(default = "default_speed_bound")]
    pub speed_bound: f64,
    /// Wall-clock time the primary generator may take per plan, all branches together: once it
    /// is spent, the primary generator is asked no more (a running rollout stops) and the
    /// fallback generator plans; with no fallback the plan fails. `None` (the default): no
    /// limit, so that the same seed gives the same plan on any machine.
    #[serde(default)]
    pub time_budget: Option<std::time::Duration>,
    /// Which travel estimates schedule the fallback generator's attempts when a travel
    /// fallback is set (no effect without one, or without a fallback generator).
    #[serde(default)]
    pub fallback_times: FallbackTimes,
}

/// Which travel estimates schedule the fallback generator's attempts.
///
/// Behind the paper's pipeline stand two fallbacks, BFS travel times and the geometric
/// generator: together they are the plain planner. With [`FallbackTimes::Own`] (the default)
/// the geometric generator is scheduled as the plain planner schedules it, so the pipeline's
/// last resort is the plain planner's plan of the branch, not a geometric path paced by
/// learned times that were meant for the Transformer (measured: those paths run legs at the
/// speed bound, which the tracker of a robot whose top speed it is cannot recover from).
///
/// ```
/// use stl_plan::{FallbackTimes, PlannerConfig};
/// assert_eq!(PlannerConfig::default().fallback_times, FallbackTimes::Own);
/// assert_eq!("shared".parse::<FallbackTimes>(), Ok(FallbackTimes::Shared));
/// assert!("bfs".parse::<FallbackTimes>().is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackTimes {
    /// The primary generator's schedule: the main estimates, their fallback when they leave
    /// no schedule.
    Shared,
    /// The travel fallback's estimates first, the main ones when those leave no schedule.
    #[default]
    Own,
}

impl FallbackTimes {
    /// Both settings.
    pub const ALL: [FallbackTimes; 2] = [FallbackTimes::Shared, FallbackTimes::Own];

    /// Its name: `shared` or `own`.
    pub fn name(self) -> &'static str {
        match self {
            FallbackTimes::Shared => "shared",
            FallbackTimes::Own => "own",
        }
    }
}

impl std::fmt::Display for FallbackTimes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FallbackTimes {
    type Err = crate::pipeline::UnknownName;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::pipeline::by_name(FallbackTimes::ALL, FallbackTimes::name, "fallback times", s)
    }
}

fn default_speed_bound() -> f64 {
    DEFAULT_SPEED_BOUND
}

impl PlannerConfig {
    /// The first setting that means nothing: a branch budget of 0, a margin or speed bound
    /// that is negative or not finite (a speed bound of 0 too).
    ///
    /// ```
    /// let mut config = stl_plan::PlannerConfig::default();
    /// assert!(config.validate().is_ok());
    /// config.speed_bound = 0.0;
    /// assert_eq!(config.validate().unwrap_err().setting, "speed_bound");
    /// ```
    pub fn validate(&self) -> Result<(), crate::SettingError> {
        use crate::generator_config::{at_least_one, non_negative};
        at_least_one("branch_budget", self.branch_budget)?;
        non_negative("primary_margin", self.primary_margin)?;
        if !(self.speed_bound.is_finite() && self.speed_bound > 0.0) {
            return Err(crate::SettingError {
                setting: "speed_bound",
                value: self.speed_bound.to_string(),
                problem: "is not a positive speed in metres per step",
            });
        }
        Ok(())
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            max_branches: 256,
            branch_budget: 3,
            max_horizon: DEFAULT_MAX_HORIZON,
            repair_rounds: 3,
            resample_rounds: 0,
            monitor: MonitorOptions::default(),
            primary_margin: 0.0,
            primary_time_margin: 0,
            schedulable_first: false,
            speed_bound: DEFAULT_SPEED_BOUND,
            fallback_times: FallbackTimes::default(),
            time_budget: None,
        }
    }
}

/// Wall-clock time per stage, in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Parsing (zero when a tree was given).
    pub parse_us: f64,
    /// PNF and DNF.
    pub dnf_us: f64,
    /// BFS and branch ranking: the branch-selection part.
    pub selection_us: f64,
    /// Decomposition and scheduling, over all attempts.
    pub schedule_us: f64,
    /// Trajectory generation, over all attempts.
    pub generate_us: f64,
    /// Nominal checks, over all attempts.
    pub check_us: f64,
    /// Everything.
    pub total_us: f64,
}

/// The names of the parts that made a plan.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PipelineParts {
    /// The named pipeline the planner was built from, when it was.
    pub pipeline: Option<Pipeline>,
    /// The branch selector.
    pub selector: String,
    /// The travel-time estimate whose schedule the plan follows.
    pub travel: String,
    /// Whether that was the travel-time fallback (the main estimates left no schedule).
    pub travel_fallback: bool,
    /// The generator whose trajectory the plan is.
    pub generator: String,
    /// Whether that was the fallback generator (every candidate of the main one failed).
    pub generator_fallback: bool,
}

/// A plan: the branch used, its schedule, the nominal trajectory and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// The original formula (serialised as its text).
    #[serde(serialize_with = "serde_text::display")]
    pub formula: Formula,
    /// The selected branch (serialised as its text).
    #[serde(serialize_with = "serde_text::display")]
    pub branch: Formula,
    /// Its index in the DNF.
    pub branch_index: usize,
    /// Whether the branch is an exact rewrite (not a strengthening).
    pub branch_exact: bool,
    /// Its score terms.
    pub score: BranchScore,
    /// The selector's ranking of every branch ([`Ranking::explain`] prints it; serialised
    /// with the branches as text).
    #[serde(serialize_with = "serde_text::ranking")]
    pub ranking: Ranking,
    /// The schedule of the branch.
    pub schedule: Schedule,
    /// The nominal trajectory, one position per step (collision-free).
    pub nominal: Vec<[f64; 2]>,
    /// Robustness of the original formula on the nominal trajectory (positive).
    pub nominal_robustness: f64,
    /// The branches tried, in order, with their outcome (the last is the accepted one).
    pub attempts: Vec<Attempt>,
    /// Time per stage.
    pub timings: StageTimings,
    /// The parts that made it.
    pub parts: PipelineParts,
}

impl Plan {
    /// The generators passed over on the accepted branch before the one that made the plan,
    /// each with why ([`AttemptOutcome::Accepted`]); empty when the first generator made it.
    pub fn passed_over(&self) -> &[Rejection] {
        match self.attempts.last().map(|a| &a.outcome) {
            Some(AttemptOutcome::Accepted { passed_over, .. }) => passed_over,
            _ => &[],
        }
    }
}

/// The zero-shot planner. The planner never sees the dynamics that will execute its plan.
///
/// Build one with [`Planner::plain`], [`Planner::for_pipeline`], [`Planner::paper`] (feature
/// `learned`) or part by part with [`Planner::builder`].
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::{AttemptOutcome, Planner};
/// let maze = Maze::from_text("#######\n#A....#\n#.###.#\n#....B#\n#######", 12.0).unwrap();
/// let plan = Planner::plain().plan_text(&maze, [18.0, 18.0], "F[0,60] in(A)").unwrap();
/// assert!(plan.nominal_robustness > 0.0);
/// assert!(matches!(plan.attempts[0].outcome, AttemptOutcome::Accepted { .. }));
/// ```
#[derive(Clone)]
pub struct Planner {
    selector: Arc<dyn BranchSelector + Send + Sync>,
    travel: Arc<dyn TravelTime>,
    travel_fallback: Option<Arc<dyn TravelTime>>,
    generator: Arc<dyn TrajectoryGenerator>,
    fallback: Option<Arc<dyn TrajectoryGenerator>>,
    config: PlannerConfig,
    pipeline: Option<Pipeline>,
}

/// Where planning starts: a position and the robot's velocity there.
#[derive(Clone, Copy, Debug)]
struct Start {
    position: [f64; 2],
    velocity: [f64; 2],
}

impl Start {
    /// Steps a robot already at this speed saves on its first leg against one starting from
    /// rest: the time to reach the speed at the nominal acceleration, less the time its
    /// distance takes at the top speed `top`.
    fn head_start(&self, top: f64) -> f64 {
        let v = self.velocity[0].hypot(self.velocity[1]);
        if !(v.is_finite() && top.is_finite() && v > 0.0 && top > 0.0) {
            return 0.0;
        }
        let a = crate::tuning::NOMINAL_ACCEL;
        (v / a - v * v / (2.0 * a * top.max(v))).max(0.0)
    }
}

fn micros(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e6
}

/// The margins a plan was accepted with, which a run keeps holding it to after map events.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct HeldMargin {
    /// Robustness and clearance from the obstacles, metres ([`PlannerConfig::primary_margin`]).
    pub(crate) metres: f64,
    /// Steps the plan may be shifted either way and still pass
    /// ([`PlannerConfig::primary_time_margin`]).
    pub(crate) steps: usize,
}

/// A branch's accepted result: the schedule, the passing nominal trajectory, its robustness,
/// and which parts made it.
struct BranchPlan {
    schedule: Schedule,
    points: Vec<[f64; 2]>,
    robustness: f64,
    generator: &'static str,
    generator_fallback: bool,
    travel: &'static str,
    travel_fallback: bool,
    /// The generators that failed on the branch before this one, with why.
    passed_over: Vec<Rejection>,
}

/// The part a generator plays for a branch: the primary or the fallback, the margin its
/// trajectories must keep and the travel estimates that schedule it (the primary's always
/// [`FallbackTimes::Shared`]: the main estimates first).
#[derive(Clone, Copy)]
struct GeneratorRole<'a> {
    generator: &'a dyn TrajectoryGenerator,
    /// What its trajectories must keep: robustness and clearance, metres, and steps shifted
    /// both ways ([`time_shifted`]).
    margins: HeldMargin,
    times: FallbackTimes,
    is_fallback: bool,
    /// When the planner stops asking it ([`PlannerConfig::time_budget`]; the primary only).
    deadline: Option<Instant>,
}

/// What the nominal check of every branch shares: the original formula's monitor, its horizon,
/// and whether it reads `clearance`.
#[derive(Clone, Copy)]
struct NominalCheck<'a> {
    monitor: &'a Monitor,
    horizon: usize,
    reads_clearance: bool,
}

/// A generator's failure as the reason its branch was rejected.
fn generation(error: crate::error::GenerationError) -> RejectReason {
    RejectReason::Generation { error }
}

/// What the nominal check made of a batch of candidates: the most robust that passed
/// (robustness, index), and why the first that failed did.
struct Checked {
    best: Option<(f64, usize)>,
    first_failure: Option<RejectReason>,
}

/// Checks `candidates` with `check`: collision-free, robustness above `margins.metres` and
/// every point that far from the walls; then, from the most robust down, the first that also
/// passes shifted `margins.steps` both ways (the shifts cost two more checks per candidate,
/// so only as many candidates as needed pay them). An error only where the check itself
/// fails.
fn best_candidate(
    maze: &Maze,
    check: &NominalCheck<'_>,
    margins: HeldMargin,
    candidates: &[Generated],
) -> Result<Checked, RejectReason> {
    let HeldMargin {
        metres: margin,
        steps: time_margin,
    } = margins;
    let mut passing: Vec<(f64, usize)> = Vec::new();
    let mut first_failure = None;
    // The candidates are checked against one formula: one workspace for all of them.
    let mut ws = Workspace::default();
    let mut robustness_of = |points: &[[f64; 2]]| {
        trajectory_signal_on(maze, points, check.reads_clearance)
            .and_then(|s| Ok(check.monitor.robustness_trace_with(&s, &mut ws)?[0]))
            .map_err(|error| RejectReason::Check { error })
    };
    for (i, c) in candidates.iter().enumerate() {
        let collision = maze.first_collision(&c.points);
        let rho = robustness_of(&c.points)?;
        let clear = margin == 0.0
            || c.points
                .iter()
                .all(|p| maze.obstacle_distance(*p) >= margin);
        if collision.is_none() && rho > margin && clear {
            passing.push((rho, i));
        } else if first_failure.is_none() {
            first_failure = Some(match collision {
                Some(step) => RejectReason::Collision { step },
                None if rho <= margin => RejectReason::RobustnessBelowMargin {
                    robustness: rho,
                    margin,
                },
                None => RejectReason::TooCloseToObstacle { margin },
            });
        }
    }
    passing.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    for &(rho, i) in &passing {
        let shifted = |shift| robustness_of(&time_shifted(&candidates[i].points, shift));
        match failing_shift(time_margin, shifted)? {
            None => {
                return Ok(Checked {
                    best: Some((rho, i)),
                    first_failure,
                });
            }
            Some((shift, robustness)) => {
                first_failure.get_or_insert(RejectReason::FailsTimeShift { shift, robustness });
            }
        }
    }
    Ok(Checked {
        best: None,
        first_failure,
    })
}

/// Whether `generated` reached a visit of `sched` after its window: each such leg's real
/// duration goes into `overrides`, for the schedule of the next round. A visit never reached
/// (arrival at the trajectory's end) says nothing of its leg's duration: no override, which
/// would only make the windows unschedulable.
fn note_late_legs(
    sched: &Schedule,
    generated: &Generated,
    overrides: &mut TravelOverrides,
) -> bool {
    let mut late = false;
    let (mut prev, mut prev_depart) = (None, 0usize);
    for (v, &arrived) in sched.visits.iter().zip(&generated.arrivals) {
        if arrived > v.arrive_by && arrived < generated.points.len() {
            late = true;
            let e = overrides.entry((prev, v.key)).or_insert(0.0);
            *e = e.max((arrived - prev_depart) as f64 + 1.0);
        }
        prev = Some(v.key);
        prev_depart = v.depart.max(arrived);
    }
    late
}

impl Planner {
    /// A builder starting from the plain parts.
    pub fn builder() -> PlannerBuilder {
        PlannerBuilder::new()
    }

    pub(crate) fn from_builder(b: PlannerBuilder) -> Self {
        Planner {
            selector: b.selector,
            travel: b.travel,
            travel_fallback: b.travel_fallback,
            generator: b.generator,
            fallback: b.fallback,
            config: b.config,
            pipeline: b.pipeline,
        }
    }

    /// A builder with this planner's parts, to change some of them.
    pub fn to_builder(&self) -> PlannerBuilder {
        PlannerBuilder {
            selector: self.selector.clone(),
            travel: self.travel.clone(),
            travel_fallback: self.travel_fallback.clone(),
            generator: self.generator.clone(),
            fallback: self.fallback.clone(),
            config: self.config.clone(),
            pipeline: self.pipeline,
        }
    }

    /// The planner without learned parts ([`Pipeline::Plain`]): heuristic selection, BFS travel
    /// times over a nominal speed, the geometric generator, no fallback generator.
    pub fn plain() -> Self {
        let mut b = PlannerBuilder::new();
        b.pipeline = Some(Pipeline::Plain);
        b.build()
    }

    /// The planner of a named pipeline with the committed models; an error when it needs
    /// learned models that this build lacks or that do not load.
    pub fn for_pipeline(pipeline: Pipeline) -> Result<Self, BuildError> {
        Ok(PlannerBuilder::pipeline(pipeline)?.build())
    }

    /// The paper's pipeline ([`Pipeline::Learned`]) with the committed models: heuristic
    /// selection, the learned time predictor for the schedule (BFS estimates when its times
    /// leave no schedule inside the windows), the trajectory Transformer, and the nominal check
    /// with fallback (to the geometric generator, then to the next branch). An error when the
    /// embedded models do not load.
    #[cfg(feature = "learned")]
    pub fn paper() -> Result<Self, BuildError> {
        Self::for_pipeline(Pipeline::Learned)
    }

    /// The settings.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The named pipeline this planner was built from, if any.
    pub fn pipeline(&self) -> Option<Pipeline> {
        self.pipeline
    }

    /// The selector's name.
    pub fn selector_name(&self) -> &'static str {
        self.selector.name()
    }

    /// The main travel-time estimate's name.
    pub fn travel_name(&self) -> &'static str {
        self.travel.name()
    }

    /// The main generator's name.
    pub fn generator_name(&self) -> &'static str {
        self.generator.name()
    }

    /// The fallback generator's name, if one stands behind the main generator.
    pub fn fallback_name(&self) -> Option<&'static str> {
        self.fallback.as_ref().map(|f| f.name())
    }

    /// The same planner trying at most `budget` branches (at least 1).
    pub fn with_budget(mut self, budget: usize) -> Self {
        self.config.branch_budget = budget.max(1);
        self
    }

    /// Plans for a formula given as text.
    pub fn plan_text(
        &self,
        maze: &Maze,
        start: [f64; 2],
        formula: &str,
    ) -> Result<Plan, PlanError> {
        let t = Instant::now();
        let f = stl_core::parse(formula)?;
        let parse_us = micros(t);
        let mut plan = self.plan(maze, start, &f)?;
        plan.timings.parse_us = parse_us;
        plan.timings.total_us += parse_us;
        Ok(plan)
    }

    /// Plans for a formula tree, from rest at `start`.
    pub fn plan(&self, maze: &Maze, start: [f64; 2], formula: &Formula) -> Result<Plan, PlanError> {
        self.plan_moving(maze, start, [0.0, 0.0], formula)
    }

    /// The margins `plan` was accepted with: [`PlannerConfig::primary_margin`] and
    /// [`PlannerConfig::primary_time_margin`] for a plan of the primary generator with a
    /// fallback behind it, none otherwise.
    pub(crate) fn margin_of(&self, plan: &Plan) -> HeldMargin {
        if self.fallback.is_some() && !plan.parts.generator_fallback {
            self.primary_margins()
        } else {
            HeldMargin::default()
        }
    }

    /// The margins the primary generator's trajectories must keep when a fallback stands
    /// behind it ([`PlannerConfig::primary_margin`], [`PlannerConfig::primary_time_margin`]).
    fn primary_margins(&self) -> HeldMargin {
        HeldMargin {
            metres: self.config.primary_margin.max(0.0),
            steps: self.config.primary_time_margin,
        }
    }

    /// Plans for a formula tree from `start` for a robot already moving at `velocity` (metres
    /// per step, as observed, e.g. when replanning mid-leg): the first leg's travel times are
    /// credited with the head start and the geometric generator's first leg starts at that
    /// speed along its direction, so that a robot in motion is not planned as if at rest.
    pub fn plan_moving(
        &self,
        maze: &Maze,
        start: [f64; 2],
        velocity: [f64; 2],
        formula: &Formula,
    ) -> Result<Plan, PlanError> {
        let t0 = Instant::now();
        let deadline = self.config.time_budget.map(|budget| t0 + budget);
        let mut timings = StageTimings::default();
        // A label means the regions that carry it on this map: expanded here, so that branch
        // selection picks the instance and a replan on a changed map sees the new set.
        let expanded = formula.expand_labels(maze);
        let formula = &expanded;
        stl_branch::plannable(formula)?;
        let start_cell = maze.cell_of(start).ok_or(PlanError::StartOutside(start))?;
        if maze.is_obstacle(start_cell) {
            return Err(PlanError::StartBlocked(start));
        }
        let horizon = formula.horizon();
        if horizon > self.config.max_horizon {
            return Err(PlanError::HorizonTooLong {
                horizon,
                limit: self.config.max_horizon,
            });
        }
        let position = start;
        let start = Start { position, velocity };
        // Resolving the original formula once catches unknown regions up front.
        let positive = pnf(formula);
        let monitor = Monitor::new(&positive, maze, self.config.monitor.clone())?;

        // A DNF within the cap is built and ranked whole; a larger one is ranked lazily, its
        // best `max_branches` branches only, so that the cap bounds work, not formula size.
        let t = Instant::now();
        let count = branch_count(formula);
        let branches = if count > self.config.max_branches as u64 {
            None
        } else {
            Some(dnf(formula, self.config.max_branches)?)
        };
        timings.dnf_us = micros(t);

        let t = Instant::now();
        let budget = self.config.branch_budget.max(1);
        let at = (position, start_cell);
        let ranking = self.ranking(maze, at, &positive, branches.as_ref(), count)?;
        let order: Vec<&stl_branch::RankedBranch> = if self.config.schedulable_first {
            self.schedulable_first(maze, start, &ranking, budget)
        } else {
            ranking.order.iter().collect()
        };
        timings.selection_us = micros(t);

        let check = NominalCheck {
            monitor: &monitor,
            horizon,
            reads_clearance: needs_clearance(formula),
        };
        let mut attempts = Vec::new();
        for candidate in order.into_iter().take(budget) {
            let branch = &candidate.branch.formula;
            let outcome = match self.try_branch(maze, start, branch, &check, deadline, &mut timings)
            {
                Ok(found) => {
                    timings.total_us = micros(t0);
                    return Ok(
                        self.accepted(formula, candidate, &ranking, found, attempts, timings)
                    );
                }
                Err(outcome) => outcome,
            };
            attempts.push(Attempt {
                branch: branch.clone(),
                branch_index: candidate.index,
                outcome,
            });
        }
        for (r, why) in &ranking.ruled_out {
            attempts.push(Attempt {
                branch: r.branch.formula.clone(),
                branch_index: r.index,
                outcome: AttemptOutcome::RuledOut {
                    reason: why.clone(),
                },
            });
        }
        Err(PlanError::NoPlan { attempts })
    }

    /// The plan of `candidate`'s branch of `formula` that `found` made, after the `attempts`
    /// before it.
    fn accepted(
        &self,
        formula: &Formula,
        candidate: &stl_branch::RankedBranch,
        ranking: &Ranking,
        found: BranchPlan,
        mut attempts: Vec<Attempt>,
        timings: StageTimings,
    ) -> Plan {
        let branch = &candidate.branch.formula;
        attempts.push(Attempt {
            branch: branch.clone(),
            branch_index: candidate.index,
            outcome: AttemptOutcome::Accepted {
                generator: found.generator.to_string(),
                passed_over: found.passed_over,
            },
        });
        Plan {
            formula: formula.clone(),
            branch: branch.clone(),
            branch_index: candidate.index,
            branch_exact: candidate.branch.exact,
            score: candidate.score.clone(),
            ranking: ranking.clone(),
            schedule: found.schedule,
            nominal: found.points,
            nominal_robustness: found.robustness,
            attempts,
            timings,
            parts: PipelineParts {
                pipeline: self.pipeline,
                selector: self.selector.name().to_string(),
                travel: found.travel.to_string(),
                travel_fallback: found.travel_fallback,
                generator: found.generator.to_string(),
                generator_fallback: found.generator_fallback,
            },
        }
    }

    /// The branches ranked by the selector, on the map's reachability from `position` (in
    /// `start_cell`): the
    /// whole DNF `branches` when it was built, else `positive`'s best branches lazily (the
    /// budget's worth, or up to the cap when schedulable-first ranking may pass over some).
    fn ranking(
        &self,
        maze: &Maze,
        (position, start_cell): ([f64; 2], stl_maze::Cell),
        positive: &Formula,
        branches: Option<&stl_branch::Dnf>,
        count: u64,
    ) -> Result<Ranking, PlanError> {
        let reach = maze
            .bfs(start_cell)
            .map_err(|_| PlanError::StartBlocked(position))?;
        let ctx = SelectionContext {
            maze,
            reach: &reach,
        };
        let budget = self.config.branch_budget.max(1);
        let lazy_limit = if self.config.schedulable_first {
            self.config.max_branches.max(budget)
        } else {
            budget
        };
        Ok(match branches {
            Some(d) => self.selector.rank(&d.branches, ctx)?,
            None => match self.selector.rank_lazily(positive, lazy_limit, ctx) {
                Some(ranking) => ranking?,
                None => {
                    return Err(stl_branch::BranchError::TooManyBranches {
                        count,
                        limit: self.config.max_branches,
                    }
                    .into());
                }
            },
        })
    }

    /// Schedulable first: `ranking`'s order with the branches that fit moved ahead, those that
    /// schedule without hurrying to the regions' edges first, then those that need it, then the
    /// rest, the selector's order within each group. Only the first `budget` branches are
    /// tried, so the test stops once that many fit.
    fn schedulable_first<'r>(
        &self,
        maze: &Maze,
        start: Start,
        ranking: &'r Ranking,
        budget: usize,
    ) -> Vec<&'r stl_branch::RankedBranch> {
        let (mut easy, mut edge, mut rest) = (Vec::new(), Vec::new(), Vec::new());
        for c in &ranking.order {
            if easy.len() >= budget {
                rest.push(c);
                continue;
            }
            match self.schedulable(maze, start, &c.branch.formula) {
                Some(h) if h < crate::schedule::Hurry::ToTheEdge => easy.push(c),
                Some(_) => edge.push(c),
                None => rest.push(c),
            }
        }
        easy.into_iter().chain(edge).chain(rest).collect()
    }

    /// How hurried a schedule of `branch` must be with the travel estimates (or their
    /// fallback); `None` when it does not decompose or no schedule fits: the test of
    /// schedulable-first ranking.
    fn schedulable(
        &self,
        maze: &Maze,
        start: Start,
        branch: &Formula,
    ) -> Option<crate::schedule::Hurry> {
        let d = decompose(branch).ok()?;
        self.schedule_with_fallback(&d, maze, start, &TravelOverrides::new())
            .ok()
            .map(|(s, _, _)| s.hurry)
    }

    /// Tries the primary generator through all repair rounds, then the fallback generator
    /// through its own.
    fn try_branch(
        &self,
        maze: &Maze,
        start: Start,
        branch: &Formula,
        check: &NominalCheck<'_>,
        deadline: Option<Instant>,
        timings: &mut StageTimings,
    ) -> Result<BranchPlan, AttemptOutcome> {
        let t = Instant::now();
        let d = decompose(branch);
        timings.schedule_us += micros(t);
        let d = d.map_err(|error| AttemptOutcome::NotDecomposable { error })?;
        let primary = GeneratorRole {
            generator: self.generator.as_ref(),
            margins: HeldMargin::default(),
            times: FallbackTimes::Shared,
            is_fallback: false,
            deadline,
        };
        let roles = match &self.fallback {
            Some(f) => vec![
                GeneratorRole {
                    margins: self.primary_margins(),
                    ..primary
                },
                GeneratorRole {
                    generator: f.as_ref(),
                    margins: HeldMargin::default(),
                    times: self.config.fallback_times,
                    is_fallback: true,
                    deadline: None,
                },
            ],
            None => vec![primary],
        };
        let mut rejections = Vec::new();
        for role in roles {
            match self.try_generator(maze, start, &d, check, role, timings) {
                Ok(mut plan) => {
                    plan.generator_fallback = role.is_fallback;
                    plan.passed_over = rejections;
                    return Ok(plan);
                }
                Err(reason) => rejections.push(Rejection {
                    generator: role.generator.name().to_string(),
                    reason,
                }),
            }
        }
        Err(AttemptOutcome::Rejected { rejections })
    }

    /// Schedules with the main travel estimates, or with the fallback ones when the main ones
    /// leave no schedule; says which were used.
    fn schedule_with_fallback(
        &self,
        d: &Decomposition,
        maze: &Maze,
        start: Start,
        overrides: &TravelOverrides,
    ) -> Result<(Schedule, &'static str, bool), RejectReason> {
        self.schedule_in_order(d, maze, start, overrides, FallbackTimes::Shared)
    }

    /// Schedules with the main estimates and their fallback, the main ones first where
    /// `times` is [`FallbackTimes::Shared`], the fallback's first where it is
    /// [`FallbackTimes::Own`]: the second is tried when the first leaves no schedule. Says which were used and whether they were the
    /// fallback's; when neither fits, the failure reported is the one tried last.
    fn schedule_in_order(
        &self,
        d: &Decomposition,
        maze: &Maze,
        start: Start,
        overrides: &TravelOverrides,
        times: FallbackTimes,
    ) -> Result<(Schedule, &'static str, bool), RejectReason> {
        let options = ScheduleOptions {
            max_horizon: self.config.max_horizon,
            speed_bound: self.config.speed_bound,
            head_start: start.head_start(self.config.speed_bound),
        };
        let with = |travel: &dyn TravelTime| {
            schedule(d, maze, start.position, travel, overrides, &options)
        };
        let main: (&dyn TravelTime, bool) = (self.travel.as_ref(), false);
        let (first, second) = match (times, self.travel_fallback.as_deref()) {
            (_, None) => (main, None),
            (FallbackTimes::Shared, Some(f)) => (main, Some((f, true))),
            (FallbackTimes::Own, Some(f)) => ((f, true), Some(main)),
        };
        let found = |(travel, is_fallback): (&dyn TravelTime, bool)| {
            with(travel).map(|s| (s, travel.name(), is_fallback))
        };
        match (found(first), second) {
            (Ok(s), _) => Ok(s),
            (Err(cause), None) => Err(RejectReason::NoSchedule { cause }),
            (Err(_), Some(second)) => {
                found(second).map_err(|cause| RejectReason::NoSchedule { cause })
            }
        }
    }

    /// Schedule, generate and check with one generator, re-scheduling with the real leg
    /// durations while legs arrive late.
    fn try_generator(
        &self,
        maze: &Maze,
        start: Start,
        d: &Decomposition,
        check: &NominalCheck<'_>,
        role: GeneratorRole<'_>,
        timings: &mut StageTimings,
    ) -> Result<BranchPlan, RejectReason> {
        let horizon = check.horizon;
        let GeneratorRole {
            generator,
            margins,
            times,
            deadline,
            ..
        } = role;
        let out_of_time = || deadline.is_some_and(|d| Instant::now() >= d);
        let mut overrides = TravelOverrides::new();
        let mut last_failure = None;
        // Rounds spent on repairs and on resampling; `draw` numbers the draws of one request.
        let (mut repairs, mut resamples, mut draw) = (0, 0, 0);
        loop {
            if out_of_time() {
                return Err(generation(crate::error::GenerationError::TimeBudgetSpent));
            }
            let t = Instant::now();
            let scheduled = self.schedule_in_order(d, maze, start, &overrides, times);
            timings.schedule_us += micros(t);
            // A repair that leaves no schedule is reported as the failure that asked for it.
            let (sched, travel, travel_fallback) = match (scheduled, last_failure.take()) {
                (Ok(s), _) => s,
                (Err(_), Some(failure)) => return Err(failure),
                (Err(e), None) => return Err(e),
            };
            let request = GenerationRequest {
                maze,
                start: start.position,
                start_velocity: start.velocity,
                visits: &sched.visits,
                avoid: &sched.avoid,
                horizon: horizon.max(d.horizon()),
                speed_bound: self.config.speed_bound,
                draw,
                deadline,
            };
            let t = Instant::now();
            let candidates = generator.candidates(&request);
            timings.generate_us += micros(t);
            let mut candidates = match candidates {
                Ok(c) if !c.is_empty() => c,
                Ok(_) => return Err(generation(crate::error::GenerationError::Empty)),
                Err(error) => return Err(generation(error)),
            };
            let t = Instant::now();
            let checked = best_candidate(maze, check, margins, &candidates);
            timings.check_us += micros(t);
            let Checked {
                best,
                first_failure,
            } = checked?;
            if let Some((robustness, i)) = best {
                let points = candidates.swap_remove(i).points;
                return Ok(BranchPlan {
                    schedule: sched,
                    points,
                    robustness,
                    generator: generator.name(),
                    generator_fallback: false,
                    travel,
                    travel_fallback,
                    passed_over: Vec::new(),
                });
            }
            last_failure = first_failure;
            let late = note_late_legs(&sched, &candidates[0], &mut overrides);
            // A late leg is repaired (the next round schedules with its real duration); a
            // request that would not change is asked again only of a sampling generator.
            if late && repairs < self.config.repair_rounds {
                // A repaired request is a new one: its first draw is draw 0 again.
                repairs += 1;
                draw = 0;
            } else if !late && generator.resamples() && resamples < self.config.resample_rounds {
                resamples += 1;
                draw += 1;
            } else {
                break;
            }
        }
        // Every round without an accepted candidate records why (a non-empty batch has a first
        // failure), so the fallback reason is never reached.
        Err(last_failure.unwrap_or(generation(crate::error::GenerationError::Empty)))
    }

    /// Executes `plan` with `robot` and scores it against the plan's formula with this
    /// planner's semantics.
    pub fn execute(
        &self,
        plan: &Plan,
        maze: &Maze,
        robot: &dyn Robot,
    ) -> Result<Execution, ExecuteError> {
        execute(plan, maze, robot, &self.config.monitor)
    }
}
