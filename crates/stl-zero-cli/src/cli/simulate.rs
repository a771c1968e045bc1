//! `stl-zero simulate`: plan, then execute on a map that changes, replanning at the events.

use std::path::PathBuf;

use clap::Args;
use stl_dynamics::Vehicle;
use stl_maze::MapEvents;
use stl_plan::{
    Pipeline, ReplanReason, ReplanResult, SimulateOptions, Simulation, SimulationOutcome,
    StopReason, simulate,
};

use super::dataset::dynamics_kind;
use super::plan::{ModelArgs, OutputArgs, TaskArgs, parse_point, planner_parts};
use super::suite::{event_timing, on_robot};
use crate::error::CliError;
use crate::map_file::load_map;
use crate::picture::render_simulation_svg;

/// Arguments of `stl-zero simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Map events, JSON: `{"events": [{"step": 12, "kind": "block", "cells": [{"row": 1,
    /// "col": 3}]}, ...]}`; kinds `block`, `free`, `move_region` (`region`, `to`),
    /// `add_region` (`region`, `rect`), `remove_region` (`region`).
    #[arg(long)]
    events: PathBuf,
    /// The planner (as for `plan`).
    #[arg(long, default_value_t = Pipeline::Plain)]
    pipeline: Pipeline,
    #[command(flatten)]
    models: ModelArgs,
    /// Follow the first plan whatever happens (the no-replanning baseline).
    #[arg(long)]
    no_replan: bool,
    /// An event that would block the robot's own cell at its step: `refuse` it (an error)
    /// or let it `wait` until the robot has left the cell (and its step into the event's step
    /// no longer crosses it).
    #[arg(long, default_value = "refuse")]
    on_robot: String,
    /// An event with a trigger cell comes when the robot reaches that cell, at its step at the
    /// latest (`progress`), or at its step whatever the robot does (`step`).
    #[arg(long, default_value = "progress")]
    event_timing: String,
    #[command(flatten)]
    output: OutputArgs,
}

pub fn run(args: SimulateArgs) -> Result<(), CliError> {
    let task = &args.task;
    let maze = load_map(&task.map, task.cell_size)?;
    let events: MapEvents = serde_json::from_str(&std::fs::read_to_string(&args.events)?)?;
    let start = parse_point(&task.start)?;
    let formula = stl_core::parse(&task.formula)?;
    let kind = dynamics_kind(&task.dynamics)?;
    let planner = planner_parts(args.pipeline, &args.models)?
        .selector_kind(task.selector, task.seed)
        .budget(task.budget)
        .build();
    let options = SimulateOptions {
        replan: !args.no_replan,
        on_robot: on_robot(&args.on_robot)?,
        event_timing: event_timing(&args.event_timing)?,
        ..SimulateOptions::default()
    };
    let run = simulate(
        &planner,
        &maze,
        start,
        &formula,
        &events,
        &Vehicle::new(kind),
        &options,
    )?;
    if args.output.json {
        println!("{}", serde_json::to_string_pretty(&run)?);
    } else {
        print_text(&formula, kind.short(), &run);
    }
    args.output
        .write_pictures(|| render_simulation_svg(&maze, &run, &formula.to_string()))?;
    Ok(())
}

fn print_text(formula: &stl_core::Formula, robot: &str, run: &Simulation) {
    println!("formula:  {formula}");
    for (k, e) in run.events.iter().enumerate() {
        let waited = if e.step > e.due {
            format!(" (due at step {}, waited for the robot to leave)", e.due)
        } else if e.triggered {
            format!(
                " (due at step {}, the robot reached its trigger cell)",
                e.due
            )
        } else {
            String::new()
        };
        println!(
            "event {k} at step {}{waited}: {} -> {}",
            e.step,
            e.change,
            if e.plan_still_good {
                "plan still good"
            } else {
                "plan fails its check"
            }
        );
        for r in run.replans.iter().filter(|r| r.event == k) {
            let why = match r.reason {
                ReplanReason::Collision { step } => format!("collision at step {step}"),
                ReplanReason::FormulaAtRisk => "formula at risk".to_string(),
                ReplanReason::ThinMargin {
                    robustness,
                    clearance,
                    margin,
                } => format!(
                    "margin {margin} m no longer kept: robustness {robustness:.2}, clearance {clearance:.2} m"
                ),
                ReplanReason::TimeMarginLost { shift, robustness } => format!(
                    "time margin no longer kept: shifted {shift:+} steps, robustness {robustness:.2}"
                ),
            };
            let what = match &r.result {
                ReplanResult::Planned { branch } => format!("new plan, branch {branch}"),
                ReplanResult::Kept { reason } => {
                    format!("old plan kept ({})", stop_text(reason))
                }
                ReplanResult::Stopped { reason } => format!("STOP: {}", stop_text(reason)),
            };
            println!(
                "  replan at step {} ({why}): remaining {} -> {what} ({:.0} us)",
                r.step, r.remaining, r.micros
            );
        }
    }
    let verdict = match &run.outcome {
        SimulationOutcome::Met => "MET".to_string(),
        SimulationOutcome::Stopped { step, reason } => {
            format!("NOT MET: stopped at step {step}, {}", stop_text(reason))
        }
        SimulationOutcome::Violated => "NOT MET".to_string(),
    };
    println!(
        "executed: {} steps ({robot}), {}, {} steps in blocked cells -> {verdict}",
        run.executed.len(),
        match run.collision {
            None => "collision-free".to_string(),
            Some(s) => format!("COLLIDES at step {s}"),
        },
        run.blocked_steps.len()
    );
}

fn stop_text(reason: &StopReason) -> String {
    match reason {
        StopReason::Unsatisfiable => "the executed prefix already breaks the formula".into(),
        StopReason::NoPlan { error } => format!("no plan ({error})"),
    }
}
