//! Timed trajectories: time stamps, velocities and headings agree with the positions.

use proptest::prelude::*;
use stl_dynamics::{DynamicsError, TimedTrajectory};

#[test]
fn a_trajectory_that_stops_and_turns_by_hand() {
    // East 2 m, stand, north 1 m, with dt 0.5 s.
    let t = TimedTrajectory::from_positions(&[[0.0, 0.0], [2.0, 0.0], [2.0, 0.0], [2.0, 1.0]], 0.5)
        .unwrap();
    let rows: Vec<[f64; 5]> = t
        .samples()
        .iter()
        .map(|s| [s.t, s.vx, s.vy, s.heading, s.x])
        .collect();
    let north = std::f64::consts::FRAC_PI_2;
    assert_eq!(
        rows,
        vec![
            [0.0, 4.0, 0.0, 0.0, 0.0],
            // Standing: no velocity, the last heading kept.
            [0.5, 0.0, 0.0, 0.0, 2.0],
            [1.0, 0.0, 2.0, north, 2.0],
            // The last sample carries the step that reached it.
            [1.5, 0.0, 2.0, north, 2.0],
        ]
    );
    // Standing still first: the heading of the first move.
    let t = TimedTrajectory::from_positions(&[[0.0, 0.0], [0.0, 0.0], [-1.0, 0.0]], 1.0).unwrap();
    assert_eq!(t.samples()[0].heading, std::f64::consts::PI);
}

#[test]
fn bad_input_gets_typed_errors() {
    assert!(matches!(
        TimedTrajectory::from_positions(&[], 0.5),
        Err(DynamicsError::EmptyReference)
    ));
    assert!(matches!(
        TimedTrajectory::from_positions(&[[0.0, 0.0], [f64::NAN, 1.0]], 0.5),
        Err(DynamicsError::NonFiniteReference { step: 1 })
    ));
    assert!(matches!(
        TimedTrajectory::from_positions(&[[0.0, 0.0]], 0.0),
        Err(DynamicsError::Config(_))
    ));
}

proptest! {
    #[test]
    fn stamps_step_by_dt_and_velocities_reintegrate_the_positions(
        points in prop::collection::vec((-50.0f64..50.0, -50.0f64..50.0), 1..40),
        dt in 0.05f64..2.0,
    ) {
        let positions: Vec<[f64; 2]> = points.iter().map(|&(x, y)| [x, y]).collect();
        let t = TimedTrajectory::from_positions(&positions, dt).unwrap();
        let s = t.samples();
        prop_assert_eq!(t.positions(), positions.clone());
        for k in 0..s.len() {
            prop_assert!((s[k].t - k as f64 * dt).abs() < 1e-9);
            if k + 1 < s.len() {
                prop_assert!((s[k].x + s[k].vx * dt - s[k + 1].x).abs() < 1e-9);
                prop_assert!((s[k].y + s[k].vy * dt - s[k + 1].y).abs() < 1e-9);
            }
            if s[k].vx != 0.0 || s[k].vy != 0.0 {
                prop_assert_eq!(s[k].heading, s[k].vy.atan2(s[k].vx));
            }
        }
    }
}
