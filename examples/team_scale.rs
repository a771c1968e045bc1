//! Teams on braided mazes: `cargo run --release --example team_scale -- ROBOTS SIZE TEAMS
//! [plain|learned] [EVENTS]` plans TEAMS teams of ROBOTS robots on SIZE x SIZE braided mazes
//! (seeds 0, 1, ...), each robot an either-or or a sequence task, executes each team under
//! both dynamics and prints all-robots success, each robot's success, the closest approach and
//! the time per team plan. Without arguments: 4 robots, 21x21, 3 teams.
//!
//! With EVENTS > 0 the teams also run on a changing map ([`simulate_team`]): EVENTS cells,
//! each on a robot's way 40 steps after the event (at steps 10, 30, 50, ...), close while the
//! robots drive; each closure keeps the maze connected, lies in no region nor on a robot, and
//! leaves a map on which the team can still be planned from its starts.
//! It prints all-robots success, the steps robots stood in closed cells, the separation
//! violations and the replans.
//!
//! The windows come from a demonstration that is itself collision-free among the robots: the
//! team planned with loose windows (40 steps per map cell), each window then set to 1.25 times
//! the demonstration's first step in the region, plus 20 steps.

use std::time::Instant;

use stl_zero::maze::{Cell, MapChange, MapEvent, MapEvents, perfect_maze, place_regions};
use stl_zero::plan::{
    OnRobot, Pipeline, Robot, SimulateOptions, TeamConfig, TeamMember, TeamPlanner, simulate_team,
};
use stl_zero::{DynamicsKind, Maze, Planner, Vehicle, parse};

const SEPARATION: f64 = 6.0;

/// A small seeded generator (splitmix64), so that the example needs no crate of its own.
struct Draw(u64);

impl Draw {
    fn next(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % n as u64) as usize
    }
}

/// A team's map, regions and robots' (start, region pair): starts at least two cells apart.
fn layout(robots: usize, size: usize, seed: u64) -> (Maze, Vec<(Cell, String, String)>) {
    let mut maze = perfect_maze(size, size, 12.0, 0.25, seed).expect("a maze");
    let names = place_regions(&mut maze, (size / 3).clamp(6, 24), 3, &[], seed).expect("regions");
    let mut draw = Draw(seed);
    let mut free: Vec<Cell> = maze
        .free_cells()
        .filter(|c| maze.region_at(*c).is_none())
        .collect();
    let mut starts: Vec<Cell> = Vec::new();
    while starts.len() < robots && !free.is_empty() {
        let c = free.swap_remove(draw.next(free.len()));
        if starts
            .iter()
            .all(|s| s.row.abs_diff(c.row) + s.col.abs_diff(c.col) >= 2)
        {
            starts.push(c);
        }
    }
    let tasks = starts
        .into_iter()
        .map(|c| {
            let a = names[draw.next(names.len())].clone();
            let b = names[draw.next(names.len())].clone();
            (c, a, b)
        })
        .collect();
    (maze, tasks)
}

fn formula(k: usize, a: &str, b: &str, wa: usize, wb: usize) -> String {
    if k.is_multiple_of(2) {
        format!("F[0,{}] (in({a}) | in({b}))", wa.max(wb))
    } else {
        format!("F[0,{wa}] in({a}) & F[0,{wb}] in({b})")
    }
}

fn members(
    maze: &Maze,
    tasks: &[(Cell, String, String)],
    windows: &[(usize, usize)],
) -> Vec<TeamMember> {
    tasks
        .iter()
        .zip(windows)
        .enumerate()
        .map(|(k, ((c, a, b), (wa, wb)))| TeamMember {
            name: format!("r{k}"),
            start: maze.centre_of(*c),
            formula: parse(&formula(k, a, b, *wa, *wb)).expect("a formula"),
        })
        .collect()
}

/// `count` closures on the robots' ways: at steps 10, 30, 50, ..., the cell robot `k mod n`
/// is planned to reach 40 steps later, where closing it keeps the maze connected, the cell
/// lies in no region and within a cell of no robot at the event's step, and the team can be
/// planned on the map with every closure so far (`feasible`: the task stays possible).
fn closures(
    maze: &Maze,
    nominals: &[Vec<[f64; 2]>],
    count: usize,
    feasible: impl Fn(&Maze) -> bool,
) -> MapEvents {
    let mut m = maze.clone();
    let mut events = Vec::new();
    let at = |p: &Vec<[f64; 2]>, s: usize| p[s.min(p.len() - 1)];
    for k in 0..count {
        let step = 10 + 20 * k;
        let Some(cell) = (0..nominals.len()).find_map(|offset| {
            let path = &nominals[(k + offset) % nominals.len()];
            let cell = m.cell_of(at(path, step + 40))?;
            let near_robot = nominals.iter().any(|q| {
                m.cell_of(at(q, step))
                    .is_some_and(|c| c.row.abs_diff(cell.row) + c.col.abs_diff(cell.col) <= 1)
            });
            let mut closed = m.clone();
            let change = MapChange::Block { cells: vec![cell] };
            let ok = m.is_free(cell)
                && m.region_at(cell).is_none()
                && !near_robot
                && closed.apply(&change).is_ok()
                && closed.free_space_connected()
                && feasible(&closed);
            ok.then_some(cell)
        }) else {
            continue;
        };
        let change = MapChange::Block { cells: vec![cell] };
        m.apply(&change).expect("checked");
        events.push(MapEvent::new(step, change));
    }
    MapEvents::new(events)
}

/// The first step at which `points` stands in `region`.
fn first_in(maze: &Maze, points: &[[f64; 2]], region: &str) -> Option<usize> {
    let rect = maze.region(region)?.rect;
    points
        .iter()
        .position(|p| maze.cell_of(*p).is_some_and(|c| rect.contains(c)))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: usize| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (robots, size, teams, closed) = (arg(0, 4), arg(1, 21), arg(2, 3), arg(4, 0));
    let pipeline: Pipeline = args
        .get(3)
        .map_or("plain", |s| s.as_str())
        .parse()
        .expect("a pipeline");
    let team = TeamPlanner::new(
        Planner::for_pipeline(pipeline).expect("a planner"),
        TeamConfig::new(SEPARATION),
    );
    let loose_planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(SEPARATION));
    let (mut demos, mut planned, mut micros) = (0, 0, Vec::new());
    let mut all_ok = [0usize; 2];
    let mut robot_ok = [0usize; 2];
    let mut violations = [0usize; 2];
    let mut closest = f64::INFINITY;
    // With closures: all-robots successes, steps in closed cells, violations, replans.
    let mut changing = [[0usize; 4]; 2];
    for seed in 0..teams as u64 {
        let (maze, tasks) = layout(robots, size, seed);
        let loose = vec![(40 * size, 40 * size); tasks.len()];
        let Ok(demo) = loose_planner.plan(&maze, &members(&maze, &tasks, &loose)) else {
            continue;
        };
        demos += 1;
        let windows: Vec<(usize, usize)> = demo
            .nominals()
            .iter()
            .zip(&tasks)
            .map(|(p, (_, a, b))| {
                let w = |r: &str| first_in(&maze, p, r).map_or(40 * size, |s| s + s / 4 + 20);
                (w(a), w(b))
            })
            .collect();
        let team_members = members(&maze, &tasks, &windows);
        let t = Instant::now();
        let plan = team.plan(&maze, &team_members);
        micros.push(t.elapsed().as_secs_f64() * 1e6);
        let Ok(plan) = plan else { continue };
        planned += 1;
        for (k, kind) in [DynamicsKind::DoubleIntegrator, DynamicsKind::Unicycle]
            .into_iter()
            .enumerate()
        {
            let v = Vehicle::new(kind);
            let rs: Vec<&dyn Robot> = vec![&v; team_members.len()];
            let run = plan
                .execute(&maze, &rs, SEPARATION, &Default::default())
                .expect("a run");
            all_ok[k] += run.success as usize;
            robot_ok[k] += run.runs.iter().filter(|r| r.success).count();
            violations[k] += !run.kept_apart() as usize;
            closest = closest.min(run.closest.map_or(f64::INFINITY, |c| c.0));
            if closed == 0 {
                continue;
            }
            let events = closures(&maze, &plan.nominals(), closed, |m| {
                team.plan(m, &team_members).is_ok()
            });
            let options = SimulateOptions {
                on_robot: OnRobot::Wait,
                ..Default::default()
            };
            let sim = simulate_team(&team, &maze, &team_members, &events, &rs, &options)
                .expect("a team run");
            changing[k][0] += sim.success as usize;
            changing[k][1] += sim.blocked_steps();
            changing[k][2] += !sim.kept_apart() as usize;
            changing[k][3] += sim.runs.iter().map(|r| r.replans.len()).sum::<usize>();
        }
    }
    micros.sort_by(f64::total_cmp);
    let median = micros.get(micros.len() / 2).copied().unwrap_or(f64::NAN) / 1e3;
    let max = micros.last().copied().unwrap_or(f64::NAN) / 1e3;
    let pct = |n: usize, of: usize| 100.0 * n as f64 / of.max(1) as f64;
    println!(
        "{robots} robots, {size}x{size} braided mazes, {teams} teams, {pipeline} pipeline, separation {SEPARATION} m"
    );
    println!(
        "  demonstrations: {demos}; team plans: {planned} ({:.1}%)",
        pct(planned, demos)
    );
    for (k, name) in ["DI", "UNI"].iter().enumerate() {
        println!(
            "  {name}: all-robots success {:.1}%, robots {:.1}%, teams with a separation violation {}",
            pct(all_ok[k], demos),
            pct(robot_ok[k], demos * robots),
            violations[k]
        );
    }
    println!(
        "  closest executed approach {closest:.2} m; time per team plan median {median:.1} ms, max {max:.1} ms"
    );
    if closed > 0 {
        for (k, name) in ["DI", "UNI"].iter().enumerate() {
            let [ok, blocked, apart, replans] = changing[k];
            println!(
                "  {closed} closures, {name}: all-robots success {:.1}%, steps in closed cells {blocked}, teams with a separation violation {apart}, replans {replans}",
                pct(ok, planned)
            );
        }
    }
}
