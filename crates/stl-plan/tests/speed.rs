//! Speed-aware schedules and generators (issue 12): legs as `[fast, typical]` ranges, hurried
//! only as much as the windows need, never below their fast time, and generated at the pace
//! the schedule sets, within the speed bound.

mod outside;

use stl_maze::Maze;
use stl_plan::{
    BfsTravelTime, DEFAULT_SPEED_BOUND, GeometricGenerator, GeometricTravelTime, LegTime,
    PlanError, Planner, TravelTime,
};

const OPEN: &str = "\
#########
#A.....B#
#.......#
#...C...#
#.......#
#D.....E#
#########";

fn centre(m: &Maze, row: usize, col: usize) -> [f64; 2] {
    m.centre_of(stl_maze::Cell::new(row, col))
}

fn open() -> Maze {
    Maze::from_text(OPEN, 12.0).unwrap()
}

/// The fastest step of a trajectory, metres.
fn top_speed(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .fold(0.0, f64::max)
}

/// The first step at `target`.
fn arrival(points: &[[f64; 2]], target: [f64; 2]) -> usize {
    points
        .iter()
        .position(|p| (p[0] - target[0]).hypot(p[1] - target[1]) < 1e-9)
        .unwrap()
}

#[test]
fn a_leg_time_is_an_ordered_non_negative_range() {
    let t = LegTime::new(9.0, 4.0);
    assert_eq!((t.fast(), t.typical()), (4.0, 9.0));
    let t = LegTime::new(-3.0, f64::NAN);
    assert_eq!((t.fast(), t.typical()), (0.0, 0.0));
    assert_eq!(LegTime::exact(7.5), LegTime::new(7.5, 7.5));
}

#[test]
fn the_bfs_range_is_the_path_at_the_bound_and_at_the_cruise() {
    let m = open();
    // D (5,1) to B (1,7): 10 cells, 120 m. Typical 120 / 2 + 2 / 0.5 = 64. Fast: 120 m is past
    // 3^2 / 0.5 = 18 m, so a trapezoid: 120 / 3 + 3 / 0.5 = 46.
    // D to the cell beside it: 12 m < 18 m, so a triangle: 2 sqrt(12 / 0.5) = 9.80, below the
    // typical 12 / 2 + 4 = 10.
    let d = centre(&m, 5, 1);
    let pairs = [(d, centre(&m, 1, 7)), (d, centre(&m, 5, 2)), (d, d)];
    let r = BfsTravelTime::default().estimate_range(&m, &pairs, DEFAULT_SPEED_BOUND);
    let far = r[0].unwrap();
    assert_eq!((far.fast(), far.typical()), (46.0, 64.0));
    let near = r[1].unwrap();
    assert!((near.fast() - 2.0 * 24f64.sqrt()).abs() < 1e-12, "{near:?}");
    assert_eq!(near.typical(), 10.0);
    assert_eq!(r[2], Some(LegTime::exact(0.0)));
    // A bound at the cruise leaves the long leg one duration; the default method of the trait
    // gives every estimator without a range exactly that.
    let at_cruise = BfsTravelTime::default().estimate_range(&m, &pairs[..1], 2.0)[0].unwrap();
    assert_eq!((at_cruise.fast(), at_cruise.typical()), (64.0, 64.0));
}

#[test]
fn the_geometric_range_is_the_generators_own_leg_at_both_paces() {
    let m = open();
    let (start, target) = (centre(&m, 5, 1), centre(&m, 1, 7));
    let r = GeometricTravelTime::default().estimate_range(&m, &[(start, target)], 3.0)[0].unwrap();
    let typical = GeometricTravelTime::default().estimate(&m, &[(start, target)])[0].unwrap();
    assert_eq!(r.typical(), typical);
    assert!(r.fast() < r.typical(), "{r:?}");
}

/// A straight corridor: no shortcut makes a leg shorter than its BFS path.
const CORRIDOR: &str = "\
###########
#A.......B#
###########";

#[test]
fn windows_that_need_more_than_the_cruise_get_a_hurried_leg_within_the_bound() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let start = centre(&m, 1, 1);
    // B is 8 cells (96 m) away: 96 / 2 + 4 = 52 steps at the cruise, 96 / 3 + 6 = 38 at the
    // bound. A window closing at 45 needs speed.
    let text = "F[0,45] in(B)";
    let nominal = Planner::builder().speed_bound(2.0).build();
    let e = nominal.plan_text(&m, start, text).unwrap_err();
    assert!(matches!(e, PlanError::NoPlan { .. }), "{e}");
    let plan = Planner::plain().plan_text(&m, start, text).unwrap();
    outside::plan_met(&plan, &m);
    let v = &plan.schedule.visits[0];
    assert!(v.arrive_by <= 45 && v.arrive_by >= 38, "{v:?}");
    let at = arrival(&plan.nominal, v.target);
    assert!(
        at <= v.arrive_by,
        "arrived at {at}, scheduled {}",
        v.arrive_by
    );
    let top = top_speed(&plan.nominal);
    assert!(
        top > 2.0 + 1e-9 && top <= DEFAULT_SPEED_BOUND + 1e-9,
        "{top}"
    );
}

#[test]
fn a_window_with_room_keeps_the_nominal_pace() {
    let m = open();
    let start = centre(&m, 5, 1);
    let plan = Planner::plain()
        .plan_text(&m, start, "F[0,90] in(B)")
        .unwrap();
    // The typical time fits, so the schedule does not hurry and the leg cruises at 2 m/step.
    assert!(plan.schedule.visits[0].arrive_by >= 64);
    assert!(top_speed(&plan.nominal) <= 2.0 + 1e-9);
    let same = Planner::builder()
        .speed_bound(2.0)
        .build()
        .plan_text(&m, start, "F[0,90] in(B)")
        .unwrap();
    assert_eq!(plan.nominal, same.nominal);
}

#[test]
fn a_sequence_shares_the_hurry_and_no_leg_goes_below_its_fast_time() {
    let m = open();
    let start = centre(&m, 5, 1);
    // D -> B -> E: 10 cells then 4 cells. Typical 64 then 48 / 2 + 4 = 28; fast 46 then
    // 48 / 3 + 6 = 22. Windows that fit only hurried legs.
    let text = "F[0,56] in(B) & F[0,82] in(E)";
    let plan = Planner::plain().plan_text(&m, start, text).unwrap();
    let v = &plan.schedule.visits;
    assert_eq!((v[0].region.as_str(), v[1].region.as_str()), ("B", "E"));
    assert!(v[0].arrive_by >= 46, "{v:?}");
    assert!(v[1].arrive_by - v[0].depart >= 22, "{v:?}");
    for visit in v {
        assert!(arrival(&plan.nominal, visit.target) <= visit.arrive_by);
    }
    assert!(top_speed(&plan.nominal) <= DEFAULT_SPEED_BOUND + 1e-9);
}

#[test]
fn the_generator_stays_at_the_nominal_pace_when_the_bound_is_not_a_speed() {
    let hurried = Planner::builder()
        .generator(GeometricGenerator::default())
        .speed_bound(f64::NAN)
        .build();
    // A bound that is not a number hurries nothing: the tight window cannot be met.
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let start = centre(&m, 1, 1);
    let e = hurried.plan_text(&m, start, "F[0,45] in(B)").unwrap_err();
    assert!(matches!(e, PlanError::NoPlan { .. }), "{e}");
    let plan = Planner::plain()
        .plan_text(&m, start, "F[0,45] in(B)")
        .unwrap();
    outside::plan_met(&plan, &m);
}

#[test]
fn a_robot_already_moving_is_planned_with_its_head_start() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let start = centre(&m, 1, 1);
    let f = stl_core::parse("F[0,33] in(B)").unwrap();
    // From rest B's centre is 38 steps away at the bound, its edge 34 (next test); at 3 m/step
    // towards it the head start is 3 / 0.5 - 9 / (2 * 0.5 * 3) = 3 steps: 35 and 31.
    let planner = Planner::plain();
    let e = planner.plan(&m, start, &f).unwrap_err();
    assert!(matches!(e, PlanError::NoPlan { .. }), "{e}");
    let plan = planner.plan_moving(&m, start, [3.0, 0.0], &f).unwrap();
    let at = arrival(&plan.nominal, plan.schedule.visits[0].target);
    assert!(at <= 36, "arrived at {at}");
    // The first step keeps (about) the speed the robot has, no ramp from rest (0.5 m).
    let first = plan.nominal[1][0] - plan.nominal[0][0];
    assert!((2.0..=3.0 + 1e-9).contains(&first), "{first}");
    // Moving away from B is no head start for the generator: its first leg starts from rest.
    let away = planner.plan_moving(
        &m,
        start,
        [-3.0, 0.0],
        &stl_core::parse("F[0,60] in(B)").unwrap(),
    );
    let first = away.unwrap().nominal[1][0] - start[0];
    assert!(first <= 0.5 + 1e-9, "{first}");
}

#[test]
fn a_visit_counts_from_the_regions_edge_when_the_window_needs_it() {
    let m = Maze::from_text(CORRIDOR, 12.0).unwrap();
    let start = centre(&m, 1, 1);
    // B's centre is 38 steps away at the bound (previous test). The visit counts from B's
    // edge, 6 m earlier, which braking at 0.5 m/step^2 covers in sqrt(24) = 4.9 steps: the
    // soonest entry is step ceil(38 - 4.9) = 34.
    let plan = Planner::plain()
        .plan_text(&m, start, "F[0,35] in(B)")
        .unwrap();
    assert_eq!(plan.schedule.hurry, stl_plan::Hurry::ToTheEdge);
    outside::plan_met(&plan, &m);
    // A window with room is not hurried to the edge.
    let easy = Planner::plain()
        .plan_text(&m, start, "F[0,45] in(B)")
        .unwrap();
    assert_eq!(easy.schedule.hurry, stl_plan::Hurry::Hurried);
    let relaxed = Planner::plain()
        .plan_text(&m, start, "F[0,80] in(B)")
        .unwrap();
    assert_eq!(relaxed.schedule.hurry, stl_plan::Hurry::Typical);
    // One step sooner than the soonest entry: no schedule, and the error says so.
    match Planner::plain().plan_text(&m, start, "F[0,33] in(B)") {
        Err(PlanError::NoPlan { attempts }) => {
            let text = attempts[0].outcome.to_string();
            assert!(
                text.contains("at step 34 at the soonest, 1 steps after"),
                "{text}"
            );
        }
        other => panic!("expected no plan, got {other:?}"),
    }
}
