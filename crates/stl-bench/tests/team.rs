//! Teams of the team split on their changing maps, judged from outside the planner: each
//! robot's executed trajectory by `stl-verify` on the maps in force at every step (the events
//! at the steps its run reports), the separation measured pair by pair.

use stl_bench::team::{TEAM_SEPARATION, TeamLayout, TeamSpec, team_cases};
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_plan::{
    DEFAULT_PRIORITY_ROUNDS, OnRobot, Planner, ReplanReason, Robot, SimulateOptions, TeamConfig,
    TeamPlanner, simulate_team,
};
use stl_verify::{Maps, judge};

/// The least distance of any two of `paths` at any step, each held at its end.
fn least_gap(paths: &[Vec<[f64; 2]>]) -> f64 {
    let len = paths.iter().map(Vec::len).max().unwrap_or(0);
    let at = |p: &Vec<[f64; 2]>, s: usize| p[s.min(p.len() - 1)];
    let mut least = f64::INFINITY;
    for s in 0..len {
        for (i, a) in paths.iter().enumerate() {
            for b in &paths[i + 1..] {
                let (p, q) = (at(a, s), at(b, s));
                least = least.min((p[0] - q[0]).hypot(p[1] - q[1]));
            }
        }
    }
    least
}

/// Runs team `seed` of `spec` on its changing map with `config` under the motion model `kind`,
/// judges every robot and the separation from outside, and says whether the team planned
/// again at a step no event took effect at.
fn run_judged(spec: &TeamSpec, seed: u64, config: TeamConfig, kind: DynamicsKind) -> bool {
    let case = team_cases(spec, seed).pop().expect("a demonstration");
    assert_eq!(case.seed, seed);
    let members = case
        .changing_members
        .expect("a demonstration on the changing map");
    let planner = TeamPlanner::new(Planner::plain(), config);
    let vehicle = Vehicle::new(kind);
    let robots: Vec<&dyn Robot> = vec![&vehicle; members.len()];
    let options = SimulateOptions {
        on_robot: OnRobot::Wait,
        ..SimulateOptions::default()
    };
    let run = simulate_team(
        &planner,
        &case.maze,
        &members,
        &case.events,
        &robots,
        &options,
    )
    .expect("runs");
    for (m, r) in members.iter().zip(&run.runs) {
        let changes: Vec<_> = r
            .events
            .iter()
            .map(|e| (e.step, e.change.clone()))
            .collect();
        let maps = Maps::changing(&case.maze, &changes).expect("the events apply");
        let verdict = judge(&m.formula, &maps, &r.executed).expect("judged");
        assert!(verdict.met(), "{}: {verdict:?}", m.name);
        assert!(verdict.blocked_steps.is_empty(), "{}", m.name);
    }
    let paths: Vec<_> = run.runs.iter().map(|r| r.executed.clone()).collect();
    let gap = least_gap(&paths);
    assert!(gap >= TEAM_SEPARATION, "two robots came within {gap:.2} m");
    assert!(run.success);
    let event_steps: Vec<usize> = run
        .runs
        .iter()
        .flat_map(|r| r.events.iter().map(|e| e.step))
        .collect();
    run.runs.iter().flat_map(|r| &r.replans).any(|p| {
        matches!(p.reason, ReplanReason::TeamReplan { .. }) && !event_steps.contains(&p.step)
    })
}

#[test]
fn a_robot_stopped_among_32_on_a_changing_maze_plans_again_once_the_others_have_moved() {
    // Team 4 of the 32-robot mazes: after the second closure one robot finds no way round the
    // others and stops. With as many orders for a replan as for the first plan, planning the
    // team again at once finds nothing: the team plans again later, and every robot meets its
    // formula. With the default (more orders for a replan) it already does at the event.
    let spec = TeamSpec {
        layout: TeamLayout::Maze,
        robots: 32,
        size: 64,
        teams: 1,
        closures: 3,
    };
    let few_orders = TeamConfig {
        replan_rounds: DEFAULT_PRIORITY_ROUNDS,
        ..TeamConfig::new(TEAM_SEPARATION)
    };
    let di = DynamicsKind::DoubleIntegrator;
    assert!(
        run_judged(&spec, 4, few_orders, di),
        "no team replan between events"
    );
    run_judged(&spec, 4, TeamConfig::new(TEAM_SEPARATION), di);
}

#[test]
fn a_32_robot_warehouse_team_meets_every_formula_on_its_changing_map_under_the_unicycle() {
    // Team 1 of the 32-robot warehouse floors: a robot stops behind the first closure, and
    // planning the team again takes more orders than the first plan did.
    let spec = TeamSpec {
        layout: TeamLayout::Warehouse,
        robots: 32,
        size: 64,
        teams: 1,
        closures: 3,
    };
    run_judged(
        &spec,
        1,
        TeamConfig::new(TEAM_SEPARATION),
        DynamicsKind::Unicycle,
    );
}
