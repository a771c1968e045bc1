//! A team on a map that changes while the robots drive: every robot follows its plan; at each
//! map event each robot checks the rest of its plan against the new map and against the
//! others' plans as they are then, and replans around them where the check fails; the verdict
//! per robot and for the team, the separation measured at every step.

use stl_maze::{MapEvents, Maze};

use super::plan::{TeamError, TeamMember, TeamPlan, TeamPlanner, padded_all};
use super::reservations::{Conflict, Reservations, closest_approach, keeps};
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
    /// The closest approach of the executed trajectories: metres, step, the two robots.
    pub closest: Option<(f64, usize, usize, usize)>,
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

/// Plans every robot of `runs` again from the step of the last event, robot `stuck` first, on
/// the map as it is now; where a plan comes, each robot follows it from then on. Nothing changes
/// when the team finds none.
fn replan_team(
    team: &TeamPlanner,
    runs: &mut [Executor<'_>],
    stuck: usize,
    event: usize,
) -> Result<(), SimulateError> {
    let k = runs
        .iter()
        .map(Executor::last_event_step)
        .max()
        .unwrap_or(0);
    let states = runs
        .iter()
        .map(|r| r.state_at(k))
        .collect::<Result<Vec<_>, _>>()?;
    let maze = runs[stuck].map().clone();
    let Ok(plans) = team.replan_from(&maze, &states, stuck) else {
        return Ok(());
    };
    let reason = ReplanReason::TeamReplan { robot: stuck };
    let nominals = padded_all(plans.iter().map(|p| p.nominal.clone()).collect());
    for ((run, plan), nominal) in runs.iter_mut().zip(&plans).zip(&nominals) {
        run.adopt(
            k,
            event,
            nominal,
            team.margin_of(plan),
            reason,
            plan.branch.to_string(),
        )?;
    }
    Ok(())
}

/// Plans `members` on `maze` with `team`, then runs every robot (`robots[i]` drives member
/// `i`) while `events` change the map. At each event, in the order the team planned in, each
/// robot checks the rest of its plan against the new map and the others' plans as they are
/// then (each robot that replanned before it in this event with its new plan) and replans
/// around them where the check fails; then every robot is checked once more against the
/// others as they ended up (one that stopped holds its place). Events take effect at their
/// steps (a trigger cell belongs to one robot's progress, not a team's); `options` says how
/// often each robot may replan and what an event on a robot's cell does.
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
    let mut runs = plan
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
    // Every robot checked against the others as they are now, again while one replans or
    // stops (which changes what the others must keep clear of), a few passes at most.
    let review = |runs: &mut Vec<Executor<'_>>, order: &[usize], event: usize| {
        for _ in 0..REVIEW_PASSES {
            let mut changed = false;
            for &i in order {
                let others = others_of(team, runs, i);
                let k = runs[i].last_event_step();
                changed |= runs[i]
                    .review_among(k, event, &others)
                    .map_err(run_error(i))?
                    .is_some();
            }
            if !changed {
                break;
            }
        }
        Ok::<(), TeamSimulateError>(())
    };
    for (index, event) in events.events().iter().enumerate() {
        for &i in &plan.order {
            let others = others_of(team, &runs, i);
            runs[i]
                .apply_among(event, Some(&others))
                .map_err(run_error(i))?;
        }
        review(&mut runs, &plan.order, index)?;
        // A robot that found no plan around the others: the whole team plans again from where
        // it is, that robot first, and the others make room.
        if let Some(stuck) = plan.order.iter().copied().find(|&i| runs[i].stopped()) {
            replan_team(team, &mut runs, stuck, index).map_err(run_error(stuck))?;
            review(&mut runs, &plan.order, index)?;
        }
    }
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
