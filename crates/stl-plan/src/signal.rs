//! A trajectory as an STL signal: positions, finite-difference velocities, and optionally the
//! clearance to the nearest obstacle.

use stl_core::{Formula, Signal, StlError};
use stl_maze::Maze;

/// Whether `f` reads the `clearance` component (so that the signal must carry it).
pub fn needs_clearance(f: &Formula) -> bool {
    f.components().iter().any(|c| c == "clearance")
}

/// A trajectory as a signal: `x`, `y`, and the finite-difference velocity `vx`, `vy` and
/// `speed` in metres per step, so that formulas may also constrain speed.
pub fn trajectory_signal(points: &[[f64; 2]]) -> Result<Signal, StlError> {
    let (names, cols) = kinematic_columns(points);
    Signal::new(names, cols)
}

/// [`trajectory_signal`] plus, when `with_clearance`, a `clearance` component: the distance to
/// the nearest obstacle cell or map border (`Maze::obstacle_distance`), so that formulas such as
/// `G[0,50] clearance > 2` ask for a safety margin.
pub fn trajectory_signal_on(
    maze: &Maze,
    points: &[[f64; 2]],
    with_clearance: bool,
) -> Result<Signal, StlError> {
    let (mut names, mut cols) = kinematic_columns(points);
    if with_clearance {
        names.push("clearance".to_string());
        cols.push(points.iter().map(|p| maze.obstacle_distance(*p)).collect());
    }
    Signal::new(names, cols)
}

fn kinematic_columns(points: &[[f64; 2]]) -> (Vec<String>, Vec<Vec<f64>>) {
    let n = points.len();
    let mut cols: Vec<Vec<f64>> = (0..5).map(|_| Vec::with_capacity(n)).collect();
    for t in 0..n {
        let next = points[(t + 1).min(n - 1)];
        let prev = points[t.saturating_sub(1)];
        let span = ((t + 1).min(n - 1) - t.saturating_sub(1)).max(1) as f64;
        let (vx, vy) = ((next[0] - prev[0]) / span, (next[1] - prev[1]) / span);
        cols[0].push(points[t][0]);
        cols[1].push(points[t][1]);
        cols[2].push(vx);
        cols[3].push(vy);
        cols[4].push(vx.hypot(vy));
    }
    let names = ["x", "y", "vx", "vy", "speed"].map(String::from).to_vec();
    (names, cols)
}
