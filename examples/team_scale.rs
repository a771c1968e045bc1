//! Teams on braided mazes: `cargo run --release --example team_scale -- ROBOTS SIZE TEAMS
//! [plain|learned]` plans TEAMS teams of ROBOTS robots on SIZE x SIZE braided mazes (seeds 0,
//! 1, ...), each robot an either-or or a sequence task, executes each team under both
//! dynamics and prints all-robots success, each robot's success, the closest approach and the
//! time per team plan. Without arguments: 4 robots, 21x21, 3 teams.
//!
//! The windows come from a demonstration that is itself collision-free among the robots: the
//! team planned with loose windows (40 steps per map cell), each window then set to 1.25 times
//! the demonstration's first step in the region, plus 20 steps.

use std::time::Instant;

use stl_zero::maze::{Cell, perfect_maze, place_regions};
use stl_zero::plan::{Pipeline, Robot, TeamConfig, TeamMember, TeamPlanner};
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
    let (robots, size, teams) = (arg(0, 4), arg(1, 21), arg(2, 3));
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
}
