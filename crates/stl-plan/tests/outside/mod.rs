//! Checks from outside the planner: every plan or run a test calls a success is also judged by
//! `stl-verify`, which reads the formula and the map on its own.

#![allow(dead_code)]

use stl_core::Formula;
use stl_maze::Maze;
use stl_plan::{Execution, Plan, Simulation};
use stl_verify::{Maps, judge};

/// The plan's nominal trajectory meets its formula on `maze`, judged from outside.
pub fn plan_met(plan: &Plan, maze: &Maze) {
    let v = judge(&plan.formula, &Maps::fixed(maze), &plan.nominal).expect("judged");
    assert!(v.met(), "nominal of {}: {v:?}", plan.formula);
}

/// The execution succeeded by its own account and by the outside judge's.
pub fn exec_met(plan: &Plan, maze: &Maze, exec: &Execution) {
    assert!(
        exec.success,
        "{}: executed rho {}",
        plan.formula, exec.executed_robustness
    );
    let v = judge(&plan.formula, &Maps::fixed(maze), &exec.executed).expect("judged");
    assert!(
        v.met(),
        "executed ({}) of {}: {v:?}",
        exec.robot,
        plan.formula
    );
}

/// The closed-loop run met `formula` by the outside judge: every step on the map in force
/// then (the events applied to a clone of `initial` at the steps the run reports), no motion
/// into a closed cell, and the run's own count of blocked steps the judge's.
pub fn run_met(formula: &Formula, initial: &Maze, run: &Simulation) {
    let changes: Vec<_> = run
        .events
        .iter()
        .map(|e| (e.step, e.change.clone()))
        .collect();
    let maps = Maps::changing(initial, &changes).expect("the events apply");
    let v = judge(formula, &maps, &run.executed).expect("judged");
    assert!(v.met(), "run of {formula}: {v:?}");
    assert_eq!(run.blocked_steps, v.blocked_steps, "blocked steps");
}
