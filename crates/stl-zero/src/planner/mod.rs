//! The planner: parse -> PNF -> DNF -> rank branches -> decompose -> schedule -> generate ->
//! check, with fallback to the next-ranked branch.

#[cfg(feature = "learned")]
mod learned;
mod schedule;
mod seams;

#[cfg(feature = "learned")]
pub use learned::{LearnedGenerator, LearnedTravelTime, default_models, request_task, smooth};

use std::time::Instant;

use serde::{Deserialize, Serialize};
use stl_branch::{
    BranchError, BranchScore, BranchSelector, HeuristicSelector, SelectionContext, decompose, dnf,
};
use stl_core::{Formula, Monitor, MonitorOptions, Signal, StlError, pnf};
use stl_dynamics::{ModelKind, Vehicle};
use stl_maze::Maze;
use thiserror::Error;

pub use schedule::{Schedule, ScheduledTask, TravelOverrides, schedule};
pub use seams::{
    AvoidWindow, BfsTravelTime, Generated, GenerationRequest, GeometricGenerator,
    TrajectoryGenerator, TravelTime, Visit, bfs_path_length, bfs_path_lengths,
};

/// Why planning failed.
#[derive(Debug, Error)]
pub enum PlanError {
    /// The formula text does not parse.
    #[error(transparent)]
    Parse(#[from] stl_core::ParseError),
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
    /// DNF, ranking (every branch unreachable) or an unknown region.
    #[error(transparent)]
    Branch(#[from] BranchError),
    /// The formula cannot be evaluated on the map (an unknown region, say).
    #[error(transparent)]
    Stl(#[from] StlError),
    /// Every branch tried failed; each attempt says why.
    #[error("no branch gave a valid plan ({} tried): {}", attempts.len(), attempts.iter().map(|a| format!("[{}] {}", a.branch, a.outcome)).collect::<Vec<_>>().join("; "))]
    NoPlan {
        /// The branches tried.
        attempts: Vec<Attempt>,
    },
}

/// Planner settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Largest DNF accepted.
    pub max_branches: usize,
    /// Branches tried before giving up (at least 1).
    pub branch_budget: usize,
    /// Largest formula horizon accepted, in steps.
    pub max_horizon: usize,
    /// Rounds of re-scheduling with the generated legs' real durations.
    pub repair_rounds: usize,
    /// Semantics for the checks.
    pub monitor: MonitorOptions,
    /// Margin (metres) that a trajectory of the primary generator must keep when a fallback
    /// generator stands behind it: nominal robustness above it and every point at least this
    /// far from obstacles, so that tracking errors do not undo a barely passing plan. The
    /// fallback's (or a lone generator's) trajectories need only pass (margin 0).
    pub primary_margin: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            max_branches: 256,
            branch_budget: 3,
            max_horizon: 2000,
            repair_rounds: 3,
            monitor: MonitorOptions::default(),
            primary_margin: 0.0,
        }
    }
}

/// One branch the planner tried.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// The branch, as text.
    pub branch: String,
    /// `ok`, or why it was dropped.
    pub outcome: String,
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

/// A plan: the branch used, its schedule, the nominal trajectory and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The original formula.
    pub formula: String,
    /// The selected branch.
    pub branch: String,
    /// Its index in the DNF.
    pub branch_index: usize,
    /// Whether the branch is an exact rewrite (not a strengthening).
    pub branch_exact: bool,
    /// Its score terms.
    pub score: BranchScore,
    /// The ranking, explained (one line per branch).
    pub ranking: String,
    /// The schedule of the branch.
    pub schedule: Schedule,
    /// The nominal trajectory, one position per step.
    pub nominal: Vec<[f64; 2]>,
    /// Robustness of the original formula on the nominal trajectory.
    pub nominal_robustness: f64,
    /// Whether the nominal trajectory is collision-free (always, for a returned plan).
    pub nominal_collision_free: bool,
    /// The branches tried, in order, with their outcome.
    pub attempts: Vec<Attempt>,
    /// Time per stage.
    pub timings: StageTimings,
    /// Names of the selector, travel-time estimate and the generator whose trajectory this is
    /// (the fallback's name when the primary generator's candidates all failed the check).
    pub components: [String; 3],
}

/// The plan executed by a tracking controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// The motion model.
    pub dynamics: ModelKind,
    /// Executed positions.
    pub executed: Vec<[f64; 2]>,
    /// Robustness of the original formula on the executed trajectory.
    pub executed_robustness: f64,
    /// Whether the executed trajectory is collision-free.
    pub collision_free: bool,
    /// Collision-free and positive robustness.
    pub success: bool,
}

/// The zero-shot planner. The planner never sees the dynamics that will execute its plan.
///
/// `Planner::default()` is the paper's pipeline where the `learned` feature is on (the
/// default): heuristic branch selection, the learned time predictor for the schedule (BFS
/// estimates when its times leave no schedule inside the windows), the trajectory Transformer
/// for generation, and the nominal check with fallback (to the geometric generator, then to the
/// next branch). [`Planner::plain`] is BFS timing with the geometric
/// generator, no learned parts.
///
/// ```
/// use stl_maze::Maze;
/// use stl_zero::Planner;
/// let maze = Maze::from_text("#######\n#A....#\n#.###.#\n#....B#\n#######", 12.0).unwrap();
/// let planner = Planner::default();
/// let plan = planner.plan_text(&maze, [66.0, 42.0], "F[0,60] (in(A) | in(B))").unwrap();
/// assert!(plan.nominal_robustness > 0.0);
/// assert_eq!(plan.branch, "F[0,60] in(B)"); // B is the start's own corner
/// ```
pub struct Planner {
    /// Branch selection seam.
    pub selector: Box<dyn BranchSelector + Send + Sync>,
    /// Travel-time seam.
    pub travel: Box<dyn TravelTime>,
    /// Used when no schedule fits the windows with `travel`'s estimates.
    pub travel_fallback: Option<Box<dyn TravelTime>>,
    /// Generation seam.
    pub generator: Box<dyn TrajectoryGenerator>,
    /// Tried when every candidate of `generator` fails the nominal check.
    pub fallback: Option<Box<dyn TrajectoryGenerator>>,
    /// Settings.
    pub config: PlannerConfig,
}

impl Default for Planner {
    fn default() -> Self {
        #[cfg(feature = "learned")]
        if let Some((travel, generator)) = learned::default_models() {
            return Planner {
                travel: Box::new(travel),
                travel_fallback: Some(Box::new(BfsTravelTime::default())),
                generator: Box::new(generator),
                fallback: Some(Box::new(GeometricGenerator::default())),
                config: PlannerConfig {
                    primary_margin: DEFAULT_PRIMARY_MARGIN,
                    ..PlannerConfig::default()
                },
                ..Planner::plain()
            };
        }
        Planner::plain()
    }
}

/// The default planner's [`PlannerConfig::primary_margin`], metres.
pub const DEFAULT_PRIMARY_MARGIN: f64 = 1.0;

fn micros(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e6
}

/// A trajectory as a signal: `x`, `y`, and the finite-difference velocity `vx`, `vy` and
/// `speed` in metres per step, so that formulas may also constrain speed.
pub fn trajectory_signal(points: &[[f64; 2]]) -> Result<Signal, StlError> {
    let (names, cols) = kinematic_columns(points);
    Signal::new(names, cols)
}

/// [`trajectory_signal`] plus, when `with_clearance`, a `clearance` component: the distance to
/// the nearest obstacle cell or map border (`Maze::obstacle_distance`), so that formulas such as
/// `G[0,50] clearance > 2` ask for a safety margin.
pub fn trajectory_signal_on(
    maze: &Maze,
    points: &[[f64; 2]],
    with_clearance: bool,
) -> Result<Signal, StlError> {
    let (mut names, mut cols) = kinematic_columns(points);
    if with_clearance {
        names.push("clearance".to_string());
        cols.push(points.iter().map(|p| maze.obstacle_distance(*p)).collect());
    }
    Signal::new(names, cols)
}

fn kinematic_columns(points: &[[f64; 2]]) -> (Vec<String>, Vec<Vec<f64>>) {
    let n = points.len();
    let mut cols: Vec<Vec<f64>> = (0..5).map(|_| Vec::with_capacity(n)).collect();
    for t in 0..n {
        let next = points[(t + 1).min(n - 1)];
        let prev = points[t.saturating_sub(1)];
        let span = ((t + 1).min(n - 1) - t.saturating_sub(1)).max(1) as f64;
        let (vx, vy) = ((next[0] - prev[0]) / span, (next[1] - prev[1]) / span);
        cols[0].push(points[t][0]);
        cols[1].push(points[t][1]);
        cols[2].push(vx);
        cols[3].push(vy);
        cols[4].push(vx.hypot(vy));
    }
    let names = ["x", "y", "vx", "vy", "speed"].map(String::from).to_vec();
    (names, cols)
}

/// A branch's schedule, its passing nominal trajectory, the trajectory's robustness and the
/// name of the generator that made it.
type BranchPlan = (Schedule, Vec<[f64; 2]>, f64, &'static str);

/// What the nominal check of every branch shares: the original formula's monitor, its horizon,
/// and whether it reads `clearance`.
#[derive(Clone, Copy)]
struct NominalCheck<'a> {
    monitor: &'a Monitor,
    horizon: usize,
    clearance: bool,
}

fn needs_clearance(f: &Formula) -> bool {
    f.components().iter().any(|c| c == "clearance")
}

impl Planner {
    /// The planner without learned parts: heuristic selection, BFS travel times over a nominal
    /// speed, the geometric generator, no fallback generator.
    pub fn plain() -> Self {
        Planner {
            selector: Box::new(HeuristicSelector::default()),
            travel: Box::new(BfsTravelTime::default()),
            travel_fallback: None,
            generator: Box::new(GeometricGenerator::default()),
            fallback: None,
            config: PlannerConfig::default(),
        }
    }

    /// The default planner with another branch selector.
    pub fn with_selector(selector: Box<dyn BranchSelector + Send + Sync>) -> Self {
        Planner {
            selector,
            ..Planner::default()
        }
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

    /// Plans for a formula tree.
    pub fn plan(&self, maze: &Maze, start: [f64; 2], formula: &Formula) -> Result<Plan, PlanError> {
        let t0 = Instant::now();
        let mut timings = StageTimings::default();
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
        // Resolving the original formula once catches unknown regions up front.
        let monitor = Monitor::new(&pnf(formula), maze, self.config.monitor.clone())?;

        let t = Instant::now();
        let branches = dnf(formula, self.config.max_branches)?;
        timings.dnf_us = micros(t);

        let t = Instant::now();
        let reach = maze
            .bfs(start_cell)
            .map_err(|_| PlanError::StartBlocked(start))?;
        let ranking = self.selector.rank(
            &branches.branches,
            SelectionContext {
                maze,
                reach: &reach,
            },
        )?;
        timings.selection_us = micros(t);

        let check = NominalCheck {
            monitor: &monitor,
            horizon,
            clearance: needs_clearance(formula),
        };
        let mut attempts = Vec::new();
        for candidate in ranking.order.iter().take(self.config.branch_budget.max(1)) {
            let branch_text = candidate.branch.formula.to_string();
            match self.try_branch(maze, start, &candidate.branch.formula, &check, &mut timings) {
                Ok((sched, nominal, rho, generator)) => {
                    attempts.push(Attempt {
                        branch: branch_text.clone(),
                        outcome: "ok".into(),
                    });
                    timings.total_us = micros(t0);
                    return Ok(Plan {
                        formula: formula.to_string(),
                        branch: branch_text,
                        branch_index: candidate.index,
                        branch_exact: candidate.branch.exact,
                        score: candidate.score.clone(),
                        ranking: ranking.explain(),
                        schedule: sched,
                        nominal,
                        nominal_robustness: rho,
                        nominal_collision_free: true,
                        attempts,
                        timings,
                        components: [
                            self.selector.name().to_string(),
                            self.travel.name().to_string(),
                            generator.to_string(),
                        ],
                    });
                }
                Err(why) => attempts.push(Attempt {
                    branch: branch_text,
                    outcome: why,
                }),
            }
        }
        for (r, why) in &ranking.ruled_out {
            attempts.push(Attempt {
                branch: r.branch.formula.to_string(),
                outcome: format!("ruled out: {why}"),
            });
        }
        Err(PlanError::NoPlan { attempts })
    }

    /// Tries the primary generator through all repair rounds, then the fallback generator
    /// through its own.
    fn try_branch(
        &self,
        maze: &Maze,
        start: [f64; 2],
        branch: &Formula,
        check: &NominalCheck<'_>,
        timings: &mut StageTimings,
    ) -> Result<BranchPlan, String> {
        let t = Instant::now();
        let d = decompose(branch).map_err(|e| e.to_string());
        timings.schedule_us += micros(t);
        let d = d?;
        let mut generators: Vec<(&dyn TrajectoryGenerator, f64)> = Vec::new();
        match &self.fallback {
            Some(f) => {
                generators.push((self.generator.as_ref(), self.config.primary_margin.max(0.0)));
                generators.push((f.as_ref(), 0.0));
            }
            None => generators.push((self.generator.as_ref(), 0.0)),
        }
        let mut failures = Vec::new();
        for (generator, margin) in generators {
            match self.try_generator(maze, start, &d, check, generator, margin, timings) {
                Ok(plan) => return Ok(plan),
                Err(e) if failures.is_empty() => failures.push(e),
                Err(e) => failures.push(format!("{}: {e}", generator.name())),
            }
        }
        Err(failures.join("; then "))
    }

    /// Schedule, generate and check with one generator, re-scheduling with the real leg
    /// durations while legs arrive late.
    #[allow(clippy::too_many_arguments)]
    fn try_generator(
        &self,
        maze: &Maze,
        start: [f64; 2],
        d: &stl_branch::Decomposition,
        check: &NominalCheck<'_>,
        generator: &dyn TrajectoryGenerator,
        margin: f64,
        timings: &mut StageTimings,
    ) -> Result<BranchPlan, String> {
        let NominalCheck {
            monitor,
            horizon,
            clearance,
        } = *check;
        let mut overrides = TravelOverrides::new();
        let mut last_failure = String::new();
        for _round in 0..=self.config.repair_rounds {
            let t = Instant::now();
            let sched = schedule(
                d,
                maze,
                start,
                self.travel.as_ref(),
                &overrides,
                self.config.max_horizon,
            );
            // Estimates too long for the windows: schedule with the fallback estimates.
            let sched = match (sched, &self.travel_fallback) {
                (Err(_), Some(fallback)) => schedule(
                    d,
                    maze,
                    start,
                    fallback.as_ref(),
                    &overrides,
                    self.config.max_horizon,
                ),
                (s, _) => s,
            };
            timings.schedule_us += micros(t);
            let sched = sched.map_err(|e| format!("no schedule: {e}"))?;
            let request = GenerationRequest {
                maze,
                start,
                visits: &sched.visits,
                avoid: &sched.avoid,
                horizon: horizon.max(d.horizon()),
            };
            let t = Instant::now();
            let candidates = generator.candidates(&request);
            timings.generate_us += micros(t);
            let mut candidates = match candidates {
                Ok(c) if !c.is_empty() => c,
                Ok(_) => return Err(format!("{}: no trajectory", generator.name())),
                Err(e) => return Err(format!("generation failed: {e}")),
            };
            let t = Instant::now();
            let mut best: Option<(f64, usize)> = None;
            let mut first_failure = None;
            for (i, c) in candidates.iter().enumerate() {
                let collision = maze.first_collision(&c.points);
                let rho = trajectory_signal_on(maze, &c.points, clearance)
                    .and_then(|s| monitor.robustness(&s))
                    .map_err(|e| format!("check failed: {e}"));
                let rho = match rho {
                    Ok(r) => r,
                    Err(e) => {
                        timings.check_us += micros(t);
                        return Err(e);
                    }
                };
                let clear = margin == 0.0
                    || c.points
                        .iter()
                        .all(|p| maze.obstacle_distance(*p) >= margin);
                if collision.is_none() && rho > margin && clear {
                    if best.is_none_or(|(b, _)| rho > b) {
                        best = Some((rho, i));
                    }
                } else if first_failure.is_none() {
                    first_failure = Some(match collision {
                        Some(k) => format!("nominal trajectory collides at step {k}"),
                        None if rho <= 0.0 => {
                            format!("nominal robustness {rho:.3} is not positive")
                        }
                        None if rho <= margin => {
                            format!("nominal robustness {rho:.3} is not above {margin}")
                        }
                        None => format!("nominal trajectory within {margin} m of an obstacle"),
                    });
                }
            }
            timings.check_us += micros(t);
            if let Some((rho, i)) = best {
                let points = candidates.swap_remove(i).points;
                return Ok((sched, points, rho, generator.name()));
            }
            last_failure = first_failure.unwrap_or_default();
            let generated = candidates.swap_remove(0);
            // Late arrivals: learn the real leg durations and schedule again.
            let mut late = false;
            let (mut prev, mut prev_depart) = (None, 0usize);
            for ((v, task), &arrived) in sched
                .visits
                .iter()
                .zip(&sched.tasks)
                .zip(&generated.arrivals)
            {
                if arrived > v.arrive_by {
                    late = true;
                    let e = overrides.entry((prev, task.visit)).or_insert(0.0);
                    *e = e.max((arrived - prev_depart) as f64 + 1.0);
                }
                prev = Some(task.visit);
                prev_depart = v.depart.max(arrived);
            }
            if !late {
                break;
            }
        }
        Err(last_failure)
    }

    /// Executes `plan` with `vehicle` and scores it against the original `formula`.
    pub fn execute(
        &self,
        plan: &Plan,
        maze: &Maze,
        formula: &Formula,
        vehicle: Vehicle,
    ) -> Result<Execution, PlanError> {
        execute(plan, maze, formula, vehicle, &self.config.monitor)
    }
}

/// Executes a plan's nominal trajectory with `vehicle` and scores the rollout.
pub fn execute(
    plan: &Plan,
    maze: &Maze,
    formula: &Formula,
    vehicle: Vehicle,
    options: &MonitorOptions,
) -> Result<Execution, PlanError> {
    let run = vehicle
        .execute(&plan.nominal, Some(maze))
        .map_err(|e| PlanError::NoPlan {
            attempts: vec![Attempt {
                branch: plan.branch.clone(),
                outcome: format!("execution failed: {e}"),
            }],
        })?;
    let executed = run.positions();
    let monitor = Monitor::new(&pnf(formula), maze, options.clone())?;
    let rho = monitor.robustness(&trajectory_signal_on(
        maze,
        &executed,
        needs_clearance(formula),
    )?)?;
    let collision_free = run.collision.is_none();
    Ok(Execution {
        dynamics: vehicle.kind(),
        executed,
        executed_robustness: rho,
        collision_free,
        success: collision_free && rho > 0.0,
    })
}
