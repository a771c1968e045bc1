//! Closed-loop execution on maps that change: replanning with the formula's remaining
//! obligations, the no-replanning baseline, safe stops, and the errors bad events get.

mod common;
mod outside;
use common::LeavesAfterFive;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use stl_core::parse;
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::{Cell, CellRect, MapChange, MapEvent, MapEvents, Maze, MazeError};

use stl_plan::{
    EventTiming, Generated, GenerationError, GenerationRequest, GeometricGenerator, OnRobot,
    Planner, ReplanReason, ReplanResult, Robot, SimulateError, SimulateOptions, SimulationOutcome,
    StopReason, TrajectoryGenerator, simulate,
};

/// Two targets: A at the end of the top corridor, B at the end of the bottom one; the only way
/// between the corridors is the left column.
const FORK: &str = "\
##########
#......A.#
#.########
#......B.#
##########";

/// A loop around two blocks: every cell of rows 1 and 3 and columns 1, 5 and 9 is free.
const LOOP: &str = "\
###########
#....A....#
#.###.###.#
#........B#
###########";

fn at(m: &Maze, row: usize, col: usize) -> [f64; 2] {
    m.centre_of(Cell::new(row, col))
}

fn events(list: Vec<(usize, MapChange)>) -> MapEvents {
    MapEvents::new(
        list.into_iter()
            .map(|(step, change)| MapEvent::new(step, change))
            .collect(),
    )
}

fn block(cells: &[(usize, usize)]) -> MapChange {
    MapChange::Block {
        cells: cells.iter().map(|&(r, c)| Cell::new(r, c)).collect(),
    }
}

fn di() -> Vehicle {
    Vehicle::new(DynamicsKind::DoubleIntegrator)
}

/// The plain planner from `start` with the double integrator and default options.
fn run(
    m: &Maze,
    start: [f64; 2],
    f: &stl_core::Formula,
    ev: &MapEvents,
) -> Result<stl_plan::Simulation, SimulateError> {
    run_with(m, start, f, ev, &SimulateOptions::default())
}

/// [`run`] with `options`.
fn run_with(
    m: &Maze,
    start: [f64; 2],
    f: &stl_core::Formula,
    ev: &MapEvents,
    options: &SimulateOptions,
) -> Result<stl_plan::Simulation, SimulateError> {
    simulate(&Planner::plain(), m, start, f, ev, &di(), options)
}

#[test]
fn a_closed_corridor_switches_the_branch() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A) | F[0,90] in(B)").unwrap();
    let ev = events(vec![(8, block(&[(1, 5)]))]);
    for robot in [di(), Vehicle::new(DynamicsKind::Unicycle)] {
        let run = simulate(
            &Planner::plain(),
            &m,
            at(&m, 1, 1),
            &f,
            &ev,
            &robot,
            &SimulateOptions::default(),
        )
        .unwrap();
        assert_eq!(run.outcome, SimulationOutcome::Met, "{:?}", run.replans);
        outside::run_met(&f, &m, &run);
        assert!(run.blocked_steps.is_empty() && run.collision.is_none());
        assert_eq!(run.replans.len(), 1);
        let r = &run.replans[0];
        assert_eq!((r.step, r.event), (8, 0));
        assert!(matches!(r.reason, ReplanReason::Collision { .. }), "{r:?}");
        // The first plan went for A; the replan takes the other disjunct, with the window
        // shifted by the 8 steps already spent.
        assert_eq!(r.remaining.to_string(), "F[0,82] in(A) | F[0,82] in(B)");
        assert_eq!(
            r.result,
            ReplanResult::Planned {
                branch: "F[0,82] in(B)".into()
            }
        );
        assert!(!run.events[0].plan_still_good);
    }
}

#[test]
fn without_replanning_the_same_run_drives_into_the_closed_cell() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A) | F[0,90] in(B)").unwrap();
    let ev = events(vec![(8, block(&[(1, 5)]))]);
    let baseline = SimulateOptions {
        mode: stl_plan::ReplanMode::NoReplan,
        ..SimulateOptions::default()
    };
    let run = run_with(&m, at(&m, 1, 1), &f, &ev, &baseline).unwrap();
    assert_eq!(run.outcome, SimulationOutcome::Violated);
    assert!(run.replans.is_empty());
    assert!(run.collision.is_some() && !run.blocked_steps.is_empty());
    assert!(
        run.blocked_steps.iter().all(|&t| t >= 8),
        "{:?}",
        run.blocked_steps
    );
}

#[test]
fn a_moved_target_is_followed_and_met_obligations_are_discharged() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,60] in(A) & F[0,160] in(B)").unwrap();
    let first = Planner::plain().plan(&m, at(&m, 3, 1), &f).unwrap();
    let visited_a = first.schedule.visits[0].depart;
    // B moves to the far left of the top row once A has been visited.
    let k = visited_a + 4;
    let ev = events(vec![(
        k,
        MapChange::MoveRegion {
            region: "B".into(),
            to: CellRect::single(Cell::new(1, 1)),
        },
    )]);
    let run = run(&m, at(&m, 3, 1), &f, &ev).unwrap();
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    let r = &run.replans[0];
    assert_eq!(r.reason, ReplanReason::FormulaAtRisk);
    // A is met by the prefix: only B is left, with what is left of its window.
    assert_eq!(r.remaining.to_string(), format!("F[0,{}] in(B)", 160 - k));
    // The robot ends in B's new cell.
    let end = *run.executed.last().unwrap();
    assert_eq!(m.cell_of(end), Some(Cell::new(1, 1)));
    assert_eq!(
        run.final_map.region("B").unwrap().rect.min(),
        Cell::new(1, 1)
    );
}

#[test]
fn a_plan_that_stays_good_is_kept() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    // A cell far from the route closes: no replan.
    let ev = events(vec![(5, block(&[(1, 2)]))]);
    let run = run(&m, at(&m, 3, 1), &f, &ev).unwrap();
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    assert!(run.replans.is_empty() && run.events[0].plan_still_good);
}

#[test]
fn when_no_plan_is_left_the_robot_stops_and_says_why() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    // Both ways into B's corner close.
    let ev = events(vec![(6, block(&[(3, 8), (2, 9)]))]);
    let run = run(&m, at(&m, 3, 1), &f, &ev).unwrap();
    let SimulationOutcome::Stopped { step, reason } = &run.outcome else {
        panic!("{:?}", run.outcome);
    };
    assert_eq!(*step, 6);
    assert!(matches!(reason, StopReason::NoPlan { .. }), "{reason:?}");
    assert!(run.blocked_steps.is_empty() && run.collision.is_none());
    // It holds near where it stood when the event came (braking from the cruise).
    let here = run.executed[6];
    let last = *run.executed.last().unwrap();
    assert!(
        (last[0] - here[0]).hypot(last[1] - here[1]) < 12.0,
        "{here:?} -> {last:?}"
    );
}

#[test]
fn bad_events_are_typed_errors() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    let run = |ev: MapEvents| run(&m, at(&m, 3, 1), &f, &ev);
    // The robot's own cell at step 0.
    match run(events(vec![(0, block(&[(3, 1)]))])) {
        Err(SimulateError::EventOnRobot {
            index: 0,
            step: 0,
            cell,
        }) => {
            assert_eq!(cell, Cell::new(3, 1));
        }
        other => panic!("{other:?}"),
    }
    // An unknown region, and a cell outside the map.
    let e = run(events(vec![(
        3,
        MapChange::RemoveRegion { region: "Q".into() },
    )]))
    .unwrap_err();
    assert!(
        matches!(
            &e,
            SimulateError::Event(MazeError::Event {
                index: 0,
                step: 3,
                ..
            })
        ),
        "{e}"
    );
    let e = run(events(vec![(3, block(&[(9, 9)]))])).unwrap_err();
    assert!(e.to_string().contains("outside"), "{e}");
}

#[test]
fn a_planner_told_the_future_takes_the_open_corridor_from_the_start() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A) | F[0,90] in(B)").unwrap();
    let ev = events(vec![(8, block(&[(1, 5)]))]);
    let foresight = SimulateOptions {
        mode: stl_plan::ReplanMode::Foresight,
        ..SimulateOptions::default()
    };
    let run = run_with(&m, at(&m, 1, 1), &f, &ev, &foresight).unwrap();
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    assert!(run.replans.is_empty());
    // It heads for B at once: down the left column, never towards the closed cell.
    assert!(
        run.executed
            .iter()
            .all(|p| m.cell_of(*p) != Some(Cell::new(1, 3)))
    );
}

#[test]
fn an_event_on_the_robot_waits_until_it_has_left_the_cell() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    let start = at(&m, 3, 1);
    // The robot's own cell at step 0, then a cell it never needs, due before the first one
    // can take effect.
    let ev = events(vec![(0, block(&[(3, 1)])), (1, block(&[(1, 1)]))]);
    let wait = SimulateOptions {
        on_robot: OnRobot::Wait,
        ..SimulateOptions::default()
    };
    let run = run_with(&m, start, &f, &ev, &wait).unwrap();
    let (first, second) = (&run.events[0], &run.events[1]);
    assert_eq!((first.due, second.due), (0, 1));
    assert!(first.step > 0, "{first:?}");
    // It took effect once the robot's last step had cleared the cell, and not before: the
    // robot stood in it until the step before that step's start.
    let inside = |t: usize| m.cell_of(run.executed[t]) == Some(Cell::new(3, 1));
    let k = first.step;
    assert!(k >= 2 && (0..k - 1).all(inside) && !inside(k - 1) && !inside(k));
    // The second waited behind it.
    assert_eq!(second.step, first.step);
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    assert!(run.collision.is_none() && run.blocked_steps.is_empty());
    // Refused by default, as before.
    assert!(matches!(
        run_with(&m, start, &f, &ev, &SimulateOptions::default()),
        Err(SimulateError::EventOnRobot {
            index: 0,
            step: 0,
            ..
        })
    ));
    // An event that never finds the robot gone is still refused: a formula that keeps the
    // robot where it starts.
    let stay = parse("G[0,30] !in(B)").unwrap();
    let parked = run_with(
        &m,
        start,
        &stay,
        &events(vec![(2, block(&[(3, 1)]))]),
        &wait,
    );
    assert!(
        matches!(
            parked,
            Err(SimulateError::EventOnRobot {
                index: 0,
                step: 2,
                ..
            })
        ),
        "{parked:?}"
    );
}

/// `change` due at `step`, brought forward by the robot's reaching `trigger`.
fn triggered(step: usize, change: MapChange, trigger: (usize, usize)) -> MapEvent {
    MapEvent::new(step, change).with_trigger(Cell::new(trigger.0, trigger.1))
}

/// The first step at which `run` stands in `cell`.
fn first_in(m: &Maze, run: &stl_plan::Simulation, cell: (usize, usize)) -> usize {
    let cell = Cell::new(cell.0, cell.1);
    (0..run.executed.len())
        .find(|&t| m.cell_of(run.executed[t]) == Some(cell))
        .expect("the robot passes the cell")
}

#[test]
fn a_triggered_event_comes_when_the_robot_reaches_its_cell() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A) | F[0,90] in(B)").unwrap();
    let start = at(&m, 1, 1);
    let calm = run(&m, start, &f, &events(vec![])).unwrap();
    let s = first_in(&m, &calm, (1, 3));
    assert!(s > 1 && s < 60 && first_in(&m, &calm, (1, 7)) < 60);
    // The corridor to A closes at step 60, or when the robot reaches (1, 3) before that.
    let ev = MapEvents::new(vec![triggered(60, block(&[(1, 5)]), (1, 3))]);
    let run = run(&m, start, &f, &ev).unwrap();
    let e = &run.events[0];
    assert_eq!((e.step, e.due, e.triggered), (s, 60, true));
    // The robot turns back for B, which it then meets.
    assert_eq!(run.replans.len(), 1);
    assert_eq!(run.replans[0].step, s);
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    // By the clock alone the block comes at 60, when the robot already stands in A.
    let step = SimulateOptions {
        event_timing: EventTiming::Step,
        ..SimulateOptions::default()
    };
    let clock = run_with(&m, start, &f, &ev, &step).unwrap();
    let e = &clock.events[0];
    assert_eq!((e.step, e.due, e.triggered), (60, 60, false));
    assert!(e.plan_still_good && clock.replans.is_empty());
    assert_eq!(clock.executed, calm.executed);
}

#[test]
fn a_trigger_brings_an_event_no_earlier_than_the_one_before() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A)").unwrap();
    let start = at(&m, 1, 1);
    // The robot stands in (1, 1) at step 0 and has left it by step 10: the second event's
    // trigger cell is never reached from the first event's step on, the third's never.
    let calm = run(&m, start, &f, &events(vec![])).unwrap();
    assert!(m.cell_of(calm.executed[10]) != Some(Cell::new(1, 1)));
    let ev = MapEvents::new(vec![
        MapEvent::new(10, block(&[(3, 5)])),
        triggered(50, block(&[(3, 3)]), (1, 1)),
        triggered(70, block(&[(3, 1)]), (3, 8)),
    ]);
    let run = run(&m, start, &f, &ev).unwrap();
    let steps: Vec<(usize, bool)> = run.events.iter().map(|e| (e.step, e.triggered)).collect();
    assert_eq!(steps, [(10, false), (50, false), (70, false)]);
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
}

#[test]
fn a_triggered_block_of_the_cell_the_robot_leaves_waits_a_step() {
    let m = Maze::from_text(FORK, 12.0).unwrap();
    let f = parse("F[0,90] in(A)").unwrap();
    let start = at(&m, 1, 1);
    let calm = run(&m, start, &f, &events(vec![])).unwrap();
    // The step the robot enters (1, 3) starts in (1, 2).
    let s = first_in(&m, &calm, (1, 3));
    assert_eq!(m.cell_of(calm.executed[s - 1]), Some(Cell::new(1, 2)));
    // Closing (1, 2) at that step: by the clock the step into it crosses the closed cell ...
    let at_s = events(vec![(s, block(&[(1, 2)]))]);
    assert_eq!(run(&m, start, &f, &at_s).unwrap().collision, Some(s - 1));
    // ... brought forward to it by a trigger, it waits (even where events on the robot are
    // refused) until the robot's step no longer crosses it.
    let ev = MapEvents::new(vec![triggered(s + 20, block(&[(1, 2)]), (1, 3))]);
    let run = run(&m, start, &f, &ev).unwrap();
    let e = &run.events[0];
    assert_eq!((e.step, e.due, e.triggered), (s + 1, s + 20, true));
    assert!(run.collision.is_none() && run.blocked_steps.is_empty());
    assert_eq!(run.executed, calm.executed);
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
}

#[test]
fn a_waiting_block_that_comes_as_the_robot_leaves_its_cell_waits_a_step() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    let start = at(&m, 3, 1);
    let calm = run(&m, start, &f, &events(vec![])).unwrap();
    let inside = |t: usize| m.cell_of(calm.executed[t]) == Some(Cell::new(3, 1));
    // The first step outside the start cell: the step into it crossed the cell.
    let k = (1..calm.executed.len()).find(|&t| !inside(t)).unwrap();
    assert!(inside(k - 1));
    let ev = events(vec![(k, block(&[(3, 1)]))]);
    // The step into k is judged on the map of step k: refused events keep to the cell the
    // robot stands in, so this one takes effect and the run collides as the block comes ...
    let refused = run(&m, start, &f, &ev).unwrap();
    assert_eq!(refused.events[0].step, k);
    assert_eq!(refused.collision, Some(k - 1));
    assert_eq!(refused.outcome, SimulationOutcome::Violated);
    // ... and held back by a step when events wait for the robot, after which the run is
    // the calm one, collision-free and met.
    let wait = SimulateOptions {
        on_robot: OnRobot::Wait,
        ..SimulateOptions::default()
    };
    let waited = run_with(&m, start, &f, &ev, &wait).unwrap();
    assert_eq!((waited.events[0].due, waited.events[0].step), (k, k + 1));
    assert_eq!(waited.executed, calm.executed);
    assert!(waited.collision.is_none() && waited.blocked_steps.is_empty());
    assert_eq!(waited.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &waited);
    // A step later the block is behind the robot: it takes effect when it is due.
    let later = run(&m, start, &f, &events(vec![(k + 1, block(&[(3, 1)]))])).unwrap();
    assert_eq!(later.events[0].step, k + 1);
    assert_eq!(later.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &later);
}

/// A robot that drives its reference `lag` steps late: a replan reaches its wheels only after
/// `lag` steps, so a cell that closes right in front of it is entered whatever it plans.
struct Lagging {
    lag: usize,
}

impl Robot for Lagging {
    fn name(&self) -> &str {
        "lagging"
    }

    fn follow(&self, nominal: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, stl_dynamics::DynamicsError> {
        Ok((0..nominal.len())
            .map(|t| nominal[t.saturating_sub(self.lag)])
            .collect())
    }
}

#[test]
fn a_waiting_block_ahead_of_a_robot_too_close_to_brake_waits_until_it_has_passed() {
    let m = Maze::from_text(LOOP, 12.0).unwrap();
    let f = parse("F[0,80] in(B)").unwrap();
    let start = at(&m, 3, 1);
    let robot = Lagging { lag: 3 };
    let sim = |ev: &MapEvents, on_robot: OnRobot| {
        let options = SimulateOptions {
            on_robot,
            ..SimulateOptions::default()
        };
        simulate(&Planner::plain(), &m, start, &f, ev, &robot, &options).unwrap()
    };
    let calm = sim(&events(vec![]), OnRobot::Refuse);
    let inside = |t: usize| m.cell_of(calm.executed[t]) == Some(Cell::new(3, 4));
    // Two steps before the robot, driving east along row 3, enters the cell: closer than it
    // can stop (its speed then is 2 m a step: 6 m of reach at the nominal braking).
    let t = (0..calm.executed.len()).find(|&t| inside(t)).unwrap();
    let (a, b) = (calm.executed[t - 3], calm.executed[t - 2]);
    assert!((b[0] - a[0]).hypot(b[1] - a[1]) > 1.0, "moving");
    let ev = events(vec![(t - 2, block(&[(3, 4)]))]);
    // Refused events keep to the cell the robot stands in: this one closes in front of it
    // and the robot, replanning, still runs in (unavoidably, as the run says).
    let refused = sim(&ev, OnRobot::Refuse);
    assert_eq!(refused.events[0].step, t - 2);
    assert!(refused.events[0].within_stopping_distance);
    assert!(!refused.blocked_steps.is_empty());
    assert!(refused.avoidable_blocked_steps.is_empty());
    // A waiting event waits until the robot has passed, and the run is the calm one.
    let waited = sim(&ev, OnRobot::Wait);
    let k = waited.events[0].step;
    let last_inside = (0..calm.executed.len()).rfind(|&t| inside(t)).unwrap();
    assert!(k > last_inside, "{k} after {last_inside}");
    assert_eq!(waited.executed, calm.executed);
    assert!(waited.collision.is_none() && waited.blocked_steps.is_empty());
    assert_eq!(waited.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &waited);
}

#[test]
fn a_plan_held_to_a_time_margin_is_replanned_when_an_event_leaves_it_on_the_edge() {
    // One corridor: the robot starts in S at (1, 7); B is P at (1, 5).
    let m = Maze::from_text("#########\n#....B..#\n#########", 12.0).unwrap();
    let (s, p) = (at(&m, 1, 7), at(&m, 1, 5));
    assert_eq!(p, [66.0, 18.0]);
    let f = parse("F[0,20] in(B)").unwrap();
    // The primary's plan stands in S for steps 0-5 and at P from step 6: it meets B with time
    // to spare. At step 5 B moves to S: the plan is in S at step 5 and not a step longer, so
    // the rest still passes, but shifted one step earlier it is at P, 18 m from S's cell.
    let ev = events(vec![(
        5,
        MapChange::MoveRegion {
            region: "B".into(),
            to: CellRect::single(Cell::new(1, 7)),
        },
    )]);
    let planner = |steps: usize| {
        Planner::builder()
            .generator(LeavesAfterFive)
            .fallback(GeometricGenerator::default())
            .primary_margin(1.5)
            .primary_time_margin(steps)
            .build()
    };
    let run_with = |planner: &Planner| {
        simulate(planner, &m, s, &f, &ev, &di(), &SimulateOptions::default()).unwrap()
    };
    let held = run_with(&planner(1));
    assert_eq!(held.replans.len(), 1, "{:?}", held.replans);
    let r = &held.replans[0];
    assert!(
        matches!(r.reason, ReplanReason::TimeMarginLost { shift: -1, robustness } if (robustness + 18.0).abs() < 1e-9),
        "{r:?}"
    );
    assert!(r.reason.plan_still_holds());
    assert!(matches!(r.result, ReplanResult::Planned { .. }), "{r:?}");
    // Without the time margin the plan is kept as it was.
    let free = run_with(&planner(0));
    assert!(free.replans.is_empty(), "{:?}", free.replans);
    assert!(free.events[0].plan_still_good);
}

/// The geometric generator on the first call of those sharing `calls`: every later request
/// fails.
struct OnceGeometric {
    calls: Arc<AtomicUsize>,
    inner: GeometricGenerator,
}

impl TrajectoryGenerator for OnceGeometric {
    fn name(&self) -> &'static str {
        "once-geometric"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        if self.calls.fetch_add(1, Ordering::SeqCst) > 0 {
            return Err(GenerationError::Empty);
        }
        self.inner.generate(req)
    }
}

/// A room with B in its far corner; from (1,1) the geometric path to B passes within 1.5 m of
/// cell (3,5) without touching it.
const ROOM: &str = "#######\n#.....#\n#.....#\n#.....#\n#....B#\n#######";

#[test]
fn a_plan_held_to_a_margin_is_replanned_when_a_block_comes_close() {
    let m = Maze::from_text(ROOM, 12.0).unwrap();
    let f = parse("F[0,60] in(B)").unwrap();
    let start = at(&m, 1, 1);
    let ev = events(vec![(3, block(&[(3, 5)]))]);
    // Without a fallback a plan needs only to pass: the plain planner keeps its plan.
    let plain = run(&m, start, &f, &ev).unwrap();
    assert!(plain.replans.is_empty() && plain.events[0].plan_still_good);
    assert_eq!(plain.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &plain);
    // With a fallback behind it the primary's plan was accepted 1.5 m clear of every
    // obstacle, and is held to that after the event.
    let held = Planner::builder()
        .generator(GeometricGenerator::default())
        .fallback(GeometricGenerator::default())
        .primary_margin(1.5)
        .build();
    let run_with_planner = |planner: &Planner| {
        simulate(
            planner,
            &m,
            start,
            &f,
            &ev,
            &di(),
            &SimulateOptions::default(),
        )
        .unwrap()
    };
    let run = run_with_planner(&held);
    let r = &run.replans[0];
    assert!(
        matches!(
            r.reason,
            ReplanReason::ThinMargin { margin, robustness, clearance }
                if margin == 1.5 && robustness > 1.5 && clearance < 1.5
        ),
        "{r:?}"
    );
    assert!(matches!(r.result, ReplanResult::Planned { .. }), "{r:?}");
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
    // A replan that finds nothing keeps the old plan, which still holds, instead of stopping.
    let calls = Arc::new(AtomicUsize::new(0));
    let once = || OnceGeometric {
        calls: Arc::clone(&calls),
        inner: GeometricGenerator::default(),
    };
    let failing = Planner::builder()
        .generator(once())
        .fallback(once())
        .primary_margin(1.5)
        .build();
    let run = run_with_planner(&failing);
    assert!(
        matches!(run.replans[0].result, ReplanResult::Kept { .. }),
        "{:?}",
        run.replans
    );
    assert_eq!(run.reference, plain.reference);
    assert_eq!(run.outcome, SimulationOutcome::Met);
    outside::run_met(&f, &m, &run);
}
