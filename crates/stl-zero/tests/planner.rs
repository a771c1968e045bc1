//! The planner end to end on hand-made maps.

use std::sync::atomic::{AtomicUsize, Ordering};

use stl_core::parse;
use stl_dynamics::{ModelKind, Vehicle};
use stl_maze::Maze;
use stl_zero::planner::{Generated, GenerationRequest, GeometricGenerator, TrajectoryGenerator};
use stl_zero::{PlanError, Planner};

/// Row 0 is the first line. A is reachable; B is walled off.
const WALLED: &str = "\
#######
#A...##
#.#..#B
#.....#
#######";

fn centre(m: &Maze, row: usize, col: usize) -> [f64; 2] {
    m.centre_of(stl_maze::Cell::new(row, col))
}

#[test]
fn either_or_with_one_reachable_target_picks_it() {
    let m = Maze::from_text(WALLED, 12.0).unwrap();
    let planner = Planner::plain();
    let plan = planner
        .plan_text(&m, centre(&m, 3, 5), "F[0,80] in(B) | F[0,80] in(A)")
        .unwrap();
    assert_eq!(plan.branch, "F[0,80] in(A)");
    assert!(
        plan.ranking.contains("ruled out (unreachable: B)"),
        "{}",
        plan.ranking
    );
    let f = parse(&plan.formula).unwrap();
    for kind in ModelKind::ALL {
        let exec = planner.execute(&plan, &m, &f, Vehicle::new(kind)).unwrap();
        assert!(exec.success, "{kind:?}: rho {}", exec.executed_robustness);
    }
}

const OPEN: &str = "\
#########
#A.....B#
#.......#
#...C...#
#.......#
#D.....E#
#########";

#[test]
fn a_sequence_visits_targets_in_window_order() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    let text = "F[80,120] in(A) & F[0,40] in(E) & F[40,80] in(B)";
    let plan = planner.plan_text(&m, centre(&m, 3, 4), text).unwrap();
    let order: Vec<&str> = plan
        .schedule
        .tasks
        .iter()
        .map(|t| t.region.as_str())
        .collect();
    assert_eq!(order, ["E", "B", "A"]);
    // The nominal trajectory is inside each region within its window.
    let inside = |name: &str, lo: usize, hi: usize| {
        let r = m.region(name).unwrap();
        (lo..=hi).any(|t| {
            m.cell_of(plan.nominal[t])
                .is_some_and(|c| r.rect.contains(c))
        })
    };
    assert!(inside("E", 0, 40) && inside("B", 40, 80) && inside("A", 80, 120));
    assert!(plan.nominal_robustness > 0.0);
}

#[test]
fn an_avoid_region_is_never_entered_in_its_window() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    // From D to B, the straight way passes C's cell: it must go around.
    let plan = planner
        .plan_text(&m, centre(&m, 5, 1), "F[0,100] in(B) & G[0,100] !in(C)")
        .unwrap();
    let c = m.region("C").unwrap();
    for p in &plan.nominal[..=100] {
        assert!(!m.cell_of(*p).is_some_and(|cell| c.rect.contains(cell)));
    }
    let f = parse(&plan.formula).unwrap();
    for kind in ModelKind::ALL {
        let exec = planner.execute(&plan, &m, &f, Vehicle::new(kind)).unwrap();
        assert!(exec.collision_free);
        for p in &exec.executed[..=100] {
            assert!(
                !m.cell_of(*p).is_some_and(|cell| c.rect.contains(cell)),
                "{kind:?} enters C"
            );
        }
    }
}

/// Returns a straight line through the map (ignoring walls) on its first call, then behaves.
struct BadFirst {
    calls: AtomicUsize,
    inner: GeometricGenerator,
}

impl TrajectoryGenerator for BadFirst {
    fn name(&self) -> &'static str {
        "bad-first"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, String> {
        if self.calls.fetch_add(1, Ordering::SeqCst) == 0 {
            let goal = req.visits[0].target;
            let n = req.horizon + 1;
            let points = (0..n)
                .map(|k| {
                    let t = (k as f64 / 20.0).min(1.0);
                    [
                        req.start[0] + t * (goal[0] - req.start[0]),
                        req.start[1] + t * (goal[1] - req.start[1]),
                    ]
                })
                .collect();
            return Ok(Generated {
                points,
                arrivals: vec![20],
            });
        }
        self.inner.generate(req)
    }
}

#[test]
fn the_nominal_check_rejects_a_colliding_trajectory_and_tries_the_next_branch() {
    // From (1,4) the straight line to either target crosses the wall in column 3.
    let m = Maze::from_text("#######\n#A.#..#\n#..#..#\n#.....#\n#B....#\n#######", 12.0).unwrap();
    let mut planner = Planner {
        generator: Box::new(BadFirst {
            calls: AtomicUsize::new(0),
            inner: GeometricGenerator::default(),
        }),
        ..Planner::plain()
    };
    planner.config.repair_rounds = 0;
    let plan = planner
        .plan_text(&m, centre(&m, 1, 4), "F[0,80] in(B) | F[0,80] in(A)")
        .unwrap();
    assert_eq!(plan.attempts.len(), 2);
    assert!(
        plan.attempts[0].outcome.contains("collides"),
        "{:?}",
        plan.attempts
    );
    assert_eq!(plan.attempts[1].outcome, "ok");
    assert_ne!(plan.branch, plan.attempts[0].branch);
}

#[test]
fn a_violating_trajectory_is_rejected_too() {
    // A window too early for the only target: every branch fails the check or the schedule.
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    match planner.plan_text(&m, centre(&m, 5, 1), "F[0,3] in(B)") {
        Err(PlanError::NoPlan { attempts }) => {
            assert_eq!(attempts.len(), 1);
            assert!(attempts[0].outcome.contains("no schedule"), "{attempts:?}");
        }
        other => panic!("expected NoPlan, got {other:?}"),
    }
}

#[test]
fn infeasible_input_is_a_typed_error() {
    let m = Maze::from_text(WALLED, 12.0).unwrap();
    let p = Planner::plain();
    assert!(matches!(
        p.plan_text(&m, [-5.0, 5.0], "F[0,9] in(A)"),
        Err(PlanError::StartOutside(_))
    ));
    assert!(matches!(
        p.plan_text(&m, centre(&m, 0, 0), "F[0,9] in(A)"),
        Err(PlanError::StartBlocked(_))
    ));
    assert!(matches!(
        p.plan_text(&m, centre(&m, 3, 3), "F[0,50] in(B) | G[0,50] in(B)"),
        Err(PlanError::Branch(
            stl_branch::BranchError::Infeasible { .. }
        ))
    ));
    assert!(matches!(
        p.plan_text(&m, centre(&m, 3, 3), "F[0,5000] in(A)"),
        Err(PlanError::HorizonTooLong {
            horizon: 5000,
            limit: 2000
        })
    ));
    assert!(matches!(
        p.plan_text(&m, centre(&m, 3, 3), "F[0,9] in(Q)"),
        Err(PlanError::Stl(_))
    ));
    assert!(matches!(
        p.plan_text(&m, centre(&m, 3, 3), "F[0,9 in(A)"),
        Err(PlanError::Parse(_))
    ));
}

#[test]
fn the_same_seed_gives_the_same_plans() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let text = "F[0,60] (in(A) | in(B) | in(D) | in(E)) & G[0,60] !in(C)";
    let plan = |seed: u64| {
        let p = Planner {
            selector: Box::new(stl_branch::RandomSelector { seed }),
            ..Planner::plain()
        };
        let mut plan = p.plan_text(&m, centre(&m, 3, 2), text).unwrap();
        plan.timings = Default::default();
        plan
    };
    assert_eq!(plan(5), plan(5));
    let branches: std::collections::BTreeSet<String> = (0..30).map(|s| plan(s).branch).collect();
    assert!(branches.len() > 1);
}

#[test]
fn stays_reach_stays_and_untils_are_met() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    for text in [
        "G[70,80] in(B)",
        "F[10,60] G[0,8] in(E)",
        "!in(C) U[20,60] in(E) & F[40,120] in(C)",
        "F[0,60] (in(A) & F[10,80] in(E))",
        "G[0,100] speed < 3 & F[0,100] in(B)",
    ] {
        let plan = planner
            .plan_text(&m, centre(&m, 5, 1), text)
            .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert!(plan.nominal_robustness > 0.0, "{text}");
        let f = parse(text).unwrap();
        let exec = planner
            .execute(&plan, &m, &f, Vehicle::new(ModelKind::DoubleIntegrator))
            .unwrap();
        assert!(
            exec.success,
            "{text}: executed rho {}",
            exec.executed_robustness
        );
    }
}

#[test]
fn a_clearance_constraint_is_checked_on_the_map() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    // The middle row is 30 m from the top and bottom walls and C's column 18+ m from the sides.
    let plan = planner
        .plan_text(
            &m,
            centre(&m, 3, 2),
            "F[0,80] in(C) & G[0,80] clearance > 5",
        )
        .unwrap();
    assert!(plan.nominal_robustness > 0.0 && plan.nominal_robustness <= 6.0);
    // No point of the map is 40 m from every wall: the nominal check fails.
    assert!(matches!(
        planner.plan_text(
            &m,
            centre(&m, 3, 2),
            "F[0,80] in(C) & G[0,80] clearance > 40"
        ),
        Err(PlanError::NoPlan { .. })
    ));
    let sig = stl_zero::planner::trajectory_signal_on(&m, &[[18.0, 18.0]], true).unwrap();
    assert_eq!(sig.column("clearance").unwrap(), &[6.0]);
}

/// The geometric generator under another name.
struct Renamed(GeometricGenerator);

impl TrajectoryGenerator for Renamed {
    fn name(&self) -> &'static str {
        "renamed"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, String> {
        self.0.generate(req)
    }
}

#[test]
fn the_primary_generator_needs_its_margin_when_a_fallback_stands_behind() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let text = "F[0,60] in(B)";
    let with = |margin: f64| {
        let mut p = Planner {
            generator: Box::new(Renamed(GeometricGenerator::default())),
            fallback: Some(Box::new(GeometricGenerator::default())),
            ..Planner::plain()
        };
        p.config.primary_margin = margin;
        p.plan_text(&m, centre(&m, 3, 4), text).unwrap()
    };
    // A cell-centre visit has robustness 6: enough for margin 1, not for margin 7.
    assert_eq!(with(1.0).components[2], "renamed");
    let fell_back = with(7.0);
    assert_eq!(fell_back.components[2], "geometric");
    assert!(fell_back.nominal_robustness > 0.0);
    // Without a fallback the margin does not apply.
    let mut alone = Planner {
        generator: Box::new(Renamed(GeometricGenerator::default())),
        ..Planner::plain()
    };
    alone.config.primary_margin = 7.0;
    let plan = alone.plan_text(&m, centre(&m, 3, 4), text).unwrap();
    assert_eq!(plan.components[2], "renamed");
}

/// Travel estimates far too long for any window.
struct Slow;

impl stl_zero::planner::TravelTime for Slow {
    fn name(&self) -> &'static str {
        "slow"
    }
    fn estimate(&self, _: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        vec![Some(500.0); pairs.len()]
    }
}

#[test]
fn the_travel_fallback_schedules_when_the_estimates_leave_no_schedule() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let text = "F[0,60] in(B)";
    let slow = Planner {
        travel: Box::new(Slow),
        ..Planner::plain()
    };
    let e = slow.plan_text(&m, centre(&m, 3, 4), text).unwrap_err();
    assert!(e.to_string().contains("no schedule"), "{e}");
    let rescued = Planner {
        travel: Box::new(Slow),
        travel_fallback: Some(Box::new(stl_zero::planner::BfsTravelTime::default())),
        ..Planner::plain()
    };
    let plan = rescued.plan_text(&m, centre(&m, 3, 4), text).unwrap();
    assert!(plan.nominal_robustness > 0.0);
}
