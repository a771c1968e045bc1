//! The team planner judged from outside: each robot's nominal and executed trajectories by
//! stl-verify's own reading of its formula and the map, and the separation by the distances
//! of the trajectories themselves, step by step.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::{Cell, Maze, perfect_maze, place_regions};
use stl_plan::{
    Planner, Reservations, Robot, SpaceTimeGenerator, TeamConfig, TeamError, TeamMember,
    TeamPlanner,
};
use stl_verify::{Maps, judge};

fn member(name: &str, start: [f64; 2], formula: &str) -> TeamMember {
    TeamMember {
        name: name.into(),
        start,
        formula: stl_core::parse(formula).unwrap(),
    }
}

/// The smallest distance between two paths at any step, each held at its end.
fn gap(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let n = a.len().max(b.len());
    (0..n)
        .map(|s| {
            let (p, q) = (a[s.min(a.len() - 1)], b[s.min(b.len() - 1)]);
            (p[0] - q[0]).hypot(p[1] - q[1])
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every robot's trajectory meets its formula on the map (stl-verify) and every pair keeps
/// `separation` at every step.
fn assert_team_ok(maze: &Maze, team: &[TeamMember], paths: &[Vec<[f64; 2]>], separation: f64) {
    let maps = Maps::fixed(maze);
    for (m, p) in team.iter().zip(paths) {
        let verdict = judge(&m.formula, &maps, p).unwrap();
        assert!(
            verdict.met(),
            "{} does not meet {}: {verdict:?}",
            m.name,
            m.formula
        );
    }
    for i in 0..paths.len() {
        for j in i + 1..paths.len() {
            let d = gap(&paths[i], &paths[j]);
            assert!(d >= separation, "robots {i} and {j} come within {d:.2} m");
        }
    }
}

/// Two robots at the ends of a one-cell corridor (row 0) swap ends through its one bay (row
/// 1, column `bay`): planned, executed apart under both dynamics, each meeting its formula.
fn swap_through_bay(map: &str, bay: usize) {
    let maze = Maze::from_text(map, 12.0).unwrap();
    let east_end = maze.cols() as f64 * 12.0 - 6.0;
    let team = [
        member("east", [6.0, 6.0], "F[0,120] in(B)"),
        member("west", [east_end, 6.0], "F[0,120] in(A)"),
    ];
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let plan = planner.plan(&maze, &team).unwrap();
    let nominals = plan.nominals();
    assert_team_ok(&maze, &team, &nominals, 6.0);
    // One of them steps into the bay while the other passes.
    let bay = Cell::new(1, bay);
    assert!(
        nominals
            .iter()
            .any(|p| p.iter().any(|q| maze.cell_of(*q) == Some(bay)))
    );
    for kind in [DynamicsKind::DoubleIntegrator, DynamicsKind::Unicycle] {
        let vehicle = Vehicle::new(kind);
        let robots: Vec<&dyn Robot> = vec![&vehicle, &vehicle];
        let run = plan
            .execute(&maze, &robots, 6.0, &Default::default())
            .unwrap();
        let executed: Vec<_> = run.runs.iter().map(|r| r.executed.clone()).collect();
        assert_team_ok(&maze, &team, &executed, 6.0);
        assert!(run.success && run.kept_apart());
    }
}

#[test]
fn two_robots_swap_the_ends_of_a_one_cell_corridor_through_a_bay_near_one_end() {
    // The bay beside the sixth of seven cells: two cells from one robot, five from the other.
    swap_through_bay("A.....B\n#####.#", 5);
}

#[test]
fn two_robots_swap_the_ends_of_a_one_cell_corridor_through_a_bay_in_the_middle() {
    // Three cells from each: whoever goes first must wait for the other to reach the bay.
    swap_through_bay("A.....B\n###.###", 3);
}

#[test]
fn two_robots_swap_the_ends_of_a_long_corridor_through_a_bay_in_the_middle() {
    swap_through_bay("A.........B\n#####.#####", 5);
}

#[test]
fn a_corridor_without_a_bay_cannot_be_swapped() {
    let maze = Maze::from_text("A.....B", 12.0).unwrap();
    let team = [
        member("east", [6.0, 6.0], "F[0,120] in(B)"),
        member("west", [78.0, 6.0], "F[0,120] in(A)"),
    ];
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    assert!(matches!(
        planner.plan(&maze, &team),
        Err(TeamError::Robot { .. } | TeamError::NoOrder { .. })
    ));
}

#[test]
fn bad_teams_get_typed_errors() {
    let maze = Maze::from_text("A.....B", 12.0).unwrap();
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    assert!(matches!(planner.plan(&maze, &[]), Err(TeamError::Empty)));
    let close = [
        member("a", [6.0, 6.0], "F[0,50] in(B)"),
        member("b", [14.0, 6.0], "F[0,50] in(B)"),
    ];
    match planner.plan(&maze, &close) {
        Err(TeamError::StartsTooClose { distance, keep, .. }) => {
            assert_eq!(distance, 8.0);
            assert_eq!(keep, 9.0); // 6 m of separation and the 3 m tracking margin
        }
        other => panic!("{other:?}"),
    }
    let zero = TeamPlanner::new(Planner::plain(), TeamConfig::new(0.0));
    let one = [member("a", [6.0, 6.0], "F[0,50] in(B)")];
    assert!(matches!(
        zero.plan(&maze, &one),
        Err(TeamError::BadSeparation(_))
    ));
}

#[test]
fn a_space_time_trajectory_waits_for_a_robot_crossing_its_way() {
    // A robot crosses the corridor's third cell northwards at steps 20 to 40.
    let maze = Maze::from_text("##.##\n.....\n##.##", 12.0).unwrap();
    let mut others = Reservations::new(9.0, 1);
    let crossing: Vec<[f64; 2]> = (0..=60)
        .map(|s| {
            let y = (6.0 + (s as f64 - 20.0).clamp(0.0, 20.0) * 1.2).min(30.0);
            [30.0, y]
        })
        .collect();
    others.reserve(0, crossing.clone());
    let planner = Planner::builder()
        .generator(SpaceTimeGenerator::new(std::sync::Arc::new(others.clone())))
        .build();
    let maze = {
        let mut m = maze;
        m.add_region(stl_maze::Region {
            name: "B".into(),
            label: "goal".into(),
            rect: stl_maze::CellRect::single(Cell::new(1, 4)),
        })
        .unwrap();
        m
    };
    let plan = planner.plan(
        &maze,
        [6.0, 18.0],
        &stl_core::parse("F[0,100] in(B)").unwrap(),
    );
    let plan = plan.unwrap();
    assert!(others.conflict(&plan.nominal).is_none());
    assert!(gap(&plan.nominal, &crossing) >= 9.0);
}

/// Random teams of four on 15x15 braided mazes, either-or and sequence tasks with loose
/// windows: every plan the planner returns is met and kept apart, nominal and executed.
#[test]
fn random_teams_keep_apart_and_meet_their_formulas() {
    let mut planned = 0;
    for seed in 0..6u64 {
        let mut maze = perfect_maze(15, 15, 12.0, 0.3, seed).unwrap();
        let names = place_regions(&mut maze, 6, 3, &[], seed).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut free: Vec<Cell> = maze
            .free_cells()
            .filter(|c| maze.region_at(*c).is_none())
            .collect();
        free.shuffle(&mut rng);
        let mut starts: Vec<Cell> = Vec::new();
        for c in free {
            let apart = starts
                .iter()
                .all(|s| s.row.abs_diff(c.row) + s.col.abs_diff(c.col) >= 2);
            if apart {
                starts.push(c);
            }
            if starts.len() == 4 {
                break;
            }
        }
        let team: Vec<TeamMember> = starts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let a = &names[rng.random_range(0..names.len())];
                let b = &names[rng.random_range(0..names.len())];
                let f = if i % 2 == 0 {
                    format!("F[0,200] (in({a}) | in({b}))")
                } else {
                    format!("F[0,150] in({a}) & F[0,260] in({b})")
                };
                member(&format!("r{i}"), maze.centre_of(*c), &f)
            })
            .collect();
        let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
        let Ok(plan) = planner.plan(&maze, &team) else {
            continue;
        };
        planned += 1;
        assert_team_ok(&maze, &team, &plan.nominals(), 6.0);
        let vehicle = Vehicle::new(DynamicsKind::DoubleIntegrator);
        let robots: Vec<&dyn Robot> = vec![&vehicle; team.len()];
        let run = plan
            .execute(&maze, &robots, 6.0, &Default::default())
            .unwrap();
        let executed: Vec<_> = run.runs.iter().map(|r| r.executed.clone()).collect();
        assert_team_ok(&maze, &team, &executed, 6.0);
    }
    assert!(planned >= 5, "only {planned} of 6 teams planned");
}

/// Two robots on a ring of two-cell-wide corridors; the upper corridor closes at step 4 ahead
/// of the first robot, which replans the long way round past the second: both meet their
/// formulas on the changing map (stl-verify, every step with the map of that step), apart.
#[test]
fn a_team_replans_around_a_closed_corridor_and_keeps_apart() {
    use stl_maze::{MapChange, MapEvent, MapEvents};
    use stl_plan::{OnRobot, ReplanReason, SimulateOptions, simulate_team};
    let maze = Maze::from_text(
        "#########\n#A.....B#\n#.......#\n#..###..#\n#.......#\n#.......#\n#########",
        12.0,
    )
    .unwrap();
    let team = [
        member("r1", maze.centre_of(Cell::new(1, 2)), "F[0,150] in(B)"),
        member("r2", maze.centre_of(Cell::new(5, 7)), "F[0,150] in(A)"),
    ];
    let closed = MapChange::Block {
        cells: vec![Cell::new(1, 4), Cell::new(2, 4)],
    };
    let events = MapEvents::new(vec![MapEvent::new(4, closed.clone())]);
    let options = SimulateOptions {
        on_robot: OnRobot::Wait,
        ..Default::default()
    };
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let maps = Maps::changing(&maze, &[(4, closed)]).unwrap();
    for kind in [DynamicsKind::DoubleIntegrator, DynamicsKind::Unicycle] {
        let v = Vehicle::new(kind);
        let robots: Vec<&dyn Robot> = vec![&v, &v];
        let run = simulate_team(&planner, &maze, &team, &events, &robots, &options).unwrap();
        // The first robot's way was cut: it replanned for the collision ahead.
        assert!(matches!(
            run.runs[0].replans.first().map(|r| r.reason),
            Some(ReplanReason::Collision { .. })
        ));
        for (m, r) in team.iter().zip(&run.runs) {
            let verdict = judge(&m.formula, &maps, &r.executed).unwrap();
            assert!(verdict.met(), "{kind:?} {}: {verdict:?}", m.name);
        }
        let d = gap(&run.runs[0].executed, &run.runs[1].executed);
        assert!(d >= 6.0, "{kind:?}: the robots come within {d:.2} m");
        assert!(run.success && run.kept_apart() && run.blocked_steps() == 0);
    }
}

/// Whether `p` lies in region `name` of `maze` (its cells), read off the map by hand.
fn inside(maze: &Maze, name: &str, p: [f64; 2]) -> bool {
    let rect = maze.region(name).unwrap().rect;
    maze.cell_of(p).is_some_and(|c| rect.contains(c))
}

/// A cross of corridors through a 5 x 5 hall H (rows 2 to 6, columns 6 to 10): from C (west)
/// to D (east), from A (north) to B (south).
fn cross() -> Maze {
    Maze::from_text(
        "########A########\n########.########\n######HHHHH######\n######HHHHH######\nC.....HHHHH.....D\n######HHHHH######\n######HHHHH######\n########.########\n########B########",
        12.0,
    )
    .unwrap()
}

#[test]
fn an_exclusive_hall_holds_one_robot_at_a_time() {
    use stl_plan::TeamTask;
    let maze = cross();
    let team = [
        member("r1", maze.centre_of(Cell::new(4, 1)), "F[0,200] in(D)"),
        member("r2", maze.centre_of(Cell::new(1, 8)), "F[0,200] in(B)"),
    ];
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let both_in_hall = |paths: &[Vec<[f64; 2]>]| {
        let n = paths.iter().map(Vec::len).max().unwrap();
        (0..n).any(|s| {
            paths
                .iter()
                .all(|p| inside(&maze, "H", p[s.min(p.len() - 1)]))
        })
    };
    // Without the rule the two share the hall for a while (the rule binds).
    let free = planner.plan(&maze, &team).unwrap();
    assert!(both_in_hall(&free.nominals()));
    let task = TeamTask {
        formula: None,
        exclusive: vec!["H".into()],
    };
    let planned = planner.plan_task(&maze, &team, &task).unwrap();
    let nominals = planned.plan.nominals();
    assert!(!both_in_hall(&nominals));
    assert_team_ok(&maze, &team, &nominals, 6.0);
    let v = Vehicle::new(DynamicsKind::DoubleIntegrator);
    let robots: Vec<&dyn Robot> = vec![&v, &v];
    let run = planned
        .plan
        .execute(&maze, &robots, 6.0, &Default::default())
        .unwrap();
    let executed: Vec<_> = run.runs.iter().map(|r| r.executed.clone()).collect();
    assert!(!both_in_hall(&executed));
    assert_team_ok(&maze, &team, &executed, 6.0);
}

#[test]
fn a_team_formula_is_met_by_the_robot_it_is_assigned_to() {
    use stl_plan::TeamTask;
    let maze = cross();
    // Each robot only has to leave its start; the team must visit A by step 60 (r2 is near)
    // and keep out of B until step 200.
    let team = [
        member("r1", maze.centre_of(Cell::new(4, 1)), "F[0,200] in(C)"),
        member("r2", maze.centre_of(Cell::new(4, 15)), "F[0,200] in(D)"),
        member("r3", maze.centre_of(Cell::new(1, 8)), "F[0,200] in(A)"),
    ];
    let task = TeamTask {
        formula: Some(stl_core::parse("F[0,60] in(A) & G[0,200] !in(B)").unwrap()),
        exclusive: vec![],
    };
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let planned = planner.plan_task(&maze, &team, &task).unwrap();
    // F[0,60] in(A) goes to r3 (one cell from A), the keep-out to all three.
    assert_eq!(planned.assignments[0].robots, vec![2]);
    assert_eq!(planned.assignments[1].robots, vec![0, 1, 2]);
    let nominals = planned.plan.nominals();
    assert_team_ok(&maze, &team, &nominals, 6.0);
    // The team formula read by hand: some robot in A at a step <= 60, none in B by 200.
    let some_in_a = (0..=60).any(|s| {
        nominals
            .iter()
            .any(|p| inside(&maze, "A", p[s.min(p.len() - 1)]))
    });
    let none_in_b = (0..=200).all(|s| {
        nominals
            .iter()
            .all(|p| !inside(&maze, "B", p[s.min(p.len() - 1)]))
    });
    assert!(some_in_a && none_in_b);
}

#[test]
fn team_formulas_that_cannot_be_assigned_get_typed_errors() {
    use stl_plan::{TeamTask, TeamTaskError};
    let maze = cross();
    let team = [member(
        "r1",
        maze.centre_of(Cell::new(4, 1)),
        "F[0,200] in(C)",
    )];
    let planner = TeamPlanner::new(Planner::plain(), TeamConfig::new(6.0));
    let task = |f: &str, exclusive: &[&str]| TeamTask {
        formula: Some(stl_core::parse(f).unwrap()),
        exclusive: exclusive.iter().map(|s| s.to_string()).collect(),
    };
    // Reaching A while keeping out of B in one part: neither one robot's nor every robot's.
    assert!(matches!(
        planner.plan_task(&maze, &team, &task("F[0,60] (in(A) & !in(B))", &[])),
        Err(TeamTaskError::Unsupported(_))
    ));
    // Keeping out of A at some step: "no robot in A" at one step is not every robot's own F.
    assert!(matches!(
        planner.plan_task(&maze, &team, &task("F[0,60] !in(A)", &[])),
        Err(TeamTaskError::Unsupported(_))
    ));
    assert!(matches!(
        planner.plan_task(&maze, &team, &task("F[0,60] in(Q)", &[])),
        Err(TeamTaskError::UnknownRegion(r)) if r == "Q"
    ));
    assert!(matches!(
        planner.plan_task(&maze, &team, &task("F[0,60] in(A)", &["Z"])),
        Err(TeamTaskError::UnknownRegion(r)) if r == "Z"
    ));
}
