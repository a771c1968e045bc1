//! Four robots on one braided maze: `cargo run --release --example team`. Each robot has its
//! own formula; the team is planned never closer than 6 m, executed under the unicycle, then
//! run again while a cell on the first robot's way closes, the robots replanning together.
//! The team split with its tables is `stl-zero team-bench`.

use stl_zero::maze::{Cell, MapChange, MapEvent, MapEvents, perfect_maze, place_regions};
use stl_zero::plan::{
    OnRobot, Robot, SimulateOptions, TeamConfig, TeamMember, TeamPlanner, simulate_team,
};
use stl_zero::{DynamicsKind, Planner, Vehicle, parse};

fn main() {
    let mut maze = perfect_maze(15, 15, 12.0, 0.25, 3).expect("a maze");
    let regions = place_regions(&mut maze, 4, 4, &[], 3).expect("regions");
    let corners = [
        Cell::new(1, 1),
        Cell::new(1, 13),
        Cell::new(13, 1),
        Cell::new(13, 13),
    ];
    let team: Vec<TeamMember> = corners
        .iter()
        .enumerate()
        .map(|(k, &c)| TeamMember {
            name: format!("r{k}"),
            start: maze.centre_of(c),
            formula: parse(&format!(
                "F[0,400] in({}) & F[0,600] in({})",
                regions[k],
                regions[(k + 1) % 4]
            ))
            .expect("a formula"),
        })
        .collect();
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let plan = planner.plan(&maze, &team).expect("a team plan");
    let vehicle = Vehicle::new(DynamicsKind::Unicycle);
    let robots: Vec<&dyn Robot> = vec![&vehicle; team.len()];
    let run = plan
        .execute(&maze, &robots, 6.0, &Default::default())
        .expect("a run");
    println!(
        "planned in {:.1} ms ({} order(s)); closest executed approach {:.2} m; team {}",
        plan.micros / 1e3,
        plan.rounds,
        run.closest.map_or(f64::INFINITY, |c| c.distance),
        if run.success { "MET" } else { "NOT MET" }
    );
    // Close the cell the first robot is planned to reach at step 60, at step 20.
    let nominal = &plan.nominals()[0];
    let cell = maze
        .cell_of(nominal[60.min(nominal.len() - 1)])
        .expect("on the map");
    let events = MapEvents::new(vec![MapEvent::new(
        20,
        MapChange::Block { cells: vec![cell] },
    )]);
    let options = SimulateOptions {
        on_robot: OnRobot::Wait,
        ..Default::default()
    };
    match simulate_team(&planner, &maze, &team, &events, &robots, &options) {
        Ok(sim) => {
            let replans: usize = sim.runs.iter().map(|r| r.replans.len()).sum();
            println!(
                "cell ({}, {}) closed at step 20: {replans} replan(s), {} step(s) in closed cells, team {}",
                cell.row,
                cell.col,
                sim.blocked_steps(),
                if sim.success { "MET" } else { "NOT MET" }
            );
        }
        Err(e) => println!("cell ({}, {}) closed at step 20: {e}", cell.row, cell.col),
    }
}
