//! Recurrence (`G F`), response (`G (in(A) -> F ...)`), labels (`in(@charger)`) and the
//! monitoring forms the planner refuses, end to end on hand-made maps, judged from outside.

mod outside;

use stl_core::parse;
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::{Cell, MapChange, MapEvent, MapEvents, Maze};
use stl_plan::{PlanError, Planner, ReplanResult, SimulateOptions, SimulationOutcome, simulate};

/// A hall: A in the top-left corner, B three cells to its right, C at the far end.
const HALL: &str = "\
##########
#A..B....#
#........#
#.##.##..#
#.......C#
##########";

fn at(m: &Maze, row: usize, col: usize) -> [f64; 2] {
    m.centre_of(Cell::new(row, col))
}

/// The regions of the plan's visits, in order.
fn visit_regions(plan: &stl_plan::Plan) -> Vec<&str> {
    plan.schedule
        .visits
        .iter()
        .map(|v| v.region.as_str())
        .collect()
}

/// Plans `text` from `start` with the plain planner, checks the nominal from outside and
/// executes it under both dynamics, each run judged from outside.
fn plan_and_run(m: &Maze, start: [f64; 2], text: &str) -> stl_plan::Plan {
    let planner = Planner::plain();
    let plan = planner
        .plan_text(m, start, text)
        .unwrap_or_else(|e| panic!("{text}: {e}"));
    outside::plan_met(&plan, m);
    for kind in DynamicsKind::ALL {
        let exec = planner.execute(&plan, m, &Vehicle::new(kind)).unwrap();
        outside::exec_met(&plan, m, &exec);
    }
    plan
}

#[test]
fn reach_then_be_at_a_or_b_at_least_every_forty_five_steps() {
    let m = Maze::from_text(HALL, 12.0).unwrap();
    plan_and_run(
        &m,
        at(&m, 4, 4),
        "F[0,144] in(A) & G[144,279] F[0,45] (in(A) | in(B))",
    );
}

#[test]
fn a_patrol_between_two_regions_alternates_its_visits() {
    let m = Maze::from_text(HALL, 12.0).unwrap();
    let plan = plan_and_run(
        &m,
        at(&m, 2, 2),
        "G[0,200] F[0,60] in(A) & G[0,200] F[0,60] in(B)",
    );
    // Neither region can be held: the visits alternate between them.
    let regions = visit_regions(&plan);
    assert!(regions.windows(2).any(|w| w[0] != w[1]), "{regions:?}");
    assert!(
        regions.contains(&"A") && regions.contains(&"B"),
        "{regions:?}"
    );
}

#[test]
fn after_each_visit_of_a_region_the_response_follows_in_time() {
    let m = Maze::from_text(HALL, 12.0).unwrap();
    let plan = plan_and_run(
        &m,
        at(&m, 4, 4),
        "F[0,80] in(A) & G[0,250] (in(A) -> F[0,50] in(C))",
    );
    let regions = visit_regions(&plan);
    assert_eq!(regions, ["A", "C"]);
}

#[test]
fn a_response_whose_trigger_is_never_needed_keeps_out_of_it() {
    // From B to C, with A never to be entered unless C follows within 5 steps: impossible
    // from A, so the plan avoids A.
    let m = Maze::from_text(HALL, 12.0).unwrap();
    let plan = plan_and_run(
        &m,
        at(&m, 1, 4),
        "F[0,120] in(C) & G[0,120] (in(A) -> F[0,5] in(C))",
    );
    assert!(
        plan.schedule.avoid.iter().any(|a| a.region == "A"),
        "{:?}",
        plan.schedule.avoid
    );
}

/// Three chargers: C (bottom right), D (top right) and E (bottom left).
const CHARGERS: &str = "\
###########
#........D#
#.###.###.#
#.........#
#E.......C#
###########

C: charger
D: charger
E: charger";

#[test]
fn a_label_goes_to_the_charger_the_heuristic_ranks_first() {
    let m = Maze::from_text(CHARGERS, 12.0).unwrap();
    let start = at(&m, 4, 7);
    let planner = Planner::plain();
    let by_label = planner
        .plan_text(&m, start, "F[0,120] in(@charger)")
        .unwrap();
    outside::plan_met(&by_label, &m);
    // The same choice as the disjunction written out, and the first of its ranking.
    let written = planner
        .plan_text(&m, start, "F[0,120] (in(C) | in(D) | in(E))")
        .unwrap();
    assert_eq!(by_label.branch, written.branch);
    assert_eq!(
        by_label.branch,
        written.ranking.best().unwrap().branch.formula
    );
    assert_eq!(by_label.branch.to_string(), "F[0,120] in(C)");
}

#[test]
fn when_the_chosen_charger_goes_away_the_replan_takes_another() {
    let m = Maze::from_text(CHARGERS, 12.0).unwrap();
    let f = parse("F[0,150] in(@charger)").unwrap();
    let events = MapEvents::new(vec![MapEvent::new(
        6,
        MapChange::RemoveRegion { region: "C".into() },
    )]);
    let run = simulate(
        &Planner::plain(),
        &m,
        at(&m, 4, 6),
        &f,
        &events,
        &Vehicle::new(DynamicsKind::DoubleIntegrator),
        &SimulateOptions::default(),
    )
    .unwrap();
    assert_eq!(run.outcome, SimulationOutcome::Met, "{:?}", run.replans);
    outside::run_met(&f, &m, &run);
    assert_eq!(run.replans.len(), 1, "{:?}", run.replans);
    let ReplanResult::Planned { branch } = &run.replans[0].result else {
        panic!("{:?}", run.replans[0]);
    };
    assert!(!branch.contains("in(C)"), "{branch}");
}

#[test]
fn past_and_unbounded_operators_are_refused_naming_the_part() {
    let m = Maze::from_text(HALL, 12.0).unwrap();
    for (text, part) in [
        (
            "F[0,50] in(A) & historically[0,3] out(B)",
            "historically[0,3] out(B)",
        ),
        ("F[0,50] in(A) & G out(B)", "G out(B)"),
    ] {
        let e = Planner::plain()
            .plan_text(&m, at(&m, 4, 4), text)
            .unwrap_err();
        assert!(
            matches!(e, PlanError::Branch(stl_branch::BranchError::UnsupportedShape { ref formula, .. }) if formula == part),
            "{text}: {e}"
        );
    }
}

#[test]
fn a_long_stay_and_a_recurrence_nest_under_a_choice() {
    let m = Maze::from_text(HALL, 12.0).unwrap();
    plan_and_run(
        &m,
        at(&m, 4, 4),
        "F[0,60] G[0,120] in(C) | (F[0,100] in(A) & G[100,220] F[0,30] in(A))",
    );
}

#[test]
fn a_patrol_replans_around_a_closed_cell_with_what_it_still_owes() {
    // The direct row between A and B closes while the robot patrols: the replan keeps the
    // visits the progressed formula still asks for, by the row below.
    let m = Maze::from_text(HALL, 12.0).unwrap();
    let f = parse("G[0,200] F[0,80] in(A) & G[0,200] F[0,80] in(B)").unwrap();
    let events = MapEvents::new(vec![MapEvent::new(
        90,
        MapChange::Block {
            cells: vec![Cell::new(1, 2)],
        },
    )]);
    for kind in DynamicsKind::ALL {
        let run = simulate(
            &Planner::plain(),
            &m,
            at(&m, 2, 2),
            &f,
            &events,
            &Vehicle::new(kind),
            &SimulateOptions::default(),
        )
        .unwrap();
        assert_eq!(
            run.outcome,
            SimulationOutcome::Met,
            "{kind:?}: {:?}",
            run.replans
        );
        outside::run_met(&f, &m, &run);
        assert!(
            !run.replans.is_empty(),
            "{kind:?}: the event did not touch the plan"
        );
    }
}
