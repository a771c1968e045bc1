//! A team on a map that changes while the robots drive: every robot follows its plan; at each
//! map event each robot checks the rest of its plan against the new map and against the
//! others' plans as they are then, and replans around them where the check fails; the verdict
//! per robot and for the team, the separation measured at every step.

use stl_maze::{MapEvent, MapEvents, Maze};

use super::plan::{TeamError, TeamMember, TeamPlan, TeamPlanner, padded_all};
use super::reservations::{ClosestApproach, Conflict, Reservations, closest_approach, keeps};
use crate::execute::Robot;
use crate::planner::Planner;
use crate::simulate::{
    EventTiming, Executor, OtherRobots, ReplanReason, SimulateError, SimulateOptions, Simulation,
    SimulationOutcome,
};

/// What a team did on a changing map.
#[derive(Clone, Debug)]
pub struct TeamSimulation {
    /// The first plan, on the initial map.
    pub plan: TeamPlan,
    /// One run per robot, in the team's order.
    pub runs: Vec<Simulation>,
    /// The closest approach of the executed trajectories.
    pub closest: Option<ClosestApproach>,
    /// The separation asked for, metres.
    pub separation: f64,
    /// Every robot met its formula (collision-free, every step on the map of that step) and
    /// no two came closer than the separation.
    pub success: bool,
}

impl TeamSimulation {
    /// Whether no two robots came closer than the separation.
    pub fn kept_apart(&self) -> bool {
        keeps(self.closest, self.separation)
    }

    /// Steps, over all robots, at which a robot stood in a cell a map event had closed.
    pub fn blocked_steps(&self) -> usize {
        self.runs.iter().map(|r| r.blocked_steps.len()).sum()
    }
}

/// Why a team's simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum TeamSimulateError {
    /// No first plan for the team.
    #[error(transparent)]
    Plan(#[from] TeamError),
    /// A robot's run failed (a bad event, the dynamics).
    #[error("robot {robot}: {error}")]
    Run {
        /// The robot's name.
        robot: String,
        /// Why.
        #[source]
        error: SimulateError,
    },
}

/// The others of robot `me`, their references as they stand (one position per step from
/// step 0).
struct Others<'t> {
    team: &'t TeamPlanner,
    paths: Vec<(usize, Vec<[f64; 2]>)>,
}

impl Others<'_> {
    /// The others' plans from step `k` on, as reservations from step 0.
    fn reserved_after(&self, k: usize) -> Reservations {
        let config = self.team.config();
        let mut r = Reservations::new(config.keep(), config.slack);
        for (j, path) in &self.paths {
            r.reserve(*j, path[k.min(path.len() - 1)..].to_vec());
        }
        r
    }
}

impl OtherRobots for Others<'_> {
    fn conflict(&self, k: usize, points: &[[f64; 2]]) -> Option<Conflict> {
        self.reserved_after(k).conflict(points)
    }

    fn planner_at(&self, k: usize) -> Planner {
        self.team.planner_around(self.reserved_after(k))
    }
}

/// Passes of checks after an event at most: a robot that replans or stops may put itself in
/// the way of one checked before it.
const REVIEW_PASSES: usize = 3;

/// The others of robot `me` among `runs`, their references as they stand now.
fn others_of<'t>(team: &'t TeamPlanner, runs: &[Executor<'_>], me: usize) -> Others<'t> {
    Others {
        team,
        paths: padded_all(runs.iter().map(|r| r.reference().to_vec()).collect())
            .into_iter()
            .enumerate()
            .filter(|&(j, _)| j != me)
            .collect(),
    }
}

/// Steps after an event at which a team with a stopped robot plans again, while one stays
/// stopped and no other event came first: the others have moved on by then and may have
/// cleared its way (a robot stopped in a corridor waits for the convoy to pass).
const RETRY_AFTER: [usize; 7] = [10, 20, 40, 80, 160, 320, 640];

/// Plans every robot of `runs` again from step `k` (the caller's: no earlier than any robot's
/// last event), robot `stuck` first, on the map as it is now; where a plan comes, each robot
/// follows it from then on. Whether the team found one (nothing changes when it did not).
fn replan_team(
    team: &TeamPlanner,
    runs: &mut [Executor<'_>],
    stuck: usize,
    k: usize,
    event: usize,
) -> Result<bool, SimulateError> {
    let states = runs
        .iter()
        .map(|r| r.state_at(k))
        .collect::<Result<Vec<_>, _>>()?;
    let maze = runs[stuck].map().clone();
    let Ok(replanned) = team.replan_from(&maze, &states, stuck) else {
        return Ok(false);
    };
    let reason = ReplanReason::TeamReplan { robot: stuck };
    let nominals = replanned.nominals();
    for ((run, plan), nominal) in runs.iter_mut().zip(&replanned.plans).zip(&nominals) {
        run.adopt(
            k,
            event,
            nominal,
            team.margin_of(plan),
            reason,
            plan.branch.to_string(),
        )?;
    }
    Ok(true)
}

/// A team on the move: each robot's run, in the order the team planned in. Errors name the
/// robot by its index.
struct Moving<'t, 'a> {
    team: &'t TeamPlanner,
    runs: Vec<Executor<'a>>,
    order: &'t [usize],
}

impl Moving<'_, '_> {
    /// Event number `index` for every robot in turn, each checked against the others as they
    /// are then; then every robot checked again; then, while a robot stays stopped, the team
    /// planned again (before the event after it, at step `next`).
    fn event(
        &mut self,
        index: usize,
        event: &MapEvent,
        next: usize,
    ) -> Result<(), (usize, SimulateError)> {
        for &i in self.order {
            let others = others_of(self.team, &self.runs, i);
            self.runs[i]
                .apply_among(event, Some(&others))
                .map_err(|e| (i, e))?;
        }
        self.review(0, index)?;
        // A robot that found no plan around the others: the whole team plans again from where
        // it is, that robot first, and the others make room; at once, then a while later
        // while it stays stopped.
        let at = self
            .runs
            .iter()
            .map(Executor::last_event_step)
            .max()
            .unwrap_or(0);
        for wait in std::iter::once(0).chain(RETRY_AFTER) {
            let k = at + wait;
            let Some(stuck) = self.order.iter().copied().find(|&i| self.runs[i].stopped()) else {
                break;
            };
            if k >= next || k >= self.runs[stuck].executed().len() {
                break;
            }
            if replan_team(self.team, &mut self.runs, stuck, k, index).map_err(|e| (stuck, e))? {
                self.review(k, index)?;
            }
        }
        Ok(())
    }

    /// Every robot checked from step `from` (its last event's step, if later) against the
    /// others as they are now, again while one replans or stops (which changes what the others
    /// must keep clear of), a few passes at most.
    fn review(&mut self, from: usize, event: usize) -> Result<(), (usize, SimulateError)> {
        for _ in 0..REVIEW_PASSES {
            let mut changed = false;
            for &i in self.order {
                let others = others_of(self.team, &self.runs, i);
                let k = self.runs[i].last_event_step().max(from);
                changed |= self.runs[i]
                    .review_among(k, event, &others)
                    .map_err(|e| (i, e))?
                    .is_some();
            }
            if !changed {
                break;
            }
        }
        Ok(())
    }
}

/// Plans `members` on `maze` with `team`, then runs every robot (`robots[i]` drives member
/// `i`) while `events` change the map. At each event, in the order the team planned in, each
/// robot checks the rest of its plan against the new map and the others' plans as they are
/// then (each robot that replanned before it in this event with its new plan) and replans
/// around them where the check fails; then every robot is checked once more against the
/// others as they ended up (one that stopped holds its place). A robot that stopped makes
/// the whole team plan again from where the robots are, that robot first
/// ([`TeamPlanner::replan_from`]), at once and 10, 20, 40, ... 640 steps later while it stays
/// stopped and no other event came first. Events take effect at their steps (a trigger
/// cell belongs to one robot's progress, not a team's); `options` says how often each robot
/// may replan and what an event on a robot's cell does.
///
/// ```
/// use stl_dynamics::{DynamicsKind, Vehicle};
/// use stl_maze::{Cell, MapChange, MapEvent, MapEvents, Maze};
/// use stl_plan::{
///     OnRobot, Planner, Robot, SimulateOptions, TeamConfig, TeamMember, TeamPlanner, simulate_team,
/// };
/// // A ring of two-cell-wide corridors; the north side closes at step 4 ahead of r1.
/// let maze = Maze::from_text(
///     "#########\n#A.....B#\n#.......#\n#..###..#\n#.......#\n#.......#\n#########",
///     12.0,
/// ).unwrap();
/// let member = |name: &str, cell: Cell, goal: &str| TeamMember {
///     name: name.into(),
///     start: maze.centre_of(cell),
///     formula: stl_core::parse(&format!("F[0,150] in({goal})")).unwrap(),
/// };
/// let team = [member("r1", Cell::new(1, 2), "B"), member("r2", Cell::new(5, 7), "A")];
/// let events = MapEvents::new(vec![MapEvent::new(
///     4,
///     MapChange::Block { cells: vec![Cell::new(1, 4), Cell::new(2, 4)] },
/// )]);
/// let v = Vehicle::new(DynamicsKind::DoubleIntegrator);
/// let robots: Vec<&dyn Robot> = vec![&v, &v];
/// let options = SimulateOptions { on_robot: OnRobot::Wait, ..Default::default() };
/// let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
/// let run = simulate_team(&planner, &maze, &team, &events, &robots, &options).unwrap();
/// assert!(run.success && run.kept_apart());
/// assert_eq!(run.runs[0].replans.len(), 1); // r1 went the long way round
/// assert_eq!(run.blocked_steps(), 0);
/// ```
pub fn simulate_team(
    team: &TeamPlanner,
    maze: &Maze,
    members: &[TeamMember],
    events: &MapEvents,
    robots: &[&dyn Robot],
    options: &SimulateOptions,
) -> Result<TeamSimulation, TeamSimulateError> {
    let run_error = |i: usize| {
        let robot = members[i].name.clone();
        move |error: SimulateError| TeamSimulateError::Run { robot, error }
    };
    events.validate(maze).map_err(|e| run_error(0)(e.into()))?;
    let plan = team.plan(maze, members)?;
    let options = SimulateOptions {
        event_timing: EventTiming::Step,
        ..*options
    };
    let base = team.planner();
    let runs = plan
        .nominals()
        .into_iter()
        .zip(&plan.plans)
        .enumerate()
        .map(|(i, (nominal, p))| {
            let robot = *robots.get(i).unwrap_or(&robots[0]);
            Executor::following(
                nominal,
                team.margin_of(p),
                base,
                maze,
                &members[i].formula,
                robot,
                options,
            )
            .map_err(run_error(i))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut moving = Moving {
        team,
        runs,
        order: &plan.order,
    };
    let steps = events.events();
    for (index, event) in steps.iter().enumerate() {
        let next = steps.get(index + 1).map_or(usize::MAX, |e| e.step);
        moving
            .event(index, event, next)
            .map_err(|(i, e)| run_error(i)(e))?;
    }
    let runs = moving.runs;
    let runs = runs
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.finish().map_err(run_error(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let closest = closest_approach(&runs.iter().map(|r| r.executed.clone()).collect::<Vec<_>>());
    let separation = team.config().separation;
    let apart = keeps(closest, separation);
    let success = apart
        && runs
            .iter()
            .all(|r| matches!(r.outcome, SimulationOutcome::Met));
    Ok(TeamSimulation {
        plan,
        runs,
        closest,
        separation,
        success,
    })
}
