//! The paper's pipeline: the default planner with the committed time predictor and trajectory
//! Transformer, the request-to-sub-task conversion, and the fallback.
#![cfg(feature = "learned")]

mod outside;

use stl_core::Interval;
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_learn::generator::GenSubTaskKind;
use stl_maze::{Cell, Maze};
use stl_plan::{
    AvoidWindow, Generated, GenerationError, GenerationRequest, LearnedGenerator, LearnedModels,
    Pipeline, Planner, PostProcess, TrajectoryGenerator, TravelTime, Visit, request_task,
};

const OPEN: &str = "\
#########
#A.....B#
#.......#
#...C...#
#.......#
#D.....E#
#########";

fn centre(m: &Maze, r: usize, c: usize) -> [f64; 2] {
    m.centre_of(Cell::new(r, c))
}

/// A request from the middle of `OPEN`'s third row, at rest, for `visits` within `horizon`.
fn at_rest_in_the_middle<'a>(
    m: &'a Maze,
    visits: &'a [Visit],
    horizon: usize,
) -> GenerationRequest<'a> {
    GenerationRequest {
        maze: m,
        start: centre(m, 3, 4),
        start_velocity: [0.0, 0.0],
        visits,
        avoid: &[],
        horizon,
        speed_bound: stl_plan::DEFAULT_SPEED_BOUND,
        draw: 0,
        deadline: None,
    }
}

/// A visit to B (the top right corner of `OPEN`) by step 40.
fn visit_b_by_40(m: &Maze) -> Visit {
    Visit {
        task: 0,
        key: 0,
        anchor: 0,
        region: "B".into(),
        target: centre(m, 1, 7),
        arrive_by: 40,
        depart: 40,
        corridor: None,
    }
}

#[test]
fn the_committed_models_load_and_make_the_default_planner() {
    let LearnedModels { travel, generator } =
        LearnedModels::embedded().expect("embedded records load");
    assert_eq!(
        generator.model().config,
        stl_learn::GeneratorConfig::default()
    );
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let est = TravelTime::estimate(travel.as_ref(), &m, &[(centre(&m, 3, 4), centre(&m, 1, 7))]);
    assert!(est[0].is_some_and(|t| t > 0.0));
    let planner = Planner::paper().unwrap();
    assert_eq!(planner.pipeline(), Some(Pipeline::Learned));
    assert_eq!(planner.travel_name(), "learned");
    assert_eq!(planner.generator_name(), "transformer");
    assert_eq!(
        planner.config().primary_margin,
        stl_plan::DEFAULT_PRIMARY_MARGIN
    );
    assert_eq!(
        planner.config().primary_time_margin,
        stl_plan::DEFAULT_PRIMARY_TIME_MARGIN
    );
    assert_eq!(
        planner.config().fallback_times,
        stl_plan::FallbackTimes::Own
    );
    // Each pipeline carries its own resampling rounds (the Transformer alone gets more), and
    // its own fallback: the geometric generator behind the default, the same Transformer leg
    // by leg behind the Transformer alone, which asks no margin of its first try.
    for p in Pipeline::ALL {
        let planner = Planner::for_pipeline(p).unwrap();
        let settings = p.settings();
        assert_eq!(
            planner.config().resample_rounds,
            settings.resample_rounds,
            "{p}"
        );
        let fallback = match p {
            Pipeline::Plain => None,
            Pipeline::Learned | Pipeline::LearnedBfs => Some("geometric"),
            Pipeline::Transformer | Pipeline::TransformerBfs => Some("transformer-legwise"),
        };
        assert_eq!(planner.fallback_name(), fallback, "{p}");
        if settings.legwise_fallback.is_some() {
            assert_eq!(planner.config().primary_margin, 0.0, "{p}");
            assert_eq!(planner.config().primary_time_margin, 0, "{p}");
        }
    }
    let legwise = generator.as_legwise(16);
    assert!(matches!(
        legwise.config.rollout,
        stl_plan::RolloutConfig::Legwise(_)
    ));
    assert_eq!(legwise.config.post.timing, stl_plan::Timing::Model);
    assert_eq!(
        (legwise.config.candidates, generator.config.candidates),
        (16, 4)
    );
    // Whichever generator's trajectory passes, the plan is checked and executable.
    let text = "F[0,60] (in(A) | in(E)) & G[0,80] !in(C)";
    let plan = planner.plan_text(&m, centre(&m, 2, 2), text).unwrap();
    outside::plan_met(&plan, &m);
    assert_eq!(plan.parts.pipeline, Some(Pipeline::Learned));
    // The generator named is the one that made the trajectory: the fallback flag agrees.
    assert_eq!(
        plan.parts.generator_fallback,
        plan.parts.generator == "geometric"
    );
    let exec = planner
        .execute(&plan, &m, &Vehicle::new(DynamicsKind::DoubleIntegrator))
        .unwrap();
    outside::exec_met(&plan, &m, &exec);
}

/// A generator whose trajectories never leave the start.
struct Standing;

impl TrajectoryGenerator for Standing {
    fn name(&self) -> &'static str {
        "standing"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        Ok(Generated {
            points: vec![req.start; req.horizon + 1],
            arrivals: vec![0; req.visits.len()],
        })
    }
}

#[test]
fn the_legwise_transformer_plans_when_the_first_generator_fails() {
    let generator = LearnedModels::embedded().unwrap().generator;
    let planner = Planner::builder()
        .generator(Standing)
        .fallback(generator.as_legwise(16))
        .build();
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let plan = planner
        .plan_text(&m, centre(&m, 3, 4), "F[0,60] in(B)")
        .unwrap();
    assert_eq!(plan.parts.generator, "transformer-legwise");
    assert!(plan.parts.generator_fallback);
    outside::plan_met(&plan, &m);
    // Alone, the first generator plans nothing.
    let alone = Planner::builder().generator(Standing).build();
    let e = alone
        .plan_text(&m, centre(&m, 3, 4), "F[0,60] in(B)")
        .unwrap_err();
    assert!(matches!(e, stl_plan::PlanError::NoPlan { .. }), "{e}");
}

#[test]
fn a_draw_past_its_token_budget_hands_the_plan_to_the_fallback() {
    let generator = LearnedModels::embedded().unwrap().generator;
    let mut frugal = generator.config.clone();
    frugal.tokens_per_step = Some(0.1);
    let planner = Planner::builder()
        .generator(generator.with_config(frugal))
        .fallback(stl_plan::GeometricGenerator::default())
        .build();
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let plan = planner
        .plan_text(&m, centre(&m, 3, 4), "F[0,60] in(B)")
        .unwrap();
    assert!(plan.parts.generator_fallback);
    assert_eq!(plan.parts.generator, "geometric");
    outside::plan_met(&plan, &m);
    let stl_plan::AttemptOutcome::Accepted { passed_over, .. } = &plan.attempts[0].outcome else {
        panic!("{:?}", plan.attempts);
    };
    assert_eq!(
        passed_over[0].reason,
        stl_plan::RejectReason::Generation {
            // 0.1 tokens a step of the horizon (60) and candidate (4).
            error: GenerationError::TokenBudgetSpent { budget: 24 }
        }
    );
    // With the default budget the same task is the Transformer's.
    let planner = Planner::builder()
        .generator(generator)
        .fallback(stl_plan::GeometricGenerator::default())
        .build();
    let plan = planner
        .plan_text(&m, centre(&m, 3, 4), "F[0,60] in(B)")
        .unwrap();
    assert_eq!(plan.parts.generator, "transformer");
}

#[test]
fn the_transformer_alone_plans_simple_tasks_with_no_fallback() {
    // Pipeline::TransformerBfs has no geometric fallback: a passing plan is the Transformer's,
    // here its first, whole-trajectory try.
    let planner = Planner::for_pipeline(Pipeline::TransformerBfs).unwrap();
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    for (start, text) in [
        (centre(&m, 3, 4), "F[0,60] in(B)"),
        (centre(&m, 3, 2), "F[0,60] (in(A) | in(D))"),
        (centre(&m, 5, 4), "F[0,60] in(E) & G[0,60] !in(C)"),
    ] {
        let plan = planner
            .plan_text(&m, start, text)
            .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(plan.parts.generator, "transformer", "{text}");
        assert!(!plan.parts.generator_fallback && !plan.parts.travel_fallback);
        assert_eq!(plan.parts.travel, "bfs");
        let exec = planner
            .execute(&plan, &m, &Vehicle::new(DynamicsKind::Unicycle))
            .unwrap();
        outside::exec_met(&plan, &m, &exec);
    }
}

#[test]
fn a_request_becomes_sorted_timed_subtasks() {
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let visits = [
        Visit {
            task: 0,
            key: 0,
            anchor: 0,
            region: "E".into(),
            target: centre(&m, 5, 7),
            arrive_by: 30,
            depart: 30,
            corridor: None,
        },
        Visit {
            task: 0,
            key: 0,
            anchor: 0,
            region: "B".into(),
            target: centre(&m, 1, 7),
            arrive_by: 60,
            depart: 75,
            corridor: Some("C".into()),
        },
    ];
    let avoid = [
        AvoidWindow {
            region: "D".into(),
            window: Interval::new(0, 200).unwrap(),
        },
        AvoidWindow {
            region: "A".into(),
            window: Interval::new(90, 120).unwrap(),
        },
    ];
    let req = GenerationRequest {
        maze: &m,
        start: centre(&m, 3, 4),
        start_velocity: [0.0, 0.0],
        visits: &visits,
        avoid: &avoid,
        horizon: 150,
        speed_bound: stl_plan::DEFAULT_SPEED_BOUND,
        draw: 0,
        deadline: None,
    };
    let task = request_task(&req).unwrap();
    // Generation stops at the last departure; avoid windows are cut there, later ones dropped.
    assert_eq!(task.steps, 75);
    let got: Vec<(GenSubTaskKind, (usize, usize), usize)> = task
        .subtasks
        .iter()
        .map(|s| (s.kind, s.window, s.time))
        .collect();
    assert_eq!(
        got,
        [
            (GenSubTaskKind::Avoid, (0, 75), 0),
            (GenSubTaskKind::Reach, (30, 30), 30),
            (GenSubTaskKind::Until, (30, 59), 59),
            (GenSubTaskKind::Stay, (60, 75), 60),
        ]
    );
    // An unknown region is an error, not a panic.
    let bad = [Visit {
        region: "Z".into(),
        ..visits[0].clone()
    }];
    let req = GenerationRequest {
        visits: &bad,
        ..req
    };
    assert_eq!(
        request_task(&req).unwrap_err(),
        stl_plan::GenerationError::UnknownRegion { region: "Z".into() }
    );
}

#[test]
fn candidates_are_a_batch_of_full_length_trajectories() {
    let shared = LearnedModels::embedded().unwrap().generator;
    let generator =
        LearnedGenerator::new(shared.model().clone(), stl_learn::device("flex").unwrap());
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let visits = [visit_b_by_40(&m)];
    let req = at_rest_in_the_middle(&m, &visits, 90);
    let c = generator.candidates(&req).unwrap();
    assert_eq!(c.len(), generator.config.candidates);
    for g in &c {
        assert_eq!(g.points.len(), 91);
        assert_eq!(g.points[0], req.start);
        assert_eq!(g.arrivals.len(), 1);
        // Generated up to the last visit (step 40), or on by up to half as many steps again
        // while B is not reached (the overrun), then held.
        assert!(g.points[60..].iter().all(|p| *p == g.points[60]));
    }
    // The mean rollout gets to B in time: generated up to step 40, then held.
    assert!(c[0].points[40..].iter().all(|p| *p == c[0].points[40]));
    assert_ne!(
        c[0].points, c[1].points,
        "sampled candidates differ from the mean"
    );
    assert_eq!(c[0], generator.generate(&req).unwrap());
    // Another attempt draws other candidates (none of them the mean), the same attempt the
    // same ones; a generator without noise has nothing to draw.
    let again = GenerationRequest { draw: 1, ..req };
    let d = generator.candidates(&again).unwrap();
    assert_eq!(d, generator.candidates(&again).unwrap());
    assert!(d.iter().all(|g| c.iter().all(|h| g.points != h.points)));
    assert!(generator.resamples());
    let mut quiet = generator.clone();
    if let stl_plan::RolloutConfig::Whole(w) = &mut quiet.config.rollout {
        w.noise = 0.0;
    }
    assert!(!quiet.resamples());
    // With growth each later draw samples more: 4, then 8, then 16, and the first draw is the
    // same batch as without it (the same seed, the same noise).
    let mut growing = generator.clone();
    growing.config.resample_growth = 2;
    assert_eq!(growing.candidates(&req).unwrap(), c);
    let wider = growing.candidates(&again).unwrap();
    assert_eq!(wider.len(), 8);
    assert_eq!(
        growing
            .candidates(&GenerationRequest { draw: 2, ..req })
            .unwrap()
            .len(),
        16
    );
    // A deadline already passed: no rollout, the budget's error.
    let late = GenerationRequest {
        deadline: Some(std::time::Instant::now()),
        ..req
    };
    assert_eq!(
        generator.candidates(&late),
        Err(stl_plan::GenerationError::TimeBudgetSpent)
    );
    // A token budget below what the draw needs (0.1 a step of the horizon and candidate:
    // fewer tokens than its first context pass and one step of its 4 rows): no rollout, the
    // budget's error; without a budget, or with one it fits in, the same candidates as with
    // the default.
    let mut frugal = generator.clone();
    frugal.config.tokens_per_step = Some(0.1);
    let budget = (0.1 * (req.horizon * 4) as f64).ceil() as u64;
    assert_eq!(
        frugal.candidates(&req),
        Err(stl_plan::GenerationError::TokenBudgetSpent { budget })
    );
    for roomy in [None, Some(1000.0)] {
        frugal.config.tokens_per_step = roomy;
        assert_eq!(frugal.candidates(&req).unwrap(), c);
    }
}

#[test]
fn smoothing_keeps_lines_and_the_start_and_damps_zigzags() {
    use stl_plan::smooth;
    let line: Vec<[f64; 2]> = (0..10).map(|t| [2.0 * t as f64, 1.0]).collect();
    let s = smooth(&line, 2);
    assert_eq!(s[0], line[0]);
    // From the start on: the windows near it shrink to stay centred, so a line keeps its
    // first steps (a window clipped on one side would pull point 1 ahead to x = 3).
    for t in 0..8 {
        assert!((s[t][0] - line[t][0]).abs() < 1e-12 && (s[t][1] - 1.0).abs() < 1e-12);
    }
    assert_eq!(smooth(&line, 0), line);
    let zigzag: Vec<[f64; 2]> = (0..10)
        .map(|t| [t as f64, if t % 2 == 0 { 0.0 } else { 1.0 }])
        .collect();
    let s = smooth(&zigzag, 1);
    // Interior points average three alternating values: 0, 1, 0 -> 1/3 and 1, 0, 1 -> 2/3.
    assert!((s[4][1] - 2.0 / 3.0).abs() < 1e-12 && (s[5][1] - 1.0 / 3.0).abs() < 1e-12);
}

const MAZE9: &str = include_str!("../../../examples/data/maze9.txt");

#[test]
fn a_chained_rollout_continues_the_rows_that_missed_a_piece_from_those_that_met_it() {
    use stl_learn::generator::GenSubTask;
    use stl_learn::{GenTask, RolloutOptions};
    use stl_maze::CellRect;
    let generator = LearnedGenerator::embedded().expect("embedded generator loads");
    let model = generator.model();
    let k = model.config.steps_per_token;
    let maze = Maze::from_text(MAZE9, 12.0).unwrap();
    let reach = |r: usize, c: usize, time: usize| GenSubTask {
        kind: GenSubTaskKind::Reach,
        rect: CellRect::single(Cell::new(r, c)),
        target: centre(&maze, r, c),
        window: (time - 4, time + 4),
        time,
    };
    // A to B around the wall between them, then down to C.
    let task = GenTask {
        start: centre(&maze, 1, 1),
        subtasks: vec![reach(1, 7, 64), reach(7, 1, 130)],
        steps: 130,
    };
    let noise = [0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1];
    let dev = stl_learn::device("flex").unwrap();
    let with = |select_pieces: bool| {
        let options = RolloutOptions {
            shield: true,
            select_pieces,
            ..Default::default()
        };
        model.generate_chained_with(&maze, &task, &noise, 11, &options, &dev)
    };
    let (own, selected) = (with(false), with(true));
    // The first piece ends a token after B's scheduled step.
    let end = (64 + k).div_ceil(k) * k;
    let met: Vec<bool> = own
        .iter()
        .map(|row| {
            let piece = &row[..=end];
            maze.first_collision(piece).is_none()
                && piece
                    .iter()
                    .any(|p| maze.cell_of(*p) == Some(Cell::new(1, 7)))
        })
        .collect();
    // The seed gives both kinds: rows that met the piece and rows that did not.
    assert!(met.contains(&true) && met.contains(&false), "{met:?}");
    for (i, row) in selected.iter().enumerate() {
        if met[i] {
            assert_eq!(row[..=end], own[i][..=end], "row {i} met the piece");
        } else {
            let donor = (0..own.len()).find(|&j| met[j] && own[j][..=end] == row[..=end]);
            assert!(
                donor.is_some(),
                "row {i} goes on from no row that met the piece"
            );
        }
        assert_eq!((row.len(), row[0]), (task.steps + 1, task.start));
    }
    assert_ne!(selected, own);
    assert_eq!(selected, with(true));
}

proptest::proptest! {
    /// On random walks through maze9's free cells: `keep_clear` keeps the start, never takes a
    /// point nearer a wall than it was, and never makes a free path collide.
    #[test]
    fn keep_clear_never_loses_clearance_nor_crosses_a_wall(
        steps in proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0), 1..60),
        keep in 0.5f64..3.0,
    ) {
        use stl_plan::keep_clear;
        let maze = Maze::from_text(MAZE9, 12.0).unwrap();
        // A random walk from a free cell's centre, cut where it would first cross a wall (the
        // generator's paths are collision-free before this step).
        let mut path = vec![maze.centre_of(Cell::new(1, 1))];
        for (dx, dy) in steps {
            let p = *path.last().unwrap();
            let q = [p[0] + dx, p[1] + dy];
            if !maze.segment_free(p, q) {
                break;
            }
            path.push(q);
        }
        let out = keep_clear(&maze, &path, keep);
        proptest::prop_assert_eq!(out.len(), path.len());
        proptest::prop_assert_eq!(out[0], path[0]);
        proptest::prop_assert!(maze.first_collision(&out).is_none());
        for (p, q) in path.iter().zip(&out) {
            let (before, after) = (maze.obstacle_distance(*p), maze.obstacle_distance(*q));
            proptest::prop_assert!(after >= before - 1e-9, "{p:?} -> {q:?}: {before} -> {after}");
        }
    }
}

#[test]
fn the_planner_and_eval_generator_post_process_a_rollout_the_same_way() {
    // A request at rest with one visit, as `eval generator` has it: the generator's own
    // post-processing (without eager legs, which the evaluation's tasks do not have) and the
    // evaluation's, both from the generator's settings, turn the same rollout into the same
    // trajectory.
    let shared = LearnedModels::embedded().unwrap().generator;
    let device = stl_learn::device("flex").unwrap();
    let generator = LearnedGenerator::new(shared.model().clone(), device.clone());
    let m = Maze::from_text(OPEN, 12.0).unwrap();
    let visits = [visit_b_by_40(&m)];
    let req = at_rest_in_the_middle(&m, &visits, 40);
    let task = request_task(&req).unwrap();
    let rollout = generator.model().generate_with(
        &[(&m, &task)],
        &[0.0],
        generator.config.seed,
        &stl_learn::RolloutOptions::default(),
        &device,
    );
    let raw = &rollout[0];
    let planner = generator.post_process(&req, false);
    let eval = PostProcess::for_task(&task, &generator.config.post, planner.cut);
    assert_eq!(planner.legs, eval.legs);
    // Loops are cut in both, except through B.
    let b = m.region("B").unwrap().rect;
    assert_eq!(planner.loops_kept_in, Some(vec![b]));
    assert_eq!(eval.loops_kept_in, planner.loops_kept_in);
    let (ours, theirs) = (planner.apply(&m, raw), eval.apply(&m, raw));
    assert_eq!(ours.len(), 41);
    assert_eq!(ours, theirs);
    // What the stages do, by hand: the path starts where the request does and is held at its
    // end up to the horizon.
    assert_eq!(ours[0], req.start);
    assert_ne!(ours, *raw, "smoothed and re-timed");
}

#[test]
fn on_a_map_larger_than_any_it_trained_on_the_transformer_plans_through_a_window() {
    // A 128x128 braided maze and the scaling table's three-visit sequence (the model trained
    // on maps up to 41x41, and sees one of at most 41x41 cells around each piece of the
    // task): the default pipeline's Transformer makes the plan (seeing the whole map, its
    // candidates missed and the geometric fallback planned), and both the plan and its
    // execution meet the formula judged from outside.
    let n = 128;
    let mut maze = stl_maze::perfect_maze(n, n, 12.0, 0.25, 3).unwrap();
    let start = maze.free_cells().next().unwrap();
    stl_maze::place_regions(&mut maze, 3, (n / 4) as u32, &[start], 3).unwrap();
    let mut from = start;
    let mut t = 0;
    let mut parts = Vec::new();
    for name in ["A", "B", "C"] {
        let to = maze.region(name).unwrap().rect.min();
        // 12 m cells at the nominal 2 m per step: 6 steps a cell, and half as long again.
        t += maze.bfs(from).unwrap().distance(to).unwrap() as usize * 9 + 10;
        parts.push(format!("F[0,{t}] in({name})"));
        from = to;
    }
    let formula = parts.join(" & ");
    let planner = Planner::for_pipeline(Pipeline::Learned).unwrap();
    let plan = planner
        .plan_text(&maze, maze.centre_of(start), &formula)
        .unwrap();
    assert_eq!(plan.parts.generator, "transformer", "{formula}");
    outside::plan_met(&plan, &maze);
    let exec = planner
        .execute(&plan, &maze, &Vehicle::new(DynamicsKind::DoubleIntegrator))
        .unwrap();
    outside::exec_met(&plan, &maze, &exec);
}
