//! The learned time predictor behind the planner's travel-time seam.
#![cfg(feature = "learned")]

mod outside;

use stl_dynamics::{DatasetConfig, generate_dataset};
use stl_learn::{ModelCard, TrainConfig, device, save_time_model, train_time_predictor};
use stl_maze::Maze;
use stl_plan::{LearnedTravelTime, Planner, TravelTime};

#[test]
fn a_trained_record_serves_the_planner() {
    let data = generate_dataset(
        &DatasetConfig {
            sizes: vec![5, 7],
            maps: 5,
            trajectories_per_map: 3,
            seed: 2,
            ..DatasetConfig::default()
        },
        |_, _| {},
    )
    .unwrap();
    let dev = device("flex").unwrap();
    let cfg = TrainConfig {
        max_steps: 5,
        eval_every: 5,
        ..TrainConfig::default()
    };
    let (model, report) = train_time_predictor(&data, &cfg, &dev, &mut |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("stl-zero-learned-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("tp");
    let card = ModelCard {
        kind: "time_predictor".into(),
        config: model.config.clone(),
        training: Some(cfg),
        report: Some(report),
        command: None,
    };
    save_time_model(&model, &card, &stem).unwrap();

    let travel = LearnedTravelTime::load(&stem, "flex").unwrap();
    let maze = Maze::from_text("#######\n#A...B#\n#.###.#\n#.#C#.#\n#######", 12.0).unwrap();
    let est = travel.estimate(
        &maze,
        &[([18.0, 18.0], [66.0, 18.0]), ([18.0, 18.0], [42.0, 42.0])],
    );
    // A number (the model's output is clamped at 0, so its sign says nothing), the same for
    // the same question.
    assert!(est[0].is_some_and(f64::is_finite), "{est:?}");
    let again = travel.estimate(&maze, &[([18.0, 18.0], [66.0, 18.0])]);
    assert_eq!(again[0], est[0]);
    assert_eq!(est[1], None, "C is walled off");

    let planner = Planner::builder().travel(travel).build();
    let plan = planner
        .plan_text(&maze, [18.0, 18.0], "F[0,100] in(B) | F[0,100] in(C)")
        .unwrap();
    assert_eq!(plan.parts.travel, "learned");
    outside::plan_met(&plan, &maze);
    assert!(matches!(
        LearnedTravelTime::load(&dir.join("nothing"), "flex"),
        Err(stl_learn::LearnError::Io(_) | stl_learn::LearnError::Record { .. })
    ));
}

#[test]
fn the_embedded_model_gives_a_fast_and_a_typical_time() {
    let travel = LearnedTravelTime::embedded().unwrap();
    let maze = Maze::from_text(
        "#########\n#A.....B#\n#.#####.#\n#.......#\n#########",
        12.0,
    )
    .unwrap();
    let c = |r, k| maze.centre_of(stl_maze::Cell::new(r, k));
    let pairs = [(c(1, 1), c(1, 7)), (c(1, 1), c(3, 7)), (c(1, 1), c(1, 2))];
    let ranges = travel.estimate_range(&maze, &pairs, stl_plan::DEFAULT_SPEED_BOUND);
    let typical = travel.estimate(&maze, &pairs);
    for (k, (r, t)) in ranges.iter().zip(&typical).enumerate() {
        let r = r.unwrap();
        // The typical time is the seam's `estimate`; the fast quantile lies below it.
        assert!((r.typical() - t.unwrap()).abs() < 1e-6, "pair {k}");
        assert!(r.fast() < r.typical(), "pair {k}: {r:?}");
    }
    // Farther along the corridor takes longer, at both quantiles.
    let (near, far) = (ranges[2].unwrap(), ranges[0].unwrap());
    assert!(near.fast() < far.fast() && near.typical() < far.typical());
    // A cell outside the map is unreachable at both ends.
    let outside = travel.estimate_range(&maze, &[(c(1, 1), [500.0, 500.0])], 3.0);
    assert_eq!(outside, vec![None]);
}

#[test]
fn beyond_its_largest_side_the_model_hands_the_map_to_the_bfs_estimates() {
    let travel = LearnedTravelTime::embedded().unwrap();
    assert_eq!(
        travel.largest_side(),
        stl_plan::DEFAULT_TIME_MODEL_LARGEST_SIDE
    );
    let bfs = stl_plan::BfsTravelTime::default();
    // An open 41 x 42 floor: one cell past the default, so the BFS estimates answer...
    let big = Maze::open(41, 42, 12.0).unwrap();
    let c = |m: &Maze, r, k| m.centre_of(stl_maze::Cell::new(r, k));
    let pairs = [
        (c(&big, 1, 1), c(&big, 30, 35)),
        (c(&big, 5, 5), c(&big, 5, 6)),
    ];
    assert_eq!(travel.estimate(&big, &pairs), bfs.estimate(&big, &pairs));
    assert_eq!(
        travel.estimate_range(&big, &pairs, 3.0),
        bfs.estimate_range(&big, &pairs, 3.0)
    );
    // ...while on 41 x 41 the model does (its numbers are not the BFS ones), and with the
    // limit raised it answers on the larger floor too.
    let edge = Maze::open(41, 41, 12.0).unwrap();
    let on_edge = [(c(&edge, 1, 1), c(&edge, 30, 35))];
    assert_ne!(
        travel.estimate(&edge, &on_edge),
        bfs.estimate(&edge, &on_edge)
    );
    let everywhere = travel.with_largest_side(usize::MAX);
    assert_ne!(
        everywhere.estimate(&big, &pairs),
        bfs.estimate(&big, &pairs)
    );
}
