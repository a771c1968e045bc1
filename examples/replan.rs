//! Replanning on a map that changes while the robot drives, with events from your own source.
//!
//! A warehouse aisle: the robot must reach the charger C within 100 steps and never enter the
//! loading zone L. A "sensor" of ours reports, at step 10, that a pallet blocks the aisle the
//! first plan uses; the executor replans for what the formula still asks from there, and the
//! verdict is judged on the whole executed path, every step with the map it had.
//!
//! Run: `cargo run --example replan`.

use stl_zero::maze::{Cell, MapChange, MapEvent};
use stl_zero::plan::{Executor, ReplanResult, SimulateOptions, SimulationOutcome};
use stl_zero::{DynamicsKind, Maze, Planner, Vehicle, parse};

/// Our event source: what the robot's perception reports at each step (here, one pallet).
fn sensor(step: usize) -> Option<MapChange> {
    (step == 10).then(|| MapChange::Block {
        cells: vec![Cell::new(1, 6), Cell::new(2, 6)],
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let maze = Maze::from_text(
        "\
############
#.........C#
#.........##
#.###L##...#
#..........#
############",
        12.0,
    )?;
    let formula = parse("F[0,100] in(C) & G[0,100] !in(L)")?;
    let start = maze.centre_of(Cell::new(1, 1));
    let planner = Planner::plain();
    let robot = Vehicle::new(DynamicsKind::Unicycle);
    let mut run = Executor::new(
        &planner,
        &maze,
        start,
        &formula,
        &robot,
        SimulateOptions::default(),
    )?;
    for step in 0..=formula.horizon() {
        if let Some(change) = sensor(step) {
            let applied = run.apply(&MapEvent::new(step, change))?;
            println!(
                "step {step}: {} ({})",
                applied.change,
                if applied.plan_still_good {
                    "plan still good"
                } else {
                    "replanning"
                }
            );
        }
    }
    let result = run.finish()?;
    for r in &result.replans {
        if let ReplanResult::Planned { branch } = &r.result {
            println!(
                "replanned at step {} in {:.0} us: {branch}",
                r.step, r.micros
            );
        }
    }
    println!(
        "{} steps, {} in blocked cells: {:?}",
        result.executed.len(),
        result.blocked_steps.len(),
        result.outcome
    );
    assert_eq!(result.outcome, SimulationOutcome::Met);
    Ok(())
}
