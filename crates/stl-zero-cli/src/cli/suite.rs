//! `stl-zero suite`: generate the benchmark suite; `stl-zero bench`: run it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Args;
use rayon::prelude::*;
use stl_bench::harness::{BenchRow, dynamic_table, markdown_table, run_suite, template_table};
use stl_bench::suite::{SUITE_VERSION, Split, Suite, generate_split};
use stl_maze::MapPreset;
use stl_plan::{EventTiming, OnRobot, Pipeline, SelectorKind, SimulateOptions};

use super::dataset::dynamics_kind;
use super::progress::bar;
use crate::error::CliError;

/// Arguments of `stl-zero suite`.
#[derive(Args)]
pub struct SuiteArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Tasks per map size.
    #[arg(long, default_value_t = 1100)]
    tasks: usize,
    /// Seed.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// `standard` (windows from a demonstration at the nominal cruise), `tight` (at the speed
    /// bound), `dynamic` (the nominal cruise, with 1 to 3 cells closing on the
    /// demonstration's path while it drives; M and L only), `rooms` (rooms with doors, a map
    /// family the learned models never saw: 9x9, 13x13, 17x17), `large` (braided mazes of
    /// 21x21, 31x31, 41x41), `patterns` (recurrence and response tasks on the standard maps)
    /// or `patterns-large` (the same on the large maps).
    #[arg(long, default_value = "standard")]
    split: String,
}

fn suite_file(dir: &Path, preset: MapPreset) -> PathBuf {
    dir.join(format!(
        "suite-v{SUITE_VERSION}-{}{}.json",
        preset.scale(),
        preset.size()
    ))
}

pub fn run_suite_cmd(args: SuiteArgs) -> Result<(), CliError> {
    let split = Split::by_name(&args.split).ok_or_else(|| CliError::BadValue {
        flag: "split",
        value: args.split.clone(),
        problem: "is not a split: standard, tight, dynamic, rooms, large, patterns or \
                  patterns-large"
            .into(),
    })?;
    std::fs::create_dir_all(&args.out)?;
    let suites: Vec<Suite> = MapPreset::ALL
        .par_iter()
        .map(|p| generate_split(*p, split, args.tasks, args.seed))
        .collect();
    for s in &suites {
        let path = suite_file(&args.out, s.preset);
        std::fs::write(&path, serde_json::to_string(s)?)?;
        let mean_demo =
            s.tasks.iter().map(|t| t.demo_robustness).sum::<f64>() / s.tasks.len().max(1) as f64;
        println!(
            "{}: {} tasks, mean demonstration robustness {:.3} -> {}",
            s.scale,
            s.tasks.len(),
            mean_demo,
            path.display()
        );
    }
    let manifest = serde_json::json!({
        "version": SUITE_VERSION,
        "split": split.name(),
        "seed": args.seed,
        "tasks_per_size": args.tasks,
        "command": format!("stl-zero suite --out {} --tasks {} --seed {} --split {}", args.out.display(), args.tasks, args.seed, split.name()),
        "files": suites.iter().map(|s| suite_file(Path::new(""), s.preset).display().to_string()).collect::<Vec<_>>(),
    });
    std::fs::write(
        args.out.join("manifest.json"),
        serde_json::to_string_pretty(&manifest)?,
    )?;
    Ok(())
}

/// Arguments of `stl-zero bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Folder with the suite files.
    #[arg(long)]
    suite: PathBuf,
    /// heuristic, random or all.
    #[arg(long, default_value = "all")]
    selector: String,
    /// di, uni or all.
    #[arg(long, default_value = "all")]
    dynamics: String,
    /// Branches the planner may try per task.
    #[arg(long, default_value_t = 1)]
    budget: usize,
    /// The planner: `plain` (BFS times, geometric generator), `learned` (the default models:
    /// time predictor with BFS estimates as fallback, Transformer with the geometric generator
    /// as fallback), `learned-bfs` (BFS times, Transformer,
    /// geometric fallback), `transformer` (learned times, the Transformer alone: whole
    /// trajectories, then leg by leg, no geometric fallback) or `transformer-bfs` (BFS times,
    /// the Transformer alone).
    #[arg(long, default_value_t = Pipeline::Plain)]
    pipeline: Pipeline,
    #[command(flatten)]
    models: super::plan::ModelArgs,
    /// Run only the first N tasks of each suite file (the templates cycle, so any N keeps the mix).
    #[arg(long)]
    tasks: Option<usize>,
    /// Also write the rows (and every task's result) as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Tasks with map events (the dynamic split): `replan` (replan when the plan fails its
    /// check), `no-replan` (the baseline: follow the first plan) or `foresight` (the first
    /// plan made on the final map: the upper bound).
    #[arg(long, default_value = "replan")]
    mode: String,
    /// Dynamic tasks: an event that would block the robot's own cell at its step is
    /// `refuse`d (the run fails) or `wait`s until the robot has left the cell (the split's
    /// events are drawn 3 steps ahead of its demonstration, on its route: a robot behind it
    /// or on another route may stand there).
    #[arg(long, default_value = "refuse")]
    on_robot: String,
    /// Dynamic tasks: an event with a trigger cell comes when the robot reaches that cell, at
    /// its step at the latest (`progress`: the split's events keep to the robot's progress
    /// along its demonstration), or at its step whatever the robot does (`step`).
    #[arg(long, default_value = "progress")]
    event_timing: String,
}

/// What `--event-timing` names.
pub(crate) fn event_timing(value: &str) -> Result<EventTiming, CliError> {
    match value {
        "progress" => Ok(EventTiming::Progress),
        "step" => Ok(EventTiming::Step),
        other => Err(CliError::BadValue {
            flag: "event-timing",
            value: other.to_string(),
            problem: "is not progress or step".into(),
        }),
    }
}

/// What `--on-robot` names.
pub(crate) fn on_robot(value: &str) -> Result<OnRobot, CliError> {
    match value {
        "refuse" => Ok(OnRobot::Refuse),
        "wait" => Ok(OnRobot::Wait),
        other => Err(CliError::BadValue {
            flag: "on-robot",
            value: other.to_string(),
            problem: "is not refuse or wait".into(),
        }),
    }
}

/// The closed-loop settings called `mode`, events on the robot handled as `on_robot` says
/// and timed as `event_timing` says.
fn dynamic_mode(
    mode: &str,
    on_robot: OnRobot,
    event_timing: EventTiming,
) -> Result<SimulateOptions, CliError> {
    let base = SimulateOptions {
        on_robot,
        event_timing,
        ..SimulateOptions::default()
    };
    match mode {
        "replan" => Ok(base),
        "no-replan" => Ok(SimulateOptions {
            replan: false,
            ..base
        }),
        "foresight" => Ok(SimulateOptions {
            foresight: true,
            ..base
        }),
        other => Err(CliError::BadValue {
            flag: "mode",
            value: other.to_string(),
            problem: "is not a mode: replan, no-replan or foresight".into(),
        }),
    }
}

pub fn run_bench(args: BenchArgs) -> Result<(), CliError> {
    let dynamic = dynamic_mode(
        &args.mode,
        on_robot(&args.on_robot)?,
        event_timing(&args.event_timing)?,
    )?;
    let selectors = match args.selector.as_str() {
        "all" => SelectorKind::ALL.to_vec(),
        other => vec![other.parse::<SelectorKind>()?],
    };
    let models = match args.dynamics.as_str() {
        "all" => stl_dynamics::DynamicsKind::ALL.to_vec(),
        d => vec![dynamics_kind(d)?],
    };
    let mut suites = Vec::new();
    for p in MapPreset::ALL {
        let path = suite_file(&args.suite, p);
        if path.exists() {
            let s: Suite = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
            if s.version != SUITE_VERSION {
                return Err(CliError::SuiteVersion {
                    path,
                    found: s.version,
                    expected: SUITE_VERSION,
                });
            }
            suites.push(s);
        }
    }
    if suites.is_empty() {
        return Err(CliError::NoSuite(args.suite.clone()));
    }
    let per_suite = |s: &Suite| args.tasks.unwrap_or(s.tasks.len()).min(s.tasks.len()) as u64;
    let total: u64 = suites.iter().map(per_suite).sum::<u64>() * selectors.len() as u64;
    let pb = bar(total, "tasks");
    let done = AtomicU64::new(0);
    let tick = || {
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        if d.is_multiple_of(64) {
            pb.set_position(d);
        }
    };
    let planner = super::plan::planner_parts(args.pipeline, &args.models)?;
    let dynamic_suite = suites
        .iter()
        .any(|s| s.tasks.iter().any(|t| !t.events.is_empty()));
    let name = if dynamic_suite {
        format!("{} ({})", args.pipeline, args.mode)
    } else {
        args.pipeline.to_string()
    };
    let mut rows: Vec<BenchRow> = Vec::new();
    let mut all_results = Vec::new();
    for s in &suites {
        for &sel in &selectors {
            for (row, results) in run_suite(
                s,
                &planner,
                &name,
                sel,
                &models,
                args.budget,
                args.tasks,
                &dynamic,
                &tick,
            ) {
                rows.push(row);
                all_results.push(results);
            }
        }
    }
    pb.finish_and_clear();
    println!("{}", markdown_table(&rows));
    if dynamic_suite {
        println!("{}", dynamic_table(&rows));
    }
    println!("{}", template_table(&rows));
    if let Some(p) = args.json {
        std::fs::write(
            p,
            serde_json::to_string(&serde_json::json!({ "rows": rows, "results": all_results }))?,
        )?;
    }
    Ok(())
}
