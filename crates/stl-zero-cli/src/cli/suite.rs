//! `stl-zero suite`: generate the benchmark suite; `stl-zero bench`: run it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::Args;
use rayon::prelude::*;
use stl_bench::harness::{BenchRow, dynamic_table, markdown_table, run_suite, template_table};
use stl_bench::suite::{SUITE_VERSION, Split, Suite, generate_split};
use stl_maze::MapPreset;

use super::progress::bar;
use super::values::{
    DynamicsChoice, EventTimingArg, ModeArg, OnRobotArg, PipelineArg, SelectorChoice,
};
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
    /// Which demonstration calibrates the windows, on which maps.
    #[arg(long, default_value = "standard", value_parser = split_names())]
    split: Split,
}

/// `--split` takes the names of [`Split::ALL`] ([`Split::name`]).
fn split_names() -> impl clap::builder::TypedValueParser<Value = Split> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Split::ALL.map(Split::name))
        .map(|name| Split::by_name(&name).expect("a name of Split::ALL"))
}

fn suite_file(dir: &Path, preset: MapPreset) -> PathBuf {
    dir.join(format!(
        "suite-v{SUITE_VERSION}-{}{}.json",
        preset.scale(),
        preset.size()
    ))
}

pub fn run_suite_cmd(args: SuiteArgs) -> Result<(), CliError> {
    let split = args.split;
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
    /// Branch selection.
    #[arg(long, value_enum, default_value_t = SelectorChoice::All)]
    selector: SelectorChoice,
    /// Motion models to execute with.
    #[arg(long, value_enum, default_value_t = DynamicsChoice::All)]
    dynamics: DynamicsChoice,
    /// Branches the planner may try per task.
    #[arg(long, default_value_t = 1)]
    budget: usize,
    /// The planner.
    #[arg(long, value_enum, default_value_t = PipelineArg::Plain)]
    pipeline: PipelineArg,
    #[command(flatten)]
    models: super::plan::ModelArgs,
    /// Run only the first N tasks of each suite file (the templates cycle, so any N keeps the mix).
    #[arg(long)]
    tasks: Option<usize>,
    /// Also write the rows (and every task's result) as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Tasks with map events (the dynamic split): how they plan.
    #[arg(long, value_enum, default_value_t = ModeArg::Replan)]
    mode: ModeArg,
    /// Dynamic tasks: an event that would block the robot's own cell at its step (the
    /// split's events are drawn 3 steps ahead of its demonstration, on its route: a robot
    /// behind it or on another route may stand there).
    #[arg(long, value_enum, default_value_t = OnRobotArg::Refuse)]
    on_robot: OnRobotArg,
    /// Dynamic tasks: when an event with a trigger cell comes.
    #[arg(long, value_enum, default_value_t = EventTimingArg::Progress)]
    event_timing: EventTimingArg,
}

pub fn run_bench(args: BenchArgs) -> Result<(), CliError> {
    let dynamic = args
        .mode
        .options(args.on_robot.into(), args.event_timing.into());
    let selectors = args.selector.kinds();
    let models = args.dynamics.kinds();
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
        format!("{} ({})", args.pipeline, args.mode.name())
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
