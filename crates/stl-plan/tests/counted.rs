//! What runs count, pinned by value and read from outside: avoidable blocked steps and the
//! stopping distance, the unsatisfiable stop, the safe stop's hold, the trajectory signal's
//! columns, and a scored run that crosses an avoided region.

mod outside;

use stl_core::parse;
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::{Cell, CellRect, MapChange, MapEvent, MapEvents, Maze};
use stl_plan::{
    Planner, SimulateOptions, Simulation, SimulationOutcome, StopReason, score, simulate,
    trajectory_signal, trajectory_signal_on,
};
use stl_verify::{Maps, judge};

/// One corridor: the robot drives from (1, 1) to A at (1, 8).
const CORRIDOR: &str = "\
##########
#.......A#
##########";

fn centre(m: &Maze, row: usize, col: usize) -> [f64; 2] {
    m.centre_of(Cell::new(row, col))
}

fn block_at(step: usize, cells: &[(usize, usize)]) -> MapEvents {
    let cells = cells.iter().map(|&(r, c)| Cell::new(r, c)).collect();
    MapEvents::new(vec![MapEvent::new(step, MapChange::Block { cells })])
}

fn blind(m: &Maze, f: &stl_core::Formula, ev: &MapEvents) -> Simulation {
    let options = SimulateOptions {
        mode: stl_plan::ReplanMode::NoReplan,
        ..SimulateOptions::default()
    };
    let robot = Vehicle::new(DynamicsKind::DoubleIntegrator);
    simulate(
        &Planner::plain(),
        m,
        centre(m, 1, 1),
        f,
        ev,
        &robot,
        &options,
    )
    .unwrap()
}

/// The plain planner's closed-loop run from (1, 1) with `robot`, replanning at events.
fn replanning(
    m: &Maze,
    f: &stl_core::Formula,
    ev: &MapEvents,
    robot: &dyn stl_plan::Robot,
) -> Simulation {
    let options = SimulateOptions::default();
    simulate(
        &Planner::plain(),
        m,
        centre(m, 1, 1),
        f,
        ev,
        robot,
        &options,
    )
    .unwrap()
}

/// The steps at which the run stands in `cell`, read from its positions.
fn steps_in(m: &Maze, run: &Simulation, cell: (usize, usize)) -> Vec<usize> {
    (0..run.executed.len())
        .filter(|&t| m.cell_of(run.executed[t]) == Some(Cell::new(cell.0, cell.1)))
        .collect()
}

/// The stopping distance of the definition: one step at the speed of the step into `k`,
/// then braking at 0.5 m/step^2.
fn reach(points: &[[f64; 2]], k: usize) -> f64 {
    let (a, b) = (points[k - 1], points[k]);
    let v = (b[0] - a[0]).hypot(b[1] - a[1]);
    v + v * v / (2.0 * 0.5)
}

#[test]
fn a_blind_run_into_a_cell_closed_far_ahead_counts_every_step_there_as_avoidable() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let f = parse("F[0,60] in(A)").unwrap();
    // At step 2 the robot is near the start; cell (1, 6) is some 50 m ahead.
    let run = blind(&m, &f, &block_at(2, &[(1, 6)]));
    let e = &run.events[0];
    assert_eq!((e.step, e.within_stopping_distance), (2, false));
    let dist = -m
        .rect_shape(&CellRect::single(Cell::new(1, 6)))
        .signed_distance(run.executed[2]);
    assert!(dist > reach(&run.executed, 2), "{dist}");
    // The robot drives on through the closed cell: every step in it is blocked and avoidable.
    let inside = steps_in(&m, &run, (1, 6));
    assert!(!inside.is_empty());
    assert_eq!(run.blocked_steps, inside);
    assert_eq!(run.avoidable_blocked_steps, inside);
    assert_eq!(run.collision, Some(inside[0] - 1));
    assert!(matches!(run.outcome, SimulationOutcome::Violated));
    let maps = Maps::changing(&m, &[(2, e.change.clone())]).unwrap();
    let v = judge(&f, &maps, &run.executed).unwrap();
    assert_eq!(
        (v.blocked_steps.clone(), v.collision),
        (inside.clone(), run.collision)
    );
}

#[test]
fn a_cell_closed_inside_the_braking_distance_is_not_avoidable() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let f = parse("F[0,60] in(A)").unwrap();
    let calm = blind(&m, &f, &MapEvents::new(vec![]));
    // The step before the robot enters (1, 4): it is at speed, a few metres from the cell.
    let s = steps_in(&m, &calm, (1, 4))[0] - 1;
    let run = blind(&m, &f, &block_at(s, &[(1, 4)]));
    let e = &run.events[0];
    assert_eq!(e.step, s);
    let dist = -m
        .rect_shape(&CellRect::single(Cell::new(1, 4)))
        .signed_distance(run.executed[s]);
    assert!(
        dist <= reach(&run.executed, s),
        "{dist} > {}",
        reach(&run.executed, s)
    );
    assert!(e.within_stopping_distance);
    let inside = steps_in(&m, &run, (1, 4));
    assert_eq!(inside[0], s + 1);
    assert_eq!(run.blocked_steps, inside);
    assert!(run.avoidable_blocked_steps.is_empty());
}

/// A robot that follows its reference but stands in cell (2, 2) at step 3: a prefix that
/// breaks `G !in(C)` whatever comes after.
struct StrayAtThree([f64; 2]);

impl stl_plan::Robot for StrayAtThree {
    fn name(&self) -> &str {
        "stray"
    }

    fn follow(&self, nominal: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, stl_dynamics::DynamicsError> {
        let mut p = nominal.to_vec();
        if p.len() > 3 {
            p[3] = self.0;
        }
        Ok(p)
    }
}

#[test]
fn a_prefix_that_already_breaks_the_formula_is_an_unsatisfiable_stop() {
    // The corridor with a side cell (2, 2) off the route: region C.
    let mut m = Maze::from_text("##########\n#.......A#\n##.#######\n##########", 12.0).unwrap();
    m.add_region(stl_maze::Region {
        name: "C".into(),
        label: "busy".into(),
        rect: CellRect::single(Cell::new(2, 2)),
    })
    .unwrap();
    let f = parse("F[0,60] in(A) & G[0,60] !in(C)").unwrap();
    // A cell on the route closes at step 5; the replan finds the formula broken at step 3.
    let robot = StrayAtThree(centre(&m, 2, 2));
    let ev = block_at(5, &[(1, 6)]);
    let run = replanning(&m, &f, &ev, &robot);
    let SimulationOutcome::Stopped { step, reason } = &run.outcome else {
        panic!("{:?}", run.outcome);
    };
    assert_eq!((*step, reason), (5, &StopReason::Unsatisfiable));
    assert!(!run.satisfied);
    assert!(
        !judge(&f, &Maps::fixed(&m), &run.executed[..61])
            .unwrap()
            .satisfied
    );
}

#[test]
fn a_safe_stop_holds_where_the_robot_stood() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let f = parse("F[0,60] in(A)").unwrap();
    // The only way to A closes at step 6, far ahead: no plan is left, the robot stops.
    let ev = block_at(6, &[(1, 6)]);
    let robot = Vehicle::new(DynamicsKind::DoubleIntegrator);
    let run = replanning(&m, &f, &ev, &robot);
    let SimulationOutcome::Stopped {
        step: 6,
        reason: StopReason::NoPlan { .. },
    } = &run.outcome
    else {
        panic!("{:?}", run.outcome);
    };
    // It brakes within its stopping distance and comes to rest by where it stood at step 6
    // (within a twelfth of a cell).
    let here = run.executed[6];
    let limit = reach(&run.executed, 6);
    for p in &run.executed[6..] {
        assert!(
            (p[0] - here[0]).hypot(p[1] - here[1]) <= limit,
            "{p:?} strays from {here:?}"
        );
    }
    let last = *run.executed.last().unwrap();
    assert!(
        (last[0] - here[0]).hypot(last[1] - here[1]) < 1.0,
        "{here:?} -> {last:?}"
    );
    assert!(run.blocked_steps.is_empty() && run.collision.is_none());
}

#[test]
fn the_trajectory_signal_columns_by_hand() {
    // Steps of (3, 0) then (0, 4), then back (-3, 0): central differences, one-sided at ends.
    let s = trajectory_signal(&[[0.0, 0.0], [3.0, 0.0], [3.0, 4.0], [0.0, 4.0]]).unwrap();
    assert_eq!(s.column("x").unwrap(), &[0.0, 3.0, 3.0, 0.0]);
    assert_eq!(s.column("y").unwrap(), &[0.0, 0.0, 4.0, 4.0]);
    assert_eq!(s.column("vx").unwrap(), &[3.0, 1.5, -1.5, -3.0]);
    assert_eq!(s.column("vy").unwrap(), &[0.0, 2.0, 2.0, 0.0]);
    assert_eq!(s.column("speed").unwrap(), &[3.0, 2.5, 2.5, 3.0]);
    // Clearance: the distance to the nearest wall cell or the border (12 m cells).
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let s = trajectory_signal_on(&m, &[[18.0, 18.0], [20.0, 15.0]], true).unwrap();
    assert_eq!(s.column("clearance").unwrap(), &[6.0, 3.0]);
    assert!(
        trajectory_signal_on(&m, &[[18.0, 18.0]], false)
            .unwrap()
            .column("clearance")
            .is_none()
    );
}

#[test]
fn a_scored_run_that_crosses_an_avoided_region_fails() {
    let mut m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    m.add_region(stl_maze::Region {
        name: "C".into(),
        label: "busy".into(),
        rect: CellRect::single(Cell::new(1, 4)),
    })
    .unwrap();
    let f = parse("F[0,60] in(A) & G[0,60] !in(C)").unwrap();
    // C blocks the only way: no plan avoids it.
    let e = Planner::plain().plan(&m, centre(&m, 1, 1), &f).unwrap_err();
    assert!(matches!(e, stl_plan::PlanError::NoPlan { .. }), "{e}");
    // A run straight through C, judged against a plan for reaching A alone ...
    let plan = Planner::plain()
        .plan(&m, centre(&m, 1, 1), &parse("F[0,60] in(A)").unwrap())
        .unwrap();
    let through = plan.nominal.clone();
    let mut avoiding = plan.clone();
    avoiding.formula = f.clone();
    // ... meets the reach alone, and fails once C must be avoided: by score and from outside.
    let reached = score(&plan, &m, "log", through.clone(), &Default::default()).unwrap();
    outside::exec_met(&plan, &m, &reached);
    let crossed = score(&avoiding, &m, "log", through.clone(), &Default::default()).unwrap();
    assert!(!crossed.success && crossed.executed_robustness < 0.0);
    assert!(!judge(&f, &Maps::fixed(&m), &through).unwrap().satisfied);
}

#[test]
fn a_cell_freed_while_the_robot_stands_in_it_stops_counting_at_the_events_own_step() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let f = parse("F[0,60] in(A)").unwrap();
    let closed = blind(&m, &f, &block_at(2, &[(1, 6)]));
    let inside = steps_in(&m, &closed, (1, 6));
    assert!(inside.len() >= 2, "{inside:?}");
    // The blind robot drives into the closed cell; it opens again at its second step there.
    let s = inside[1];
    let cells = vec![Cell::new(1, 6)];
    let ev = MapEvents::new(vec![
        MapEvent::new(
            2,
            MapChange::Block {
                cells: cells.clone(),
            },
        ),
        MapEvent::new(s, MapChange::Free { cells }),
    ]);
    let run = blind(&m, &f, &ev);
    assert_eq!(run.events[1].step, s);
    assert_eq!(
        run.executed, closed.executed,
        "a blind run drives the same way"
    );
    // Blocked at the steps before the free event's own step, not at it.
    assert_eq!(run.blocked_steps, vec![inside[0]]);
    let changes: Vec<_> = run
        .events
        .iter()
        .map(|e| (e.step, e.change.clone()))
        .collect();
    let v = judge(&f, &Maps::changing(&m, &changes).unwrap(), &run.executed).unwrap();
    assert_eq!(v.blocked_steps, run.blocked_steps);
}
