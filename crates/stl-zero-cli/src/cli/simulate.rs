//! `stl-zero simulate`: plan, then execute on a map that changes, replanning at the events.

use std::path::PathBuf;

use clap::Args;
use stl_dynamics::Vehicle;
use stl_maze::MapEvents;
use stl_plan::{ReplanReason, ReplanResult, Simulation, SimulationOutcome, StopReason, simulate};

use stl_maze::MapFrame;

use super::plan::{ModelArgs, OutputArgs, TaskArgs, planner_parts};
use super::values::{EventTimingArg, ModeArg, OnRobotArg, PipelineArg};
use crate::error::{CliError, Exit};
use crate::files::read_json;
use crate::picture::render_simulation_svg;
use crate::trajectory_file::{TimedEvent, TimedReplan, TrajectoryFile, TrajectoryKind};

/// Arguments of `stl-zero simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Map events (`-`: standard input), JSON: `{"events": [{"step": 12, "kind": "block", "cells": [{"row": 1,
    /// "col": 3}]}, ...]}`; kinds `block`, `free`, `move_region` (`region`, `to`),
    /// `add_region` (`region`, `rect`), `remove_region` (`region`).
    #[arg(long)]
    events: PathBuf,
    /// The planner (as for `plan`).
    #[arg(long, value_enum, default_value_t = PipelineArg::Plain, help_heading = "Pipeline")]
    pipeline: PipelineArg,
    #[command(flatten)]
    models: ModelArgs,
    /// How the run plans when the map changes.
    #[arg(long, value_enum, default_value_t = ModeArg::Replan)]
    mode: ModeArg,
    /// An event that would block the robot's own cell at its step (`wait`: until the robot
    /// has left the cell and its step into the event's step no longer crosses it).
    #[arg(long, value_enum, default_value_t = OnRobotArg::Refuse)]
    on_robot: OnRobotArg,
    /// When an event with a trigger cell comes.
    #[arg(long, value_enum, default_value_t = EventTimingArg::Progress)]
    event_timing: EventTimingArg,
    #[command(flatten)]
    output: OutputArgs,
}

pub fn run(args: SimulateArgs) -> Result<Exit, CliError> {
    let task = args.task.load()?;
    let maze = &task.map.maze;
    let frame = task.map.frame;
    let events: MapEvents = read_json(&args.events)?;
    let kind: stl_dynamics::DynamicsKind = args.task.dynamics.into();
    let vehicle = Vehicle::new(kind);
    let planner = planner_parts(args.pipeline, &args.models)?.build();
    let options = args
        .mode
        .options(args.on_robot.into(), args.event_timing.into());
    let run = simulate(
        &planner,
        maze,
        task.start,
        &task.formula,
        &events,
        &vehicle,
        &options,
    )?;
    let output = &args.output;
    let shown = in_map_frame(&run, &frame);
    if output.json {
        println!("{}", serde_json::to_string_pretty(&shown)?);
    } else if !output.quiet {
        print_text(&task.given, kind.short(), &shown);
    }
    let given = task.given.to_string();
    let dt = vehicle.dt();
    let nominal =
        || TrajectoryFile::new(TrajectoryKind::Nominal, given.clone(), &shown.reference, dt);
    let executed = || -> Result<TrajectoryFile, CliError> {
        let mut file =
            TrajectoryFile::new(TrajectoryKind::Executed, given.clone(), &shown.executed, dt)?;
        file.events = shown
            .events
            .iter()
            .map(|e| TimedEvent {
                step: e.step,
                t: e.step as f64 * dt,
                change: e.change.to_string(),
            })
            .collect();
        file.replans = shown
            .replans
            .iter()
            .map(|r| TimedReplan {
                step: r.step,
                t: r.step as f64 * dt,
                event: r.event,
                result: replan_text(&r.result),
            })
            .collect();
        Ok(file)
    };
    output.write_trajectory(output.nominal_out.as_ref(), nominal)?;
    output.write_trajectory(output.executed_out.as_ref(), executed)?;
    output.write_pictures(|| render_simulation_svg(maze, &frame, &run, &task.given.to_string()))?;
    Ok(match run.outcome {
        SimulationOutcome::Met => Exit::Met,
        _ => Exit::NotMet,
    })
}

/// The run in map coordinates: positions, the formulas still asked and the branches planned
/// for them, and the lengths in replan reasons. (Stop reasons keep the planner's text.)
fn in_map_frame(run: &Simulation, frame: &MapFrame) -> Simulation {
    let mut shown = run.clone();
    shown.executed = frame.trajectory_to_world(&run.executed);
    shown.reference = frame.trajectory_to_world(&run.reference);
    for r in &mut shown.replans {
        r.remaining = frame.globalise(&r.remaining);
        if let ReplanResult::Planned { branch } = &mut r.result
            && let Ok(f) = stl_core::parse(branch)
        {
            *branch = frame.globalise(&f).to_string();
        }
        if let ReplanReason::ThinMargin {
            robustness,
            clearance,
            margin,
        } = &mut r.reason
        {
            *robustness = frame.to_world_distance(*robustness);
            *clearance = frame.to_world_distance(*clearance);
            *margin = frame.to_world_distance(*margin);
        }
        if let ReplanReason::TimeMarginLost { robustness, .. } = &mut r.reason {
            *robustness = frame.to_world_distance(*robustness);
        }
    }
    shown
}

/// What came of a replan, in words.
fn replan_text(result: &ReplanResult) -> String {
    match result {
        ReplanResult::Planned { branch } => format!("new plan, branch {branch}"),
        ReplanResult::Kept { reason } => format!("old plan kept ({})", stop_text(reason)),
        ReplanResult::Stopped { reason } => format!("STOP: {}", stop_text(reason)),
    }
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
                ReplanReason::TooClose {
                    robot,
                    step,
                    distance,
                } => format!("robot {robot} within {distance:.2} m at step {step}"),
                ReplanReason::TeamReplan { robot } => {
                    format!("robot {robot} found no plan: the team planned again")
                }
            };
            let what = replan_text(&r.result);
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
