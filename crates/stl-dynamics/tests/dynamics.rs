use nalgebra::{Vector2, Vector4};
use proptest::prelude::*;
use stl_dynamics::{
    DatasetConfig, DatasetReader, DoubleIntegrator, Dynamics, DynamicsError, DynamicsKind,
    SpeedProfile, Unicycle, Vehicle, follow_polyline, generate_dataset, hindsight_samples,
    read_dataset, write_dataset,
};
use stl_maze::{Cell, MapPreset, Maze};

#[test]
fn double_integrator_matches_hand_integration() {
    let di = DoubleIntegrator::default(); // dt = 0.5
    let mut x = Vector4::new(1.0, 2.0, 0.0, 1.0);
    // u0 = (2, 0): p = (1 + 0 + 0.25, 2 + 0.5 + 0), v = (1, 1).
    x = di.step(&x, &Vector2::new(2.0, 0.0));
    assert_eq!(x, Vector4::new(1.25, 2.5, 1.0, 1.0));
    // u1 = (0, -2): p = (1.25 + 0.5, 2.5 + 0.5 - 0.25), v = (1, 0).
    x = di.step(&x, &Vector2::new(0.0, -2.0));
    assert_eq!(x, Vector4::new(1.75, 2.75, 1.0, 0.0));
    // Acceleration beyond 4 m/s^2 is clipped to 4 along its direction.
    let y = di.step(&Vector4::zeros(), &Vector2::new(30.0, 40.0));
    assert!((y[2] - 1.2).abs() < 1e-12 && (y[3] - 1.6).abs() < 1e-12);
}

#[test]
fn unicycle_straight_line_and_constant_turn() {
    let uni = Unicycle::default(); // dt = 0.5
    let mut x = Vector4::new(0.0, 0.0, std::f64::consts::FRAC_PI_2, 2.0);
    for _ in 0..4 {
        x = uni.step(&x, &Vector2::new(0.0, 0.0));
    }
    assert!((x[0]).abs() < 1e-12 && (x[1] - 4.0).abs() < 1e-12);
    // Turn at 1 rad/s with v = 2: a circle of radius 2 around (0, 2).
    let mut x = Vector4::new(0.0, 0.0, 0.0, 2.0);
    for _ in 0..3 {
        x = uni.step(&x, &Vector2::new(0.0, 1.0));
    }
    let th: f64 = 1.5;
    assert!((x[0] - 2.0 * th.sin()).abs() < 1e-12);
    assert!((x[1] - 2.0 * (1.0 - th.cos())).abs() < 1e-12);
    assert!((x[2] - th).abs() < 1e-12 && (x[3] - 2.0).abs() < 1e-12);
    // Acceleration first: v' = 2 + 4 * 0.5 = 4, then the straight move at v'.
    let y = uni.step(&Vector4::new(0.0, 0.0, 0.0, 2.0), &Vector2::new(9.0, 0.0));
    assert_eq!(y, Vector4::new(2.0, 0.0, 0.0, 4.0));
}

proptest! {
    #[test]
    fn double_integrator_bounds_hold(
        v in (-6.0f64..6.0, -6.0f64..6.0), u in (-1e3f64..1e3, -1e3f64..1e3), steps in 1usize..20
    ) {
        let di = DoubleIntegrator::default();
        let mut x = Vector4::new(0.0, 0.0, v.0, v.1);
        if x[2].hypot(x[3]) > di.max_speed { x[2] *= 0.5; x[3] *= 0.5; }
        for _ in 0..steps {
            let a = di.saturate(&x, &Vector2::new(u.0, u.1));
            prop_assert!(a.norm() <= di.max_accel + 1e-9);
            x = di.step(&x, &Vector2::new(u.0, u.1));
            prop_assert!(x[2].hypot(x[3]) <= di.max_speed + 1e-9, "speed {}", x[2].hypot(x[3]));
        }
    }

    #[test]
    fn unicycle_bounds_hold(
        v in 0.0f64..6.0, th in -3.2f64..3.2, u in (-1e3f64..1e3, -1e3f64..1e3), steps in 1usize..20
    ) {
        let uni = Unicycle::default();
        let mut x = Vector4::new(0.0, 0.0, th, v);
        for _ in 0..steps {
            let a = uni.saturate(&x, &Vector2::new(u.0, u.1));
            prop_assert!(a[0].abs() <= uni.max_accel + 1e-12);
            prop_assert!(a[1].abs() <= uni.max_turn_rate + 1e-12);
            x = uni.step(&x, &Vector2::new(u.0, u.1));
            prop_assert!((0.0..=uni.max_speed).contains(&x[3]));
            prop_assert!(x[2].abs() <= std::f64::consts::PI + 1e-12);
        }
    }

    #[test]
    fn tracked_rollouts_respect_bounds_on_random_references(
        pts in proptest::collection::vec((0.0f64..60.0, 0.0f64..60.0), 2..6), kind in 0usize..2
    ) {
        let pts: Vec<[f64; 2]> = pts.into_iter().map(|(x, y)| [x, y]).collect();
        let reference = follow_polyline(&pts, &SpeedProfile { cruise: 4.0, accel: 2.0, corner: 2.0 });
        let run = Vehicle::new(DynamicsKind::ALL[kind]).execute(&reference, None).unwrap();
        for (s, u) in run.states.iter().skip(1).zip(&run.inputs) {
            match kind {
                0 => {
                    prop_assert!(s[2].hypot(s[3]) <= 6.0 + 1e-9);
                    prop_assert!(u[0].hypot(u[1]) <= 4.0 + 1e-9);
                }
                _ => {
                    prop_assert!((0.0..=6.0).contains(&s[3]));
                    prop_assert!(u[0].abs() <= 4.0 + 1e-12 && u[1].abs() <= 2.0 + 1e-12);
                }
            }
        }
    }
}

/// Goal tolerance of the tracking tests: 1 m, a twelfth of a 12 m cell.
const GOAL_TOLERANCE: f64 = 1.0;

fn end_error(kind: DynamicsKind, pts: &[[f64; 2]]) -> (f64, f64) {
    let mut reference = follow_polyline(pts, &SpeedProfile::default());
    let goal = *reference.last().unwrap();
    reference.extend(std::iter::repeat_n(goal, 10));
    let run = Vehicle::new(kind).execute(&reference, None).unwrap();
    let end = *run.positions().last().unwrap();
    (
        (end[0] - goal[0]).hypot(end[1] - goal[1]),
        run.max_tracking_error(&reference),
    )
}

#[test]
fn straight_and_l_shaped_references_end_at_the_goal() {
    for kind in DynamicsKind::ALL {
        let (e, max) = end_error(kind, &[[6.0, 6.0], [66.0, 6.0]]);
        assert!(e < GOAL_TOLERANCE, "{kind:?} straight: {e}");
        assert!(max < 2.0, "{kind:?} straight: max error {max}");
        let (e, max) = end_error(kind, &[[6.0, 6.0], [54.0, 6.0], [54.0, 54.0]]);
        assert!(e < GOAL_TOLERANCE, "{kind:?} L: {e}");
        assert!(max < 2.5, "{kind:?} L: max error {max}");
    }
}

#[test]
fn tracking_error_is_bounded_on_a_maze_path() {
    for seed in 0..10 {
        let maze = MapPreset::L9.generate(seed).unwrap();
        let free: Vec<Cell> = maze.free_cells().collect();
        let (a, b) = (free[0], *free.last().unwrap());
        let path = maze.bfs(a).unwrap().path_to(&maze, b).unwrap();
        let pts: Vec<[f64; 2]> = path.iter().map(|c| maze.centre_of(*c)).collect();
        let reference = follow_polyline(&pts, &SpeedProfile::default());
        for kind in DynamicsKind::ALL {
            let run = Vehicle::new(kind).execute(&reference, Some(&maze)).unwrap();
            assert!(
                run.collision.is_none(),
                "seed {seed} {kind:?}: {:?}",
                run.collision
            );
            let err = run.max_tracking_error(&reference);
            assert!(err < 3.0, "seed {seed} {kind:?}: tracking error {err}");
        }
    }
}

#[test]
fn collisions_are_reported() {
    let maze = Maze::from_text("...\n.#.\n...", 12.0).unwrap();
    // Straight through the obstacle at the centre.
    let reference = follow_polyline(&[[6.0, 18.0], [30.0, 18.0]], &SpeedProfile::default());
    let run = Vehicle::new(DynamicsKind::DoubleIntegrator)
        .execute(&reference, Some(&maze))
        .unwrap();
    let c = run.collision.unwrap();
    assert!(c.step > 0 && c.position[0] >= 12.0 - 3.0);
    assert!(matches!(
        Vehicle::new(DynamicsKind::Unicycle).execute(&[], None),
        Err(DynamicsError::EmptyReference)
    ));
    assert!(matches!(
        Vehicle::new(DynamicsKind::Unicycle).execute(&[[0.0, 0.0], [f64::NAN, 0.0]], None),
        Err(DynamicsError::NonFiniteReference { step: 1 })
    ));
}

fn small() -> DatasetConfig {
    DatasetConfig {
        maps: 6,
        trajectories_per_map: 4,
        seed: 42,
        ..DatasetConfig::default()
    }
}

#[test]
fn same_seed_same_bytes() {
    let mut a = Vec::new();
    write_dataset(&generate_dataset(&small(), |_, _| {}).unwrap(), &mut a).unwrap();
    let mut b = Vec::new();
    write_dataset(&generate_dataset(&small(), |_, _| {}).unwrap(), &mut b).unwrap();
    assert_eq!(a, b);
    let mut c = Vec::new();
    let other = DatasetConfig {
        seed: 43,
        ..small()
    };
    write_dataset(&generate_dataset(&other, |_, _| {}).unwrap(), &mut c).unwrap();
    assert_ne!(a, c);
}

#[test]
fn round_trip_and_streaming() {
    let d = generate_dataset(&small(), |_, _| {}).unwrap();
    assert_eq!(d.trajectories.len(), 24);
    let mut bytes = Vec::new();
    write_dataset(&d, &mut bytes).unwrap();
    assert_eq!(read_dataset(bytes.as_slice()).unwrap(), d);
    let reader = DatasetReader::new(bytes.as_slice()).unwrap();
    assert_eq!(reader.config(), &small());
    assert_eq!(reader.count(), 6 + 24);
}

#[test]
fn truncated_or_foreign_files_are_typed_errors() {
    let d = generate_dataset(&small(), |_, _| {}).unwrap();
    let mut bytes = Vec::new();
    write_dataset(&d, &mut bytes).unwrap();
    for cut in [bytes.len() - 1, bytes.len() - 20, bytes.len() / 2, 20] {
        match read_dataset(&bytes[..cut]) {
            Err(DynamicsError::Corrupt(_)) => {}
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
    let mut wrong = bytes.clone();
    wrong[8] = 9;
    assert!(matches!(
        read_dataset(wrong.as_slice()),
        Err(DynamicsError::Format { .. })
    ));
    assert!(matches!(
        read_dataset(&b"PNG\x89...."[..]),
        Err(DynamicsError::Format { .. })
    ));
    let mut flipped = bytes.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x7f;
    assert!(read_dataset(flipped.as_slice()).is_err());
}

#[test]
fn trajectories_never_enter_obstacles() {
    let d = generate_dataset(
        &DatasetConfig {
            maps: 12,
            seed: 7,
            ..DatasetConfig::default()
        },
        |_, _| {},
    )
    .unwrap();
    assert!(
        d.trajectories.len() > 12 * 7,
        "{} trajectories",
        d.trajectories.len()
    );
    for t in &d.trajectories {
        let maze = &d.maps[t.map as usize];
        let pts: Vec<[f64; 2]> = t
            .positions
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64])
            .collect();
        assert!(maze.path_free(&pts), "trajectory on map {} collides", t.map);
    }
    let samples = hindsight_samples(&d, 10, 60, 1);
    assert_eq!(samples.len(), d.trajectories.len() * 10);
    for s in &samples {
        assert!(s.steps >= 1 && s.steps <= 60 && s.min_steps <= s.steps);
    }
    assert_eq!(samples, hindsight_samples(&d, 10, 60, 1));
}

#[test]
fn dataset_configurations_that_cannot_be_met_say_which_setting() {
    let cases: [(DatasetConfig, &str); 7] = [
        (
            DatasetConfig {
                buildings: 1,
                building_sizes: vec![40, 8],
                ..small()
            },
            "building_sizes",
        ),
        (
            DatasetConfig {
                sizes: vec![],
                ..small()
            },
            "sizes",
        ),
        (
            DatasetConfig {
                sizes: vec![5, 2],
                ..small()
            },
            "at least 3",
        ),
        (
            DatasetConfig {
                dynamics: vec![],
                ..small()
            },
            "model",
        ),
        (
            DatasetConfig {
                goals_per_trajectory: 0,
                ..small()
            },
            "goals_per_trajectory",
        ),
        (
            DatasetConfig {
                jitter: 0.5,
                ..small()
            },
            "jitter",
        ),
        (
            DatasetConfig {
                speed: (2.0, 1.0),
                ..small()
            },
            "speed range",
        ),
    ];
    for (config, key) in cases {
        match generate_dataset(&config, |_, _| {}) {
            Err(DynamicsError::Config(m)) => assert!(m.contains(key), "{m} lacks {key}"),
            other => panic!("{key}: {:?}", other.map(|d| d.trajectories.len())),
        }
    }
    let e = generate_dataset(
        &DatasetConfig {
            maze_share: 1.5,
            ..small()
        },
        |_, _| {},
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "dataset configuration: maze_share must lie in [0, 1]"
    );
}

#[test]
fn the_data_covers_speeds_up_to_its_top_cruise() {
    // Cruises are drawn from 1 to 3 m/step: the fastest executed steps come near 3 (the
    // trackers follow the reference closely), the slowest trajectories stay under it.
    let d = generate_dataset(&small(), |_, _| {}).unwrap();
    let (p99, top) = (
        d.observed_speed(0.99).unwrap(),
        d.observed_speed(1.0).unwrap(),
    );
    assert!(
        p99 > 2.5 && p99 <= top,
        "99th percentile {p99}, fastest {top}"
    );
    assert!(top < 3.6, "fastest {top}");
    let slow = DatasetConfig {
        speed: (1.0, 1.5),
        ..small()
    };
    let s = generate_dataset(&slow, |_, _| {}).unwrap();
    assert!(s.observed_speed(0.99).unwrap() < 1.8);
    let empty = stl_dynamics::Dataset {
        trajectories: Vec::new(),
        ..d
    };
    assert_eq!(empty.observed_speed(0.5), None);
}

#[test]
fn building_floors_come_after_the_other_maps_and_leave_them_as_they_were() {
    let plain = generate_dataset(&small(), |_, _| {}).unwrap();
    let config = DatasetConfig {
        buildings: 3,
        building_sizes: vec![9, 45],
        ..small()
    };
    let mut seen = Vec::new();
    let with = generate_dataset(&config, |done, total| seen.push((done, total))).unwrap();
    assert_eq!(seen.last(), Some(&(9, 9)));
    assert_eq!(with.maps[..6], plain.maps[..]);
    let first: Vec<_> = with.trajectories.iter().filter(|t| t.map < 6).collect();
    assert_eq!(first, plain.trajectories.iter().collect::<Vec<_>>());
    for m in &with.maps[6..] {
        // Sides drawn from 9 and 45 (an office floor rounds down to whole rooms).
        for side in [m.rows(), m.cols()] {
            assert!(
                (6..=9).contains(&side) || (41..=45).contains(&side),
                "{side}"
            );
        }
        assert!(m.free_space_connected());
    }
    for t in with.trajectories.iter().filter(|t| t.map >= 6) {
        let pts: Vec<[f64; 2]> = t
            .positions
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64])
            .collect();
        assert!(with.maps[t.map as usize].path_free(&pts), "map {}", t.map);
    }
    assert_eq!(with.trajectories.len(), 9 * 4);
    let mut bytes = Vec::new();
    write_dataset(&with, &mut bytes).unwrap();
    assert_eq!(read_dataset(bytes.as_slice()).unwrap(), with);
}

#[test]
fn a_dataset_file_of_format_version_1_still_reads() {
    // Written by the build before the building fields (`stl-zero dataset --maps 2
    // --trajectories 2 --sizes 5 --seed 3`): its configuration reads with no buildings.
    let bytes = include_bytes!("fixtures/dataset-v1.bin");
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 1);
    let d = read_dataset(&bytes[..]).unwrap();
    let expected = DatasetConfig {
        sizes: vec![5],
        maps: 2,
        trajectories_per_map: 2,
        seed: 3,
        ..DatasetConfig::default()
    };
    assert_eq!(d.config, expected);
    assert_eq!((d.maps.len(), d.trajectories.len()), (2, 4));
    // The same configuration today gives the same maps and trajectories.
    let again = generate_dataset(&expected, |_, _| {}).unwrap();
    assert_eq!((again.maps, again.trajectories), (d.maps, d.trajectories));
}
