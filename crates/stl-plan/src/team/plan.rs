//! Prioritised planning for a team: the robots plan one after another, each around the
//! space-time reservations of those before it; a robot that finds no plan moves up the order
//! and the team plans again.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use stl_core::{Formula, MonitorOptions};
use stl_maze::Maze;

use super::reservations::{ClosestApproach, Reservations, closest_approach, keeps};
use super::separated::Separated;
use super::space_time::{CostCache, SpaceTimeGenerator, cell_steps};
use crate::error::{ExecuteError, GenerationError, PlanError};
use crate::execute::{Execution, Robot, score_formula};
use crate::outcome::{AttemptOutcome, RejectReason};
use crate::planner::{HeldMargin, Plan, Planner};
use crate::tuning::{
    DEFAULT_PRIORITY_ROUNDS, DEFAULT_REPLAN_ROUNDS, DEFAULT_TIME_SLACK, DEFAULT_TRACKING_MARGIN,
    DEPARTURE_DELAYS,
};

/// How a team keeps apart.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeamConfig {
    /// The least distance between any two robots at every step, metres (nominal and
    /// executed).
    pub separation: f64,
    /// Planned on top of the separation, metres, for tracking errors
    /// ([`DEFAULT_TRACKING_MARGIN`]).
    pub margin: f64,
    /// Steps either way of each step that the distance is kept over ([`DEFAULT_TIME_SLACK`]).
    pub slack: usize,
    /// Planning rounds at most ([`DEFAULT_PRIORITY_ROUNDS`]).
    pub rounds: usize,
    /// Planning rounds at most when the team plans again from where the robots are
    /// ([`DEFAULT_REPLAN_ROUNDS`]).
    #[serde(default = "default_replan_rounds")]
    pub replan_rounds: usize,
}

fn default_replan_rounds() -> usize {
    DEFAULT_REPLAN_ROUNDS
}

impl TeamConfig {
    /// Robots at least `separation` metres apart, the other settings at their defaults.
    pub fn new(separation: f64) -> Self {
        TeamConfig {
            separation,
            margin: DEFAULT_TRACKING_MARGIN,
            slack: DEFAULT_TIME_SLACK,
            rounds: DEFAULT_PRIORITY_ROUNDS,
            replan_rounds: DEFAULT_REPLAN_ROUNDS,
        }
    }

    /// The distance the planner keeps: separation plus margin.
    pub fn keep(&self) -> f64 {
        self.separation + self.margin
    }
}

/// One robot of a team: its name, start (at rest) and formula.
#[derive(Clone, Debug, PartialEq)]
pub struct TeamMember {
    /// A name for tables and pictures.
    pub name: String,
    /// Where it starts, at rest.
    pub start: [f64; 2],
    /// What it must meet.
    pub formula: Formula,
}

/// Why a team has no plan.
#[derive(Debug, thiserror::Error)]
pub enum TeamError {
    /// No robot.
    #[error("a team needs at least one robot")]
    Empty,
    /// The separation is not a positive number of metres.
    #[error("the separation must be a positive number of metres, not {0}")]
    BadSeparation(f64),
    /// Two robots start closer than the distance the team plans with (separation and
    /// tracking margin).
    #[error(
        "robots {first} and {second} start {distance:.2} m apart; the team keeps {keep} m (separation and tracking margin)"
    )]
    StartsTooClose {
        /// The first robot's name.
        first: String,
        /// The second robot's name.
        second: String,
        /// Their distance.
        distance: f64,
        /// What the team keeps ([`TeamConfig::keep`]).
        keep: f64,
    },
    /// A robot's own planning failed for a reason no order of the team changes (its start,
    /// its formula, the map).
    #[error("robot {robot}: {error}")]
    Robot {
        /// The robot's name.
        robot: String,
        /// Why.
        #[source]
        error: PlanError,
    },
    /// Every order tried left some robot without a plan.
    #[error("no plan for robot {robot} in {rounds} orders of the team: {error}")]
    NoOrder {
        /// The robot that failed last.
        robot: String,
        /// Orders tried.
        rounds: usize,
        /// Its planner's last word.
        #[source]
        error: PlanError,
    },
}

/// A team's plans, each robot's verified against its own formula by its planner, the team's
/// separation kept at every step of the nominal trajectories.
#[derive(Clone, Debug)]
pub struct TeamPlan {
    /// One plan per robot, in the team's order.
    pub plans: Vec<Plan>,
    /// The priority order that succeeded (robot indices, first planned first).
    pub order: Vec<usize>,
    /// Planning rounds used (1: the first order worked).
    pub rounds: usize,
    /// The closest approach of the nominal trajectories.
    pub closest: Option<ClosestApproach>,
    /// Wall-clock time of the team plan, microseconds.
    pub micros: f64,
}

impl TeamPlan {
    /// The plan of `plans` found in `order` after `rounds` rounds, timed from `t0`.
    fn new(plans: Vec<Plan>, order: Vec<usize>, rounds: usize, t0: Instant) -> Self {
        let mut plan = TeamPlan {
            plans,
            order,
            rounds,
            closest: None,
            micros: 0.0,
        };
        plan.closest = closest_approach(&plan.nominals());
        plan.micros = t0.elapsed().as_secs_f64() * 1e6;
        plan
    }

    /// The nominal trajectories, every one as long as the longest (each held at its end).
    pub fn nominals(&self) -> Vec<Vec<[f64; 2]>> {
        padded_all(self.plans.iter().map(|p| p.nominal.clone()).collect())
    }

    /// Runs every robot's plan with its robot (`robots[i]` drives robot `i`, each on the same
    /// length of reference) and judges each executed trajectory against its own formula and
    /// the map, and the team against the separation.
    pub fn execute(
        &self,
        maze: &Maze,
        robots: &[&dyn Robot],
        separation: f64,
        options: &MonitorOptions,
    ) -> Result<TeamExecution, ExecuteError> {
        let runs = self
            .nominals()
            .iter()
            .zip(&self.plans)
            .zip(robots)
            .map(|((nominal, plan), robot)| {
                let executed = robot.follow(nominal)?;
                score_formula(&plan.formula, maze, robot.name(), executed, options)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(TeamExecution::judge(runs, separation))
    }
}

/// What a team did: each robot's execution and the closest approach of any two.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeamExecution {
    /// One per robot.
    pub runs: Vec<Execution>,
    /// The closest approach of the executed trajectories.
    pub closest: Option<ClosestApproach>,
    /// The separation asked for, metres.
    pub separation: f64,
    /// Every robot met its formula without collision and no two came closer than the
    /// separation.
    pub success: bool,
}

impl TeamExecution {
    /// The verdict on `runs` with `separation`.
    pub fn judge(runs: Vec<Execution>, separation: f64) -> Self {
        let paths: Vec<Vec<[f64; 2]>> = runs.iter().map(|r| r.executed.clone()).collect();
        let closest = closest_approach(&paths);
        let apart = keeps(closest, separation);
        let success = apart && runs.iter().all(|r| r.success);
        TeamExecution {
            runs,
            closest,
            separation,
            success,
        }
    }

    /// Whether no two robots came closer than the separation.
    pub fn kept_apart(&self) -> bool {
        keeps(self.closest, self.separation)
    }
}

/// Every path held at its last point to the length of the longest.
pub(crate) fn padded_all(mut paths: Vec<Vec<[f64; 2]>>) -> Vec<Vec<[f64; 2]>> {
    let len = paths.iter().map(Vec::len).max().unwrap_or(0);
    for p in &mut paths {
        if let Some(&last) = p.last() {
            p.resize(len, last);
        }
    }
    paths
}

/// Plans a team with a single-robot [`Planner`] underneath (any pipeline): prioritised
/// planning with space-time reservations. In the current order each robot plans with its
/// planner, whose generator's trajectories must keep [`TeamConfig::keep`] from the robots
/// planned before it at every step ([`Separated`]) and whose fallback is a
/// [`SpaceTimeGenerator`] around them; robots not yet planned hold their starts for the first
/// steps. A robot that finds no plan moves just before the robot it came too close to (or to
/// the front) and the team plans again, up to [`TeamConfig::rounds`] orders.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::{Planner, TeamConfig, TeamMember, TeamPlanner};
/// // Two robots swap the ends of a corridor (row 0); the bay near its east end lets one pass.
/// let maze = Maze::from_text("A....B\n####.#", 12.0).unwrap();
/// let member = |name: &str, x: f64, goal: &str| TeamMember {
///     name: name.into(),
///     start: [x, 6.0],
///     formula: stl_core::parse(&format!("F[0,80] in({goal})")).unwrap(),
/// };
/// let team = [member("r1", 6.0, "B"), member("r2", 66.0, "A")];
/// let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
/// let plan = planner.plan(&maze, &team).unwrap();
/// assert!(plan.closest.unwrap().distance >= 6.0);
/// ```
#[derive(Clone)]
pub struct TeamPlanner {
    planner: Planner,
    config: TeamConfig,
    /// Costs to goals, shared by every robot's space-time generator.
    costs: CostCache,
}

impl TeamPlanner {
    /// A team planner over `planner` with `config`.
    pub fn new(planner: Planner, config: TeamConfig) -> Self {
        TeamPlanner {
            planner,
            config,
            costs: CostCache::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &TeamConfig {
        &self.config
    }

    /// The single-robot planner underneath.
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The planner of one robot around `reservations`.
    pub fn planner_around(&self, reservations: Reservations) -> Planner {
        // One space-time generator parks the pipeline's trajectories and is the fallback:
        // clones share its table of blocked steps.
        let space_time = self.space_time(reservations);
        let b = self.planner.to_builder();
        let inner = b.generator.clone();
        b.generator(Separated::new(inner, space_time.clone()))
            .fallback(space_time)
            .build()
    }

    /// A space-time generator around `reservations`, sharing the team's costs to goals.
    fn space_time(&self, reservations: Reservations) -> SpaceTimeGenerator {
        SpaceTimeGenerator::new(Arc::new(reservations)).sharing_costs(self.costs.clone())
    }

    /// The margins a robot's plan was accepted with ([`Planner::margin_of`] for a planner
    /// built as the team's robots' are, with the space-time fallback behind it).
    pub(crate) fn margin_of(&self, plan: &Plan) -> HeldMargin {
        self.planner_around(Reservations::default()).margin_of(plan)
    }

    /// The planner of one robot around `reservations` that stands at its start until step
    /// `depart` (0: the pipeline's own generator first, as [`TeamPlanner::planner_around`]).
    fn planner_departing(&self, reservations: Reservations, depart: usize) -> Planner {
        if depart == 0 {
            return self.planner_around(reservations);
        }
        let generator = self.space_time(reservations).departing_at(depart);
        self.planner
            .to_builder()
            .generator(generator.clone())
            .fallback(generator)
            .build()
    }

    /// How long robots not yet planned hold their starts: two cells at the nominal cruise.
    fn start_hold(&self, maze: &Maze) -> usize {
        let cruise = stl_dynamics::SpeedProfile::default().cruise;
        2 * cell_steps(maze, cruise) + self.config.slack
    }

    /// Checks the team before planning: robots, separation, starts at least
    /// [`TeamConfig::keep`] apart.
    fn check(&self, members: &[TeamMember]) -> Result<(), TeamError> {
        if members.is_empty() {
            return Err(TeamError::Empty);
        }
        let d = self.config.separation;
        if !(d.is_finite() && d > 0.0) {
            return Err(TeamError::BadSeparation(d));
        }
        let keep = self.config.keep();
        for (i, a) in members.iter().enumerate() {
            for b in &members[i + 1..] {
                let dist = (a.start[0] - b.start[0]).hypot(a.start[1] - b.start[1]);
                if dist < keep {
                    return Err(TeamError::StartsTooClose {
                        first: a.name.clone(),
                        second: b.name.clone(),
                        distance: dist,
                        keep,
                    });
                }
            }
        }
        Ok(())
    }

    /// Plans every member on `maze`, each from rest at its start.
    ///
    /// First the orders: a robot that finds no plan moves just before the robot it came too
    /// close to (the robots before that keep their plans), or to the front, up to
    /// [`TeamConfig::rounds`] orders. When none works, the first order again, with the robots
    /// before the one that failed standing at their starts a while ([`DEPARTURE_DELAYS`]
    /// cells' worth of steps) so that it can get out of their way first: what two robots
    /// swapping the ends of a corridor need, whoever goes first.
    pub fn plan(&self, maze: &Maze, members: &[TeamMember]) -> Result<TeamPlan, TeamError> {
        self.plan_exclusive(maze, members, &BTreeSet::new())
    }

    /// [`TeamPlanner::plan`] with the regions named in `exclusive` held by one robot at a
    /// time: each robot planned keeps out of them while a robot planned before it is inside.
    pub(crate) fn plan_exclusive(
        &self,
        maze: &Maze,
        members: &[TeamMember],
        exclusive: &BTreeSet<String>,
    ) -> Result<TeamPlan, TeamError> {
        let t0 = Instant::now();
        self.check(members)?;
        let at_rest = vec![[0.0, 0.0]; members.len()];
        let order = (0..members.len()).collect();
        let rounds = self.config.rounds;
        let (plans, order, rounds) =
            self.search_orders(maze, members, &at_rest, order, exclusive, rounds)?;
        Ok(TeamPlan::new(plans, order, rounds, t0))
    }

    /// Plans the robots again from where they are: `states[i]` is robot `i`'s position,
    /// velocity (metres per step) and what its formula still asks; `first` plans first (the
    /// robot that found no plan around the others). The orders and departure delays of
    /// [`TeamPlanner::plan`], up to [`TeamConfig::replan_rounds`] orders, without the check of
    /// the starts (robots in motion may be closer than the planned distance for a moment); the
    /// robots are named by their indices.
    pub fn replan_from(
        &self,
        maze: &Maze,
        states: &[([f64; 2], [f64; 2], Formula)],
        first: usize,
    ) -> Result<TeamPlan, TeamError> {
        let t0 = Instant::now();
        if states.is_empty() {
            return Err(TeamError::Empty);
        }
        let members: Vec<TeamMember> = states
            .iter()
            .enumerate()
            .map(|(i, (start, _, formula))| TeamMember {
                name: i.to_string(),
                start: *start,
                formula: formula.clone(),
            })
            .collect();
        let velocities: Vec<[f64; 2]> = states.iter().map(|s| s.1).collect();
        let first = first.min(states.len() - 1);
        let order = std::iter::once(first)
            .chain((0..states.len()).filter(|&i| i != first))
            .collect();
        let rounds = self.config.replan_rounds;
        let (plans, order, rounds) =
            self.search_orders(maze, &members, &velocities, order, &BTreeSet::new(), rounds)?;
        Ok(TeamPlan::new(plans, order, rounds, t0))
    }

    /// Prioritised planning from `order` on: a robot that finds no plan moves just before the
    /// robot it came too close to (the robots before that keep their plans), or to the front,
    /// up to `rounds` orders; when none works, `order` again with the robots before the first
    /// failure waiting where they are ([`DEPARTURE_DELAYS`]). The plans by team index, the
    /// order that worked and the rounds used.
    fn search_orders(
        &self,
        maze: &Maze,
        members: &[TeamMember],
        velocities: &[[f64; 2]],
        mut order: Vec<usize>,
        exclusive: &BTreeSet<String>,
        rounds: usize,
    ) -> Result<(Vec<Plan>, Vec<usize>, usize), TeamError> {
        let first = order.clone();
        let no_delays = vec![0; members.len()];
        let mut last_error = None;
        let mut first_failure = None;
        let rounds = rounds.max(1);
        let mut tried: BTreeSet<Vec<usize>> = BTreeSet::new();
        let mut reuse: Vec<(usize, Plan)> = Vec::new();
        for round in 1..=rounds {
            tried.insert(order.clone());
            let this = Round {
                order: &order,
                delays: &no_delays,
                exclusive,
                reuse: &reuse,
            };
            match self.plan_in_order(maze, members, velocities, this) {
                Ok(plans) => return Ok((plans, order, round)),
                Err(Failure {
                    position,
                    error,
                    planned,
                }) => {
                    let robot = order[position];
                    // First in the order and still no plan: no other order helps.
                    if position == 0 || is_own_fault(&error) {
                        return Err(TeamError::Robot {
                            robot: members[robot].name.clone(),
                            error,
                        });
                    }
                    // Just before the robot it came too close to, when the error names one
                    // planned before it (the robots before that keep their plans); else, or
                    // when that order was tried, first.
                    let before = blocker(&error)
                        .and_then(|j| order[..position].iter().position(|&r| r == j));
                    let moved_to = |to: usize| {
                        let mut next = order.clone();
                        next.remove(position);
                        next.insert(to, robot);
                        next
                    };
                    let next = moved_to(before.unwrap_or(0));
                    order = if tried.contains(&next) {
                        moved_to(0)
                    } else {
                        next
                    };
                    reuse = planned;
                    first_failure.get_or_insert(position);
                    last_error = Some((robot, error));
                }
            }
        }
        // The first order, the robots before its failure waiting where they are.
        let failed_at = first_failure.unwrap_or(1);
        let cell = cell_steps(maze, stl_dynamics::SpeedProfile::default().corner);
        for (k, cells) in DEPARTURE_DELAYS.iter().enumerate() {
            let mut delays = no_delays.clone();
            for &i in &first[..failed_at] {
                delays[i] = cells * cell;
            }
            let this = Round {
                order: &first,
                delays: &delays,
                exclusive,
                reuse: &[],
            };
            match self.plan_in_order(maze, members, velocities, this) {
                Ok(plans) => return Ok((plans, first, rounds + k + 1)),
                Err(f) => last_error = Some((first[f.position], f.error)),
            }
        }
        let (robot, error) = last_error.expect("a failed round");
        Err(TeamError::NoOrder {
            robot: members[robot].name.clone(),
            rounds: rounds + DEPARTURE_DELAYS.len(),
            error,
        })
    }

    /// Plans the members, each from its start at its velocity, in the round's order; on
    /// failure the position in the order that failed, why, and the plans before it.
    fn plan_in_order(
        &self,
        maze: &Maze,
        members: &[TeamMember],
        velocities: &[[f64; 2]],
        round: Round<'_>,
    ) -> Result<Vec<Plan>, Failure> {
        let Round {
            order,
            delays,
            exclusive,
            reuse,
        } = round;
        let hold = self.start_hold(maze);
        let exclusive: Vec<_> = exclusive
            .iter()
            .filter_map(|name| maze.region(name).map(|r| r.rect))
            .collect();
        let mut planned: Vec<Option<Plan>> = vec![None; members.len()];
        let mut done: Vec<(usize, Plan)> = Vec::with_capacity(order.len());
        for (position, &i) in order.iter().enumerate() {
            // The same robots in the same order before it plan the same (planning is
            // deterministic): the previous round's plans stand.
            if done.len() == position
                && let Some((r, p)) = reuse.get(position)
                && *r == i
            {
                planned[i] = Some(p.clone());
                done.push((i, p.clone()));
                continue;
            }
            let mut reservations = Reservations::new(self.config.keep(), self.config.slack);
            for (j, plan) in planned.iter().enumerate() {
                match plan {
                    Some(p) => {
                        reservations.reserve(j, p.nominal.clone());
                        for &rect in &exclusive {
                            reservations.reserve_exclusive(j, rect, maze.cell_size(), &p.nominal);
                        }
                    }
                    None if j != i => reservations.reserve_until(j, members[j].start, hold),
                    None => {}
                }
            }
            let m = &members[i];
            let plan = match self.planner_departing(reservations, delays[i]).plan_moving(
                maze,
                m.start,
                velocities[i],
                &m.formula,
            ) {
                Ok(plan) => plan,
                Err(error) => {
                    return Err(Failure {
                        position,
                        error,
                        planned: done,
                    });
                }
            };
            planned[i] = Some(plan.clone());
            done.push((i, plan));
        }
        Ok(planned.into_iter().map(|p| p.expect("planned")).collect())
    }
}

/// One round of prioritised planning: the order, each robot's departure delay (by team index),
/// the exclusive regions, and plans of an earlier round that its order's prefix may reuse.
#[derive(Clone, Copy)]
struct Round<'a> {
    order: &'a [usize],
    delays: &'a [usize],
    exclusive: &'a BTreeSet<String>,
    reuse: &'a [(usize, Plan)],
}

/// A round of prioritised planning that left a robot without a plan.
struct Failure {
    /// Its position in the order.
    position: usize,
    /// Its planner's word.
    error: PlanError,
    /// The robots planned before it, in order, with their plans.
    planned: Vec<(usize, Plan)>,
}

/// The robot whose reservation a failed plan came too close to first (the pipeline's
/// generator's word: [`GenerationError::TooClose`]), if the error says.
fn blocker(error: &PlanError) -> Option<usize> {
    let PlanError::NoPlan { attempts } = error else {
        return None;
    };
    attempts.iter().find_map(|a| match &a.outcome {
        AttemptOutcome::Rejected { rejections } => {
            rejections.iter().find_map(|r| match &r.reason {
                RejectReason::Generation {
                    error: GenerationError::TooClose { robot, .. },
                } => Some(*robot),
                _ => None,
            })
        }
        _ => None,
    })
}

/// Whether a planning error comes from the robot's own task, not from the others in its way.
fn is_own_fault(error: &PlanError) -> bool {
    !matches!(error, PlanError::NoPlan { .. })
}
