//! The team split: teams of 2 to 32 robots on braided mazes, rooms joined by doors and
//! warehouse floors, each robot an either-or or a sequence task, windows from a demonstration
//! that is itself collision-free among the robots; run on the fixed map under each motion
//! model and, with closures, on a map whose cells close while the robots drive.
//!
//! ```
//! use stl_bench::team::{TeamLayout, TeamSpec, run_team_split, team_cases};
//! use stl_dynamics::DynamicsKind;
//! use stl_plan::{Planner, TeamConfig, TeamPlanner};
//! let spec = TeamSpec { layout: TeamLayout::Maze, robots: 3, size: 15, teams: 2, closures: 1 };
//! let cases = team_cases(&spec, 0);
//! let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
//! let rows = run_team_split(&planner, &spec, &cases, &[DynamicsKind::DoubleIntegrator]);
//! let row = &rows[0];
//! assert_eq!(row.demonstrations, cases.len());
//! assert!(row.min_separation.is_none_or(|d| d >= 6.0));
//! ```

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use stl_core::parse;
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::{
    Cell, MapChange, MapEvent, MapEvents, Maze, perfect_maze, place_regions, rooms_with_doors,
    warehouse,
};
use stl_plan::{
    ClosestApproach, OnRobot, Planner, Robot, SimulateOptions, TeamConfig, TeamMember, TeamPlanner,
    simulate_team,
};

/// The separation of every team in the split, metres.
pub const TEAM_SEPARATION: f64 = 6.0;

/// Steps per map cell a demonstration's windows allow (loose: the demonstration only has to
/// exist).
const LOOSE_STEPS_PER_CELL: usize = 40;

/// A window is the demonstration's first step in the region times this, plus
/// [`WINDOW_PAD`] steps.
const WINDOW_FACTOR: f64 = 1.25;

/// Steps added to every window.
const WINDOW_PAD: usize = 20;

/// The maps of a team case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TeamLayout {
    /// A braided maze (a quarter of its dead ends opened): one-cell corridors.
    Maze,
    /// Rooms of 3 x 3 cells joined by one-cell doors (some extra doors).
    Rooms,
    /// A warehouse floor: racks two cells deep and five long, one-cell aisles.
    Warehouse,
}

impl TeamLayout {
    /// Every layout.
    pub const ALL: [TeamLayout; 3] = [TeamLayout::Maze, TeamLayout::Rooms, TeamLayout::Warehouse];

    /// Its name in tables.
    pub fn name(self) -> &'static str {
        match self {
            TeamLayout::Maze => "maze",
            TeamLayout::Rooms => "rooms",
            TeamLayout::Warehouse => "warehouse",
        }
    }

    /// The map of side about `size` cells for `seed`.
    fn map(self, size: usize, seed: u64) -> Option<Maze> {
        match self {
            TeamLayout::Maze => perfect_maze(size, size, 12.0, 0.25, seed).ok(),
            TeamLayout::Rooms => {
                let rooms = (size / 4).max(2);
                rooms_with_doors(rooms, rooms, 3, 12.0, 0.3, seed).ok()
            }
            TeamLayout::Warehouse => warehouse(size, size, 5, 12.0).ok(),
        }
    }
}

/// One cell of the split: how many robots on which maps, how many teams and closures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct TeamSpec {
    /// The maps.
    pub layout: TeamLayout,
    /// Robots per team.
    pub robots: usize,
    /// Map side in cells (rooms: about this many).
    pub size: usize,
    /// Teams drawn (seeds 0, 1, ...).
    pub teams: usize,
    /// Cells that close while the team drives (0: the fixed map only).
    pub closures: usize,
}

/// One team of the split: its map, its members with windows from a demonstration on the
/// fixed map, and (with closures) the closures and the members with windows from a
/// demonstration on the changing map.
#[derive(Clone, Debug)]
pub struct TeamCase {
    /// The seed it was drawn with.
    pub seed: u64,
    /// The map.
    pub maze: Maze,
    /// The robots, windows set from the demonstration on the fixed map.
    pub members: Vec<TeamMember>,
    /// The closures (empty without).
    pub events: MapEvents,
    /// The robots, windows set from the demonstration on the changing map (`None` without
    /// closures, or when that demonstration failed).
    pub changing_members: Option<Vec<TeamMember>>,
}

/// A robot's start cell and its two regions.
type Task = (Cell, String, String);

/// Draws the map, regions and tasks of team `seed`: starts at least two cells apart, outside
/// the regions.
fn layout(spec: &TeamSpec, seed: u64) -> Option<(Maze, Vec<Task>)> {
    let mut maze = spec.layout.map(spec.size, seed)?;
    let regions = (spec.size / 3).clamp(6, 24);
    let names = place_regions(&mut maze, regions, 3, &[], seed).ok()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7EA4);
    let mut free: Vec<Cell> = maze
        .free_cells()
        .filter(|c| maze.region_at(*c).is_none())
        .collect();
    let mut starts: Vec<Cell> = Vec::new();
    while starts.len() < spec.robots && !free.is_empty() {
        let c = free.swap_remove(rng.random_range(0..free.len()));
        if starts
            .iter()
            .all(|s| s.row.abs_diff(c.row) + s.col.abs_diff(c.col) >= 2)
        {
            starts.push(c);
        }
    }
    if starts.len() < spec.robots {
        return None;
    }
    let tasks = starts
        .into_iter()
        .map(|c| {
            let a = names[rng.random_range(0..names.len())].clone();
            let b = names[rng.random_range(0..names.len())].clone();
            (c, a, b)
        })
        .collect();
    Some((maze, tasks))
}

/// Robot `k`'s formula: even robots either-or, odd ones a sequence of two visits.
fn formula(k: usize, a: &str, b: &str, wa: usize, wb: usize) -> String {
    if k.is_multiple_of(2) {
        format!("F[0,{}] (in({a}) | in({b}))", wa.max(wb))
    } else {
        format!("F[0,{wa}] in({a}) & F[0,{wb}] in({b})")
    }
}

/// The members for `tasks` with `windows`.
fn members(maze: &Maze, tasks: &[Task], windows: &[(usize, usize)]) -> Vec<TeamMember> {
    tasks
        .iter()
        .zip(windows)
        .enumerate()
        .map(|(k, ((c, a, b), (wa, wb)))| TeamMember {
            name: format!("r{k}"),
            start: maze.centre_of(*c),
            formula: parse(&formula(k, a, b, *wa, *wb)).expect("a formula of the split"),
        })
        .collect()
}

/// The windows a demonstration's trajectories give: 1.25 times the first step in each region
/// plus 20 (the loose window where it never entered).
fn windows_from(maze: &Maze, tasks: &[Task], paths: &[Vec<[f64; 2]>]) -> Vec<(usize, usize)> {
    let loose = LOOSE_STEPS_PER_CELL * maze.rows().max(maze.cols());
    let first_in = |p: &[[f64; 2]], region: &str| {
        let rect = maze.region(region)?.rect;
        p.iter()
            .position(|q| maze.cell_of(*q).is_some_and(|c| rect.contains(c)))
    };
    paths
        .iter()
        .zip(tasks)
        .map(|(p, (_, a, b))| {
            let w = |r: &str| {
                first_in(p, r).map_or(loose, |s| {
                    (s as f64 * WINDOW_FACTOR).ceil() as usize + WINDOW_PAD
                })
            };
            (w(a), w(b))
        })
        .collect()
}

/// `count` closures on the robots' ways: at steps 10, 30, 50, ..., the cell robot `k mod n`
/// reaches 40 steps later in `paths`, where closing it keeps the map connected, the cell lies
/// in no region and within a cell of no robot at the event's step.
fn closures(maze: &Maze, paths: &[Vec<[f64; 2]>], count: usize) -> MapEvents {
    let mut m = maze.clone();
    let mut events = Vec::new();
    let at = |p: &Vec<[f64; 2]>, s: usize| p[s.min(p.len() - 1)];
    for k in 0..count {
        let step = 10 + 20 * k;
        let found = (0..paths.len()).find_map(|offset| {
            let cell = m.cell_of(at(&paths[(k + offset) % paths.len()], step + 40))?;
            let near_robot = paths.iter().any(|q| {
                m.cell_of(at(q, step))
                    .is_some_and(|c| c.row.abs_diff(cell.row) + c.col.abs_diff(cell.col) <= 1)
            });
            let change = MapChange::Block { cells: vec![cell] };
            let mut closed = m.clone();
            let ok = m.is_free(cell)
                && m.region_at(cell).is_none()
                && !near_robot
                && closed.apply(&change).is_ok()
                && closed.free_space_connected();
            ok.then_some((change, closed))
        });
        if let Some((change, closed)) = found {
            m = closed;
            events.push(MapEvent::new(step, change));
        }
    }
    MapEvents::new(events)
}

/// How the split's teams run on a changing map: events wait for a robot to leave the cell.
fn changing_options() -> SimulateOptions {
    SimulateOptions {
        on_robot: OnRobot::Wait,
        ..SimulateOptions::default()
    }
}

/// The teams of `spec` from seed `first` on, those whose demonstration on the fixed map (the
/// plain planner with loose windows) exists; with closures, each also run with loose windows
/// on the changing map (under the double integrator) to set its changing windows.
pub fn team_cases(spec: &TeamSpec, first: u64) -> Vec<TeamCase> {
    let demo_planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(TEAM_SEPARATION));
    let vehicle = Vehicle::new(DynamicsKind::DoubleIntegrator);
    (first..first + spec.teams as u64)
        .filter_map(|seed| {
            let (maze, tasks) = layout(spec, seed)?;
            let loose_steps = LOOSE_STEPS_PER_CELL * maze.rows().max(maze.cols());
            let loose = members(
                &maze,
                &tasks,
                &vec![(loose_steps, loose_steps); tasks.len()],
            );
            let demo = demo_planner.plan(&maze, &loose).ok()?;
            let nominals = demo.nominals();
            let windows = windows_from(&maze, &tasks, &nominals);
            let events = closures(&maze, &nominals, spec.closures);
            let changing_members = (spec.closures > 0)
                .then(|| {
                    let robots: Vec<&dyn Robot> = vec![&vehicle; tasks.len()];
                    let run = simulate_team(
                        &demo_planner,
                        &maze,
                        &loose,
                        &events,
                        &robots,
                        &changing_options(),
                    )
                    .ok()?;
                    let paths: Vec<Vec<[f64; 2]>> =
                        run.runs.iter().map(|r| r.executed.clone()).collect();
                    run.success
                        .then(|| members(&maze, &tasks, &windows_from(&maze, &tasks, &paths)))
                })
                .flatten();
            Some(TeamCase {
                seed,
                members: members(&maze, &tasks, &windows),
                maze,
                events,
                changing_members,
            })
        })
        .collect()
}

/// One row of the team split: one spec, one pipeline, one motion model.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeamRow {
    /// What was run.
    pub spec: TeamSpec,
    /// The motion model.
    pub dynamics: DynamicsKind,
    /// The maps' rows and columns (rooms round the size up to whole rooms).
    pub map_size: Option<(usize, usize)>,
    /// Teams with a demonstration (the denominator of the rates on the fixed map).
    pub demonstrations: usize,
    /// Of those, teams the planner planned.
    pub planned: usize,
    /// Teams in which every robot met its formula and no two came closer than the
    /// separation, per cent of the demonstrations.
    pub all_robots_success: f64,
    /// Robots that met their formulas, per cent of all robots of the demonstrations.
    pub robot_success: f64,
    /// The least distance between two executed robots over every team, metres.
    pub min_separation: Option<f64>,
    /// Teams with a separation violation.
    pub violations: usize,
    /// Time per team plan (one per team, whatever the model), median, milliseconds.
    pub plan_ms_median: f64,
    /// The slowest team plan, milliseconds.
    pub plan_ms_max: f64,
    /// With closures: teams with a demonstration on the changing map.
    pub changing_demonstrations: usize,
    /// Of those, per cent in which every robot met its formula apart from the others.
    pub changing_success: f64,
    /// Steps, over all robots and teams, in closed cells.
    pub changing_blocked_steps: usize,
    /// Those of them in a cell that closed when the robot could still have stopped short of
    /// it ([`stl_plan::Simulation::avoidable_blocked_steps`]).
    pub changing_avoidable_steps: usize,
    /// Teams with a separation violation on the changing map.
    pub changing_violations: usize,
    /// Replans over all robots and teams.
    pub changing_replans: usize,
}

/// What one motion model did over the cases, added up case by case.
#[derive(Default)]
struct Tally {
    planned: usize,
    all_ok: usize,
    robots_ok: usize,
    violations: usize,
    min_separation: Option<f64>,
    changing_teams: usize,
    changing_ok: usize,
    blocked_steps: usize,
    avoidable_steps: usize,
    changing_violations: usize,
    replans: usize,
}

impl Tally {
    /// Counts a closest approach into the least separation.
    fn closest(&mut self, c: Option<ClosestApproach>) {
        if let Some(ClosestApproach { distance: d, .. }) = c {
            self.min_separation = Some(self.min_separation.map_or(d, |m| m.min(d)));
        }
    }
}

/// Runs every case with `planner`, one row per motion model of `kinds`: each team planned once
/// on its fixed map (the plan does not depend on the dynamics) and executed with each model;
/// with closures, run on its changing map with each.
pub fn run_team_split(
    planner: &TeamPlanner,
    spec: &TeamSpec,
    cases: &[TeamCase],
    kinds: &[DynamicsKind],
) -> Vec<TeamRow> {
    let vehicles: Vec<Vehicle> = kinds.iter().map(|&k| Vehicle::new(k)).collect();
    let separation = planner.config().separation;
    let mut micros = Vec::with_capacity(cases.len());
    let mut tallies: Vec<Tally> = kinds.iter().map(|_| Tally::default()).collect();
    for case in cases {
        let t = Instant::now();
        let plan = planner.plan(&case.maze, &case.members);
        micros.push(t.elapsed().as_secs_f64() * 1e6);
        for (vehicle, tally) in vehicles.iter().zip(&mut tallies) {
            let robots: Vec<&dyn Robot> = vec![vehicle; case.members.len()];
            if let Ok(plan) = &plan
                && let Ok(run) = plan.execute(&case.maze, &robots, separation, &Default::default())
            {
                tally.planned += 1;
                tally.all_ok += run.success as usize;
                tally.robots_ok += run.runs.iter().filter(|r| r.success).count();
                tally.violations += !run.kept_apart() as usize;
                tally.closest(run.closest);
            }
            let Some(members) = &case.changing_members else {
                continue;
            };
            tally.changing_teams += 1;
            let options = changing_options();
            if let Ok(sim) = simulate_team(
                planner,
                &case.maze,
                members,
                &case.events,
                &robots,
                &options,
            ) {
                tally.changing_ok += sim.success as usize;
                tally.blocked_steps += sim.blocked_steps();
                tally.changing_violations += !sim.kept_apart() as usize;
                tally.replans += sim.runs.iter().map(|r| r.replans.len()).sum::<usize>();
                tally.avoidable_steps += sim
                    .runs
                    .iter()
                    .map(|r| r.avoidable_blocked_steps.len())
                    .sum::<usize>();
                tally.closest(sim.closest);
            }
        }
    }
    micros.sort_by(f64::total_cmp);
    let pct = |n: usize, of: usize| 100.0 * n as f64 / of.max(1) as f64;
    let robots_total: usize = cases.iter().map(|c| c.members.len()).sum();
    kinds
        .iter()
        .zip(tallies)
        .map(|(&dynamics, t)| TeamRow {
            spec: *spec,
            dynamics,
            map_size: cases.first().map(|c| (c.maze.rows(), c.maze.cols())),
            demonstrations: cases.len(),
            planned: t.planned,
            all_robots_success: pct(t.all_ok, cases.len()),
            robot_success: pct(t.robots_ok, robots_total),
            min_separation: t.min_separation,
            violations: t.violations,
            plan_ms_median: micros.get(micros.len() / 2).copied().unwrap_or(f64::NAN) / 1e3,
            plan_ms_max: micros.last().copied().unwrap_or(f64::NAN) / 1e3,
            changing_demonstrations: t.changing_teams,
            changing_success: pct(t.changing_ok, t.changing_teams),
            changing_blocked_steps: t.blocked_steps,
            changing_avoidable_steps: t.avoidable_steps,
            changing_violations: t.changing_violations,
            changing_replans: t.replans,
        })
        .collect()
}

/// The rows as a Markdown table.
pub fn team_table(rows: &[TeamRow]) -> String {
    let mut out = String::from(
        "| layout | robots | size | dynamics | teams | planned | all robots % | robots % | min sep m | violations | plan ms median / max | closures: teams | all robots % | closed-cell steps (avoidable) | violations | replans |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let closures = if r.spec.closures == 0 {
            "| - | - | - | - | - |".to_string()
        } else {
            format!(
                "| {} ({} closures) | {:.1} | {} ({}) | {} | {} |",
                r.changing_demonstrations,
                r.spec.closures,
                r.changing_success,
                r.changing_blocked_steps,
                r.changing_avoidable_steps,
                r.changing_violations,
                r.changing_replans
            )
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {} | {} | {:.1} / {:.1} {closures}\n",
            r.spec.layout.name(),
            r.spec.robots,
            r.map_size
                .map_or(format!("{0}x{0}", r.spec.size), |(h, w)| format!("{h}x{w}")),
            r.dynamics.short(),
            r.demonstrations,
            r.planned,
            r.all_robots_success,
            r.robot_success,
            r.min_separation
                .map_or("-".to_string(), |d| format!("{d:.2}")),
            r.violations,
            r.plan_ms_median,
            r.plan_ms_max,
        ));
    }
    out
}
