//! The planner end to end on hand-made maps.

mod common;
mod outside;

use common::LeavesAfterFive;

use std::sync::atomic::{AtomicUsize, Ordering};

use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::Maze;
use stl_plan::{
    AttemptOutcome, BfsTravelTime, FallbackTimes, Generated, GenerationError, GenerationRequest,
    GeometricGenerator, PlanError, Planner, RejectReason, ScheduleError, TrajectoryGenerator,
    TravelTime,
};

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
    assert_eq!(plan.branch.to_string(), "F[0,80] in(A)");
    assert_eq!(
        plan.ranking.ruled_out[0].1,
        stl_branch::RuleOut::Unreachable {
            regions: vec!["B".into()]
        }
    );
    assert!(
        plan.ranking
            .explain()
            .contains("ruled out (unreachable: B)"),
        "{}",
        plan.ranking.explain()
    );
    for kind in DynamicsKind::ALL {
        let exec = planner.execute(&plan, &m, &Vehicle::new(kind)).unwrap();
        outside::exec_met(&plan, &m, &exec);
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
        .visits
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
    outside::plan_met(&plan, &m);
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
    for kind in DynamicsKind::ALL {
        let exec = planner.execute(&plan, &m, &Vehicle::new(kind)).unwrap();
        assert!(exec.collision_free());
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
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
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
    let planner = Planner::builder()
        .generator(BadFirst {
            calls: AtomicUsize::new(0),
            inner: GeometricGenerator::default(),
        })
        .config(stl_plan::PlannerConfig {
            repair_rounds: 0,
            ..Default::default()
        })
        .build();
    let plan = planner
        .plan_text(&m, centre(&m, 1, 4), "F[0,80] in(B) | F[0,80] in(A)")
        .unwrap();
    assert_eq!(plan.attempts.len(), 2);
    match &plan.attempts[0].outcome {
        AttemptOutcome::Rejected { rejections } => {
            assert_eq!(rejections.len(), 1);
            assert_eq!(rejections[0].generator, "bad-first");
            assert!(
                matches!(rejections[0].reason, RejectReason::Collision { step } if step < 20),
                "{rejections:?}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        plan.attempts[1].outcome,
        AttemptOutcome::Accepted {
            generator: "bad-first".into(),
            passed_over: Vec::new(),
        }
    );
    assert_ne!(plan.branch, plan.attempts[0].branch);
}

#[test]
fn a_window_too_early_for_the_travel_says_which_visit_and_by_how_much() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let planner = Planner::plain();
    // From D (row 5, col 1) to B (row 1, col 7): 10 cells of 12 m. Typical: 120 m at the
    // cruise of 2 m/step is 60 steps, plus cruise / accel = 2 / 0.5 = 4 steps of ramps: 64.
    // Fast to B's centre: at the speed bound of 3 m/step, 40 steps plus 3 / 0.5 = 6 of ramps:
    // 46. The visit counts from B's edge, 6 m before its centre, which a robot braking at
    // 0.5 m/step^2 covers in sqrt(2 * 6 / 0.5) = 4.9 steps: the soonest entry is step
    // ceil(46 - 4.9) = 42, 39 steps after the window closes at 3.
    match planner.plan_text(&m, centre(&m, 5, 1), "F[0,3] in(B)") {
        Err(PlanError::NoPlan { attempts }) => {
            assert_eq!(attempts.len(), 1);
            let AttemptOutcome::Rejected { rejections } = &attempts[0].outcome else {
                panic!("{attempts:?}");
            };
            let RejectReason::NoSchedule {
                cause: ScheduleError::TooLittleTime { shortfall: Some(s) },
            } = &rejections[0].reason
            else {
                panic!("{rejections:?}");
            };
            assert_eq!((s.visit, s.region.as_str()), (0, "B"));
            assert_eq!((s.window.start(), s.window.end()), (0, 3));
            assert_eq!((s.earliest, s.missing()), (42, 39));
            assert!(attempts[0].outcome.to_string().contains("39 steps after"));
        }
        other => panic!("expected NoPlan, got {other:?}"),
    }
}

/// Holds still at the start: meets nothing.
struct StandStill;

impl TrajectoryGenerator for StandStill {
    fn name(&self) -> &'static str {
        "stand-still"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        Ok(Generated {
            points: vec![req.start; req.horizon + 1],
            arrivals: vec![0; req.visits.len()],
        })
    }
}

#[test]
fn low_robustness_is_rejected_with_its_numbers() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    // Standing still at D never reaches B: robustness is minus the distance (tens of metres).
    let planner = Planner::builder().generator(StandStill).build();
    let Err(PlanError::NoPlan { attempts }) =
        planner.plan_text(&m, centre(&m, 5, 1), "F[0,90] in(B)")
    else {
        panic!("standing still cannot reach B");
    };
    let AttemptOutcome::Rejected { rejections } = &attempts[0].outcome else {
        panic!("{attempts:?}");
    };
    assert!(
        matches!(rejections[0].reason, RejectReason::RobustnessBelowMargin { robustness, margin } if robustness < -30.0 && margin == 0.0),
        "{rejections:?}"
    );
    // Behind a fallback the geometric fallback makes the plan, and the plan says so.
    let plan = Planner::builder()
        .generator(StandStill)
        .fallback(GeometricGenerator::default())
        .build()
        .plan_text(&m, centre(&m, 5, 1), "F[0,90] in(B)")
        .unwrap();
    assert_eq!(plan.parts.generator, "geometric");
    assert!(plan.parts.generator_fallback);
    // A cell-centre visit of B has robustness 6 (half a cell): below a 6.5 m margin. Both
    // generators' reasons are kept, primary first.
    let Err(PlanError::NoPlan { attempts }) = Planner::builder()
        .generator(Renamed(GeometricGenerator::default()))
        .fallback(StandStill)
        .primary_margin(6.5)
        .build()
        .plan_text(&m, centre(&m, 1, 1), "F[0,60] in(B)")
    else {
        panic!("the fallback stands still");
    };
    let AttemptOutcome::Rejected { rejections } = &attempts[0].outcome else {
        panic!("{attempts:?}");
    };
    assert_eq!(rejections.len(), 2);
    assert_eq!(
        (
            rejections[0].generator.as_str(),
            rejections[1].generator.as_str()
        ),
        ("renamed", "stand-still")
    );
    assert!(
        matches!(rejections[0].reason, RejectReason::RobustnessBelowMargin { robustness, margin } if robustness > 5.0 && robustness <= 6.5 && margin == 6.5),
        "{rejections:?}"
    );
    assert!(
        matches!(rejections[1].reason, RejectReason::RobustnessBelowMargin { margin, .. } if margin == 0.0),
        "{rejections:?}"
    );
}

#[test]
fn a_trajectory_close_to_an_obstacle_fails_the_primary_margin() {
    // A large target (robustness 18 at its centre cell) but a start 6 m from two walls: the
    // robustness passes a 7 m margin, the clearance does not.
    let m = Maze::from_text("#######\n#BBBBB#\n#BBBBB#\n#BBBBB#\n#.....#\n#######", 12.0).unwrap();
    let Err(PlanError::NoPlan { attempts }) = Planner::builder()
        .generator(Renamed(GeometricGenerator::default()))
        .fallback(StandStill)
        .primary_margin(7.0)
        .build()
        .plan_text(&m, centre(&m, 4, 1), "F[0,60] G[0,5] in(B)")
    else {
        panic!("the fallback stands still outside B");
    };
    let AttemptOutcome::Rejected { rejections } = &attempts[0].outcome else {
        panic!("{attempts:?}");
    };
    assert!(
        matches!(rejections[0].reason, RejectReason::TooCloseToObstacle { margin } if margin == 7.0),
        "{rejections:?}"
    );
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
        p.plan_text(&m, centre(&m, 3, 3), "F[0,100000] in(A)"),
        Err(PlanError::HorizonTooLong {
            horizon: 100000,
            limit: stl_plan::DEFAULT_MAX_HORIZON
        })
    ));
    let short = Planner::builder().max_horizon(2000).build();
    assert!(matches!(
        short.plan_text(&m, centre(&m, 3, 3), "F[0,5000] in(A)"),
        Err(PlanError::HorizonTooLong {
            horizon: 5000,
            limit: 2000
        })
    ));
    // The default cap takes a long horizon on a small map.
    let long = p
        .plan_text(&m, centre(&m, 3, 3), "F[4990,5000] in(A)")
        .unwrap();
    assert_eq!(long.nominal.len(), 5001);
    assert_eq!(
        p.plan_text(&m, centre(&m, 3, 3), "F[0,9] in(Q)")
            .unwrap_err(),
        PlanError::UnknownRegion("Q".into())
    );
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
        let p = Planner::builder()
            .selector(stl_branch::RandomSelector { seed })
            .build();
        let mut plan = p.plan_text(&m, centre(&m, 3, 2), text).unwrap();
        plan.timings = Default::default();
        plan
    };
    assert_eq!(plan(5), plan(5));
    let branches: std::collections::BTreeSet<String> =
        (0..30).map(|s| plan(s).branch.to_string()).collect();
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
        outside::plan_met(&plan, &m);
        let exec = planner
            .execute(&plan, &m, &Vehicle::new(DynamicsKind::DoubleIntegrator))
            .unwrap();
        outside::exec_met(&plan, &m, &exec);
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
    assert!(plan.nominal_robustness <= 6.0);
    outside::plan_met(&plan, &m);
    // No point of the map is 40 m from every wall: the nominal check fails.
    assert!(matches!(
        planner.plan_text(
            &m,
            centre(&m, 3, 2),
            "F[0,80] in(C) & G[0,80] clearance > 40"
        ),
        Err(PlanError::NoPlan { .. })
    ));
    let sig = stl_plan::trajectory_signal_on(&m, &[[18.0, 18.0]], true).unwrap();
    assert_eq!(sig.column("clearance").unwrap(), &[6.0]);
}

/// The geometric generator under another name.
struct Renamed(GeometricGenerator);

impl TrajectoryGenerator for Renamed {
    fn name(&self) -> &'static str {
        "renamed"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.0.generate(req)
    }
}

#[test]
fn the_primary_generator_needs_its_margin_when_a_fallback_stands_behind() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let text = "F[0,60] in(B)";
    let with = |margin: f64| {
        Planner::builder()
            .generator(Renamed(GeometricGenerator::default()))
            .fallback(GeometricGenerator::default())
            .primary_margin(margin)
            .build()
            .plan_text(&m, centre(&m, 3, 4), text)
            .unwrap()
    };
    // A cell-centre visit has robustness 6: enough for margin 1, not for margin 7.
    let primary = with(1.0);
    assert_eq!(primary.parts.generator, "renamed");
    assert!(!primary.parts.generator_fallback);
    let fell_back = with(7.0);
    assert_eq!(fell_back.parts.generator, "geometric");
    assert!(fell_back.parts.generator_fallback);
    outside::plan_met(&fell_back, &m);
    // Without a fallback the margin does not apply.
    let plan = Planner::builder()
        .generator(Renamed(GeometricGenerator::default()))
        .primary_margin(7.0)
        .build()
        .plan_text(&m, centre(&m, 3, 4), text)
        .unwrap();
    assert_eq!(plan.parts.generator, "renamed");
}

/// Goes to the centre of cell (1, 5) at once and stays.
struct Elsewhere;

impl TrajectoryGenerator for Elsewhere {
    fn name(&self) -> &'static str {
        "elsewhere"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        Ok(Generated {
            points: vec![[66.0, 18.0]; req.horizon + 1],
            arrivals: vec![0; req.visits.len()],
        })
    }
}

#[test]
fn a_plan_that_leaves_at_the_window_s_last_step_fails_the_time_margin() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    assert_eq!(centre(&m, 1, 5), [66.0, 18.0]);
    // Starting at B's centre (cell (1, 7), x in [84, 96]), G[0,5] in(B) holds with robustness
    // 6 (half a cell), above the 1.5 m margin. One step earlier the trajectory stands at cell
    // (1, 5) at step 5, 84 - 66 = 18 m outside B; one step later it still holds.
    let text = "G[0,5] in(B)";
    let planner = |time_margin: usize, fallback: Option<&str>| {
        let b = Planner::builder()
            .generator(LeavesAfterFive)
            .primary_margin(1.5)
            .primary_time_margin(time_margin);
        match fallback {
            Some("elsewhere") => b.fallback(Elsewhere),
            Some(_) => b.fallback(StandStill),
            None => b,
        }
        .build()
    };
    let start = centre(&m, 1, 7);
    let Err(PlanError::NoPlan { attempts }) =
        planner(1, Some("elsewhere")).plan_text(&m, start, text)
    else {
        panic!("both generators fail");
    };
    let AttemptOutcome::Rejected { rejections } = &attempts[0].outcome else {
        panic!("{attempts:?}");
    };
    assert!(
        matches!(rejections[0].reason, RejectReason::FailsTimeShift { shift: -1, robustness } if (robustness + 18.0).abs() < 1e-9),
        "{rejections:?}"
    );
    assert_eq!(
        rejections[0].reason.to_string(),
        "nominal trajectory 1 step earlier has robustness -18.000, not positive"
    );
    // The fallback is not shifted: standing in B makes the plan.
    let plan = planner(1, Some("stand-still"))
        .plan_text(&m, start, text)
        .unwrap();
    assert_eq!(plan.parts.generator, "stand-still");
    assert!(plan.parts.generator_fallback);
    // The accepted attempt says why the primary was passed over.
    let AttemptOutcome::Accepted { passed_over, .. } = &plan.attempts[0].outcome else {
        panic!("{:?}", plan.attempts);
    };
    assert_eq!(passed_over.len(), 1);
    assert_eq!(passed_over[0].generator, "leaves-after-five");
    assert!(matches!(
        passed_over[0].reason,
        RejectReason::FailsTimeShift { shift: -1, .. }
    ));
    assert_eq!(
        plan.attempts[0].outcome.to_string(),
        "ok (stand-still; after leaves-after-five: nominal trajectory 1 step earlier has \
         robustness -18.000, not positive)"
    );
    // Without the time margin, or without a fallback behind it, the primary's plan stands.
    for p in [planner(0, Some("stand-still")), planner(3, None)] {
        let plan = p.plan_text(&m, start, text).unwrap();
        assert_eq!(plan.parts.generator, "leaves-after-five");
        assert!((plan.nominal_robustness - 6.0).abs() < 1e-9);
    }
}

/// Travel estimates far too long for any window.
struct Slow;

impl TravelTime for Slow {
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
    let slow = Planner::builder().travel(Slow).build();
    let e = slow.plan_text(&m, centre(&m, 3, 4), text).unwrap_err();
    assert!(e.to_string().contains("no schedule"), "{e}");
    let rescued = Planner::builder()
        .travel(Slow)
        .travel_fallback(BfsTravelTime::default())
        .build();
    let plan = rescued.plan_text(&m, centre(&m, 3, 4), text).unwrap();
    outside::plan_met(&plan, &m);
    assert_eq!(
        (plan.parts.travel.as_str(), plan.parts.travel_fallback),
        ("bfs", true)
    );
}

#[test]
fn schedulable_first_ranking_spends_a_budget_of_one_on_a_branch_that_fits() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    // From (1,3) A is 2 cells away but its window closes at step 3 (the BFS estimate is 16
    // steps); E is 8 cells away with room. The heuristic ranks the near A first.
    let text = "F[0,3] in(A) | F[0,60] in(E)";
    let start = centre(&m, 1, 3);
    let plain = Planner::plain().with_budget(1);
    let Err(PlanError::NoPlan { attempts }) = plain.plan_text(&m, start, text) else {
        panic!("the heuristic's first branch cannot be scheduled");
    };
    assert_eq!(attempts[0].branch.to_string(), "F[0,3] in(A)");
    let first = Planner::builder().schedulable_first(true).budget(1).build();
    let plan = first.plan_text(&m, start, text).unwrap();
    assert_eq!(plan.branch.to_string(), "F[0,60] in(E)");
    assert_eq!(plan.attempts.len(), 1);
    // The ranking itself is the selector's, unchanged.
    assert_eq!(
        plan.ranking.order[0].branch.formula.to_string(),
        "F[0,3] in(A)"
    );
    // When the first branch fits, the order is the selector's.
    let easy = first
        .plan_text(&m, start, "F[0,40] in(A) | F[0,60] in(E)")
        .unwrap();
    assert_eq!(easy.branch.to_string(), "F[0,40] in(A)");
}

#[test]
fn the_geometric_estimate_is_the_geometric_generators_own_leg() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let start = centre(&m, 5, 1);
    for (row, col, region) in [(1, 7, "B"), (1, 1, "A"), (5, 7, "E")] {
        let target = centre(&m, row, col);
        let est =
            stl_plan::GeometricTravelTime::default().estimate(&m, &[(start, target)])[0].unwrap();
        let plan = Planner::builder()
            .travel(stl_plan::GeometricTravelTime::default())
            .build()
            .plan_text(&m, start, &format!("F[0,90] in({region})"))
            .unwrap();
        // The generator reaches the target centre at the estimated step (the schedule's
        // arrival is at or after it), and the BFS estimate is longer (cell path plus ramps).
        let arrived = plan
            .nominal
            .iter()
            .position(|p| (p[0] - target[0]).hypot(p[1] - target[1]) < 1e-9)
            .unwrap();
        assert_eq!(arrived as f64, est, "{region}");
        assert!(plan.schedule.visits[0].arrive_by as f64 >= est);
        let bfs = BfsTravelTime::default().estimate(&m, &[(start, target)])[0].unwrap();
        assert!(bfs > est, "{region}: BFS {bfs} vs geometric {est}");
    }
    // Unreachable stays unreachable.
    let walled = Maze::from_text(WALLED, 12.0).unwrap();
    let est = stl_plan::GeometricTravelTime::default()
        .estimate(&walled, &[(centre(&walled, 3, 3), centre(&walled, 2, 6))]);
    assert_eq!(est, vec![None]);
}

#[test]
fn a_mission_with_forty_either_or_stages_is_ranked_lazily_and_planned() {
    // At each of 40 stages: the charger C in the middle, or a corner that changes with the
    // stage. 2^40 branches; the best keeps to C.
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let corners = ["A", "B", "D", "E"];
    let text: Vec<String> = (0..40)
        .map(|k| {
            format!(
                "F[{},{}] (in(C) | in({}))",
                2 * k,
                2 * k + 60,
                corners[k % 4]
            )
        })
        .collect();
    let phi = stl_core::parse(&text.join(" & ")).unwrap();
    assert_eq!(stl_branch::branch_count(&phi), 1 << 40);
    let planner = Planner::plain();
    let plan = planner.plan(&m, centre(&m, 1, 1), &phi).unwrap();
    let lazy = plan.ranking.lazy.expect("ranked lazily");
    assert_eq!(lazy.product, 1 << 40);
    // Only the budget's worth of branches is ranked (3 by default).
    assert_eq!(plan.ranking.order.len(), 3);
    let branch = plan.branch.to_string();
    assert_eq!(branch.matches("in(C)").count(), 40, "{branch}");
    assert!(
        plan.ranking
            .explain()
            .contains("ranked lazily: the best 3 of 1099511627776")
    );
    for kind in DynamicsKind::ALL {
        let exec = planner.execute(&plan, &m, &Vehicle::new(kind)).unwrap();
        outside::exec_met(&plan, &m, &exec);
    }
}

/// Estimates of 40 steps for every leg: inside `F[0,60]`, longer than BFS's for the open map.
struct Patient;

impl TravelTime for Patient {
    fn name(&self) -> &'static str {
        "patient"
    }
    fn estimate(&self, _: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        vec![Some(40.0); pairs.len()]
    }
}

#[test]
fn the_geometric_fallback_is_the_plain_planners_plan_with_its_own_times() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let (start, text) = (centre(&m, 3, 4), "F[0,60] in(B)");
    // A primary generator that never keeps a margin of 7 m, so the fallback makes the plan.
    let with = |times: FallbackTimes, margin: f64| {
        Planner::builder()
            .travel(Patient)
            .travel_fallback(BfsTravelTime::default())
            .generator(Renamed(GeometricGenerator::default()))
            .fallback(GeometricGenerator::default())
            .primary_margin(margin)
            .fallback_times(times)
            .build()
            .plan_text(&m, start, text)
            .unwrap()
    };
    let plain = Planner::plain().plan_text(&m, start, text).unwrap();
    let own = with(FallbackTimes::Own, 7.0);
    assert_eq!(
        (own.parts.generator.as_str(), own.parts.generator_fallback),
        ("geometric", true)
    );
    assert_eq!(
        (own.parts.travel.as_str(), own.parts.travel_fallback),
        ("bfs", true)
    );
    assert_eq!(own.schedule, plain.schedule);
    assert_eq!(own.nominal, plain.nominal);
    // Shared: the fallback follows the primary's schedule, paced by the patient 40 steps,
    // not the plain planner's.
    let shared = with(FallbackTimes::Shared, 7.0);
    assert_eq!(shared.parts.travel, "patient");
    assert!(shared.schedule.visits[0].arrive_by >= 40);
    assert_ne!(shared.schedule, plain.schedule);
    // The primary generator is scheduled with the main estimates either way.
    for times in FallbackTimes::ALL {
        let primary = with(times, 1.0);
        assert_eq!(
            (
                primary.parts.generator.as_str(),
                primary.parts.travel.as_str()
            ),
            ("renamed", "patient")
        );
    }
}

#[test]
fn own_fallback_times_that_leave_no_schedule_give_way_to_the_main_ones() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let plan = Planner::builder()
        .travel_fallback(Slow)
        .generator(Renamed(GeometricGenerator::default()))
        .fallback(GeometricGenerator::default())
        .primary_margin(7.0)
        .fallback_times(FallbackTimes::Own)
        .build()
        .plan_text(&m, centre(&m, 3, 4), "F[0,60] in(B)")
        .unwrap();
    assert!(plan.parts.generator_fallback);
    assert_eq!(
        (plan.parts.travel.as_str(), plan.parts.travel_fallback),
        ("bfs", false)
    );
}

/// A "sampling" generator whose first attempt cuts straight through the walls; later attempts
/// are the geometric generator's. Counts its calls.
struct SecondDrawGood {
    calls: AtomicUsize,
    samples: bool,
}

impl TrajectoryGenerator for SecondDrawGood {
    fn name(&self) -> &'static str {
        "second-draw"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        if req.draw == 0 {
            let goal = req.visits[0].target;
            let points = (0..=req.horizon)
                .map(|k| {
                    let t = (k as f64 / 20.0).min(1.0);
                    let s = req.start;
                    [s[0] + t * (goal[0] - s[0]), s[1] + t * (goal[1] - s[1])]
                })
                .collect();
            return Ok(Generated {
                points,
                arrivals: vec![20],
            });
        }
        GeometricGenerator::default().generate(req)
    }
    fn resamples(&self) -> bool {
        self.samples
    }
}

#[test]
fn a_sampling_generator_is_asked_again_before_the_fallback() {
    // From (1,4) the straight line to A crosses the wall in column 3.
    let m = Maze::from_text("#######\n#A.#..#\n#..#..#\n#.....#\n#######", 12.0).unwrap();
    let (start, text) = (centre(&m, 1, 4), "F[0,80] in(A)");
    let plan_with = |samples: bool, rounds: usize| {
        let g = std::sync::Arc::new(SecondDrawGood {
            calls: AtomicUsize::new(0),
            samples,
        });
        let plan = Planner::builder()
            .generator(g.clone())
            .fallback(GeometricGenerator::default())
            .resample_rounds(rounds)
            .build()
            .plan_text(&m, start, text)
            .unwrap();
        (plan, g.calls.load(Ordering::SeqCst))
    };
    // Asked again, the second draw passes: the primary generator makes the plan.
    let (plan, calls) = plan_with(true, 1);
    assert_eq!(
        (
            plan.parts.generator.as_str(),
            plan.parts.generator_fallback,
            calls
        ),
        ("second-draw", false, 2)
    );
    // No resampling round, or a generator that does not sample: one call, then the fallback.
    for (samples, rounds) in [(true, 0), (false, 1)] {
        let (plan, calls) = plan_with(samples, rounds);
        assert_eq!(
            (
                plan.parts.generator.as_str(),
                plan.parts.generator_fallback,
                calls
            ),
            ("geometric", true, 1)
        );
    }
}

/// Plans as the geometric generator and records whether each request carried a deadline.
struct Timed(std::sync::Arc<std::sync::Mutex<Vec<bool>>>);

impl TrajectoryGenerator for Timed {
    fn name(&self) -> &'static str {
        "timed"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.0.lock().unwrap().push(req.deadline.is_some());
        GeometricGenerator::default().generate(req)
    }
}

#[test]
fn a_spent_time_budget_hands_the_plan_to_the_fallback() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let (start, text) = (centre(&m, 3, 4), "F[0,60] in(B)");
    let spent = Some(std::time::Duration::ZERO);
    let plan = Planner::builder()
        .generator(Renamed(GeometricGenerator::default()))
        .fallback(GeometricGenerator::default())
        .time_budget(spent)
        .build()
        .plan_text(&m, start, text)
        .unwrap();
    assert!(plan.parts.generator_fallback);
    outside::plan_met(&plan, &m);
    let AttemptOutcome::Accepted { passed_over, .. } = &plan.attempts[0].outcome else {
        panic!("{:?}", plan.attempts);
    };
    assert_eq!(passed_over[0].generator, "renamed");
    assert_eq!(
        passed_over[0].reason,
        RejectReason::Generation {
            error: GenerationError::TimeBudgetSpent
        }
    );
    // Without a fallback the plan fails and says why.
    let e = Planner::builder()
        .generator(Renamed(GeometricGenerator::default()))
        .no_fallback()
        .time_budget(spent)
        .build()
        .plan_text(&m, start, text)
        .unwrap_err();
    assert!(matches!(e, PlanError::NoPlan { .. }), "{e}");
    assert!(e.to_string().contains("time budget is spent"), "{e}");
}

#[test]
fn the_primary_is_asked_with_the_deadline_and_the_fallback_without() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let (start, text) = (centre(&m, 3, 4), "F[0,60] in(B)");
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let budget = Some(std::time::Duration::from_secs(3600));
    let plan = Planner::builder()
        .generator(Timed(seen.clone()))
        .fallback(GeometricGenerator::default())
        .time_budget(budget)
        .build()
        .plan_text(&m, start, text)
        .unwrap();
    assert_eq!(plan.parts.generator, "timed");
    assert_eq!(*seen.lock().unwrap(), [true]);
    // A primary that fails its check hands over to a fallback asked without a deadline.
    seen.lock().unwrap().clear();
    let plan = Planner::builder()
        .generator(Elsewhere)
        .fallback(Timed(seen.clone()))
        .time_budget(budget)
        .build()
        .plan_text(&m, start, text)
        .unwrap();
    assert_eq!(plan.parts.generator, "timed");
    assert_eq!(*seen.lock().unwrap(), [false]);
    // No budget, no deadline.
    seen.lock().unwrap().clear();
    Planner::builder()
        .generator(Timed(seen.clone()))
        .build()
        .plan_text(&m, start, text)
        .unwrap();
    assert_eq!(*seen.lock().unwrap(), [false]);
}
