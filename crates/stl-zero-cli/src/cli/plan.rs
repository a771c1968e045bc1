//! `stl-zero plan`: plan on a map, execute, print and draw.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;
use stl_dynamics::Vehicle;
use stl_plan::{Execution, Pipeline, Plan, PlannerBuilder};

use super::settings::Settings;
use super::values::{DynamicsArg, PipelineArg};
use crate::error::{CliError, Exit, parse_formula_with};
use stl_maze::MapFrame;

use crate::map_file::{LoadedMap, MapArgs};
use crate::picture::{render_svg, write_picture};
use crate::trajectory_file::{TrajectoryFile, TrajectoryKind};

/// The planning problem that `plan` and `simulate` take: the map, the start, the formula and
/// the robot.
#[derive(Args)]
#[command(next_help_heading = "Task")]
pub struct TaskArgs {
    /// Start position `X,Y` in map coordinates (metres).
    #[arg(long, allow_hyphen_values = true)]
    pub start: String,
    /// The STL formula; linear predicates on `x` and `y` are in map coordinates.
    #[arg(long, allow_hyphen_values = true)]
    pub formula: String,
    /// The unit of the formula's interval bounds: planner steps, or seconds at the robot's
    /// step (each bound a whole number of steps, e.g. `F[0:30]` at 0.5 s is `F[0,60]`).
    #[arg(long, value_enum, default_value_t = BoundsUnit::Steps)]
    pub bounds: BoundsUnit,
    /// Motion model that executes the plan.
    #[arg(long, value_enum, default_value_t = DynamicsArg::Di)]
    pub dynamics: DynamicsArg,
    #[command(flatten)]
    pub map: MapArgs,
}

/// The unit of a formula's interval bounds on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BoundsUnit {
    /// Whole planner steps.
    Steps,
    /// Seconds, at the robot's step.
    Seconds,
}

/// A planning problem read from its arguments: the map in its frame, the start and the formula
/// in the grid's frame, and the formula as given.
pub struct Task {
    /// The map and where it lies.
    pub map: LoadedMap,
    /// The start, in the grid's frame.
    pub start: [f64; 2],
    /// The formula as the planner reads it (the grid's frame).
    pub formula: stl_core::Formula,
    /// The formula as given (map coordinates).
    pub given: stl_core::Formula,
}

impl TaskArgs {
    /// The map, the start and the formula these arguments name; a start off the map or in an
    /// obstacle is an error in map coordinates.
    pub fn load(&self) -> Result<Task, CliError> {
        let map = self.map.load()?;
        let world = parse_point(&self.start)?;
        let start = map.frame.to_local(world);
        let bad = |problem: &str| CliError::BadValue {
            flag: "start",
            value: self.start.clone(),
            problem: problem.to_string(),
        };
        match map.maze.cell_of(start) {
            None => {
                let lo = map.frame.to_world([0.0, 0.0]);
                let hi = map.frame.to_world(map.maze.extent());
                return Err(bad(&format!(
                    "lies off the map, which spans x {} .. {}, y {} .. {} (metres)",
                    lo[0], hi[0], lo[1], hi[1]
                )));
            }
            Some(c) if map.maze.is_obstacle(c) => {
                return Err(bad(&format!("lies in obstacle cell {c}")));
            }
            Some(_) => {}
        }
        let options = match self.bounds {
            BoundsUnit::Steps => stl_core::ParseOptions::default(),
            BoundsUnit::Seconds => {
                let robot = stl_dynamics::Vehicle::new(self.dynamics.into());
                stl_core::ParseOptions::seconds(robot.dt())
            }
        };
        let given = parse_formula_with(&self.formula, &options)?;
        let formula = map.frame.localise(&given);
        Ok(Task {
            map,
            start,
            formula,
            given,
        })
    }
}

/// What `plan` and `simulate` write besides the text: pictures, timed trajectories, or JSON
/// instead of text.
#[derive(Args)]
#[command(next_help_heading = "Output")]
pub struct OutputArgs {
    /// Write a picture: PNG for a `.png` file, else SVG.
    #[arg(long)]
    pub picture: Option<PathBuf>,
    /// Write the nominal trajectory with time stamps (`t,x,y,vx,vy,heading`, map metres):
    /// CSV for a `.csv` file, else JSON, which `stl-zero replay --plan` reads back.
    #[arg(long)]
    pub nominal_out: Option<PathBuf>,
    /// Write the executed trajectory likewise (for `simulate`, JSON adds the map events and
    /// replans on the same clock).
    #[arg(long)]
    pub executed_out: Option<PathBuf>,
    /// Print the whole result as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Print nothing but errors: the exit status tells the verdict.
    #[arg(long, short)]
    pub quiet: bool,
}

impl OutputArgs {
    /// Writes `svg` (made on demand) to the picture asked for, as PNG for a `.png` file.
    pub fn write_pictures(&self, svg: impl FnOnce() -> String) -> Result<(), CliError> {
        let Some(p) = &self.picture else {
            return Ok(());
        };
        write_picture(p, &svg())?;
        self.wrote(p);
        Ok(())
    }

    /// Writes a timed trajectory file to `path`, if one was asked for.
    pub fn write_trajectory(
        &self,
        path: Option<&PathBuf>,
        file: impl FnOnce() -> Result<TrajectoryFile, CliError>,
    ) -> Result<(), CliError> {
        if let Some(p) = path {
            file()?.write(p)?;
            self.wrote(p);
        }
        Ok(())
    }

    fn wrote(&self, path: &std::path::Path) {
        if !self.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
}

/// Arguments of `stl-zero plan`.
#[derive(Args)]
pub struct PlanArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// The planner.
    #[arg(long, value_enum, default_value_t = PipelineArg::default(), help_heading = "Pipeline")]
    pipeline: PipelineArg,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// The records and settings that `plan`, `simulate` and `bench` take beside `--pipeline`.
#[derive(Args, Default)]
#[command(next_help_heading = "Pipeline")]
pub struct ModelArgs {
    /// Learned time predictor record (STEM of STEM.bpk/.json) replacing the pipeline's
    /// travel-time estimates.
    #[arg(long)]
    time_model: Option<PathBuf>,
    /// Generator record (STEM) replacing the pipeline's Transformer.
    #[arg(long)]
    generator_model: Option<PathBuf>,
    /// Seconds the Transformer may take per plan, all branches together; then the geometric
    /// fallback plans (the Transformer alone: no plan). Default: no limit (the same plan on
    /// any machine).
    #[arg(long, value_parser = super::values::seconds_duration)]
    time_budget: Option<std::time::Duration>,
    /// Settings file (JSON) laid over the pipeline's: the planner's (branch budget, margins,
    /// speed bound, ...), the Transformer's (candidates, rollout, post-processing), the
    /// selector. `stl-zero config --pipeline P` prints them all.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

impl ModelArgs {
    /// The settings `pipeline` runs with under these arguments: its own (planner settings
    /// from `builder`), with the `--config` file laid over them.
    fn settings(&self, pipeline: Pipeline, builder: &PlannerBuilder) -> Result<Settings, CliError> {
        let own = Settings::of_pipeline(pipeline, builder.planner_config());
        match &self.config {
            Some(path) => own.with_file(pipeline, path),
            None => Ok(own),
        }
    }

    /// `settings` and `--time-budget` applied to `builder`.
    fn apply(&self, builder: PlannerBuilder, settings: &Settings) -> PlannerBuilder {
        let mut config = settings.planner.clone();
        if self.time_budget.is_some() {
            config.time_budget = self.time_budget;
        }
        builder
            .config(config)
            .selector_kind(settings.selector, settings.selector_seed)
    }
}

/// What `--json` prints: the plan, with the execution beside it, in map coordinates.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    plan: &'a Plan,
    dynamics: &'a str,
    /// Seconds per step.
    dt: f64,
    /// Map coordinates of the grid's corner.
    origin: [f64; 2],
    executed: &'a [[f64; 2]],
    executed_robustness: f64,
    collision_free: bool,
    success: bool,
}

/// The planner parts of `pipeline`, with the records of `models` replacing the default
/// learned ones (`--time-model` the travel times of every pipeline, the plain one too;
/// `--generator-model` the Transformer of the pipelines that have one) and its settings
/// file laid over the pipeline's.
#[cfg(feature = "learned")]
pub(crate) fn planner_parts(
    pipeline: impl Into<Pipeline>,
    models: &ModelArgs,
) -> Result<PlannerBuilder, CliError> {
    use std::sync::Arc;
    use stl_plan::{LearnedGenerator, LearnedModels, LearnedTravelTime, RolloutConfig};
    let pipeline = pipeline.into();
    let mut builder = if pipeline.needs_learned() {
        let mut learned = LearnedModels::embedded()?;
        if let Some(stem) = &models.generator_model {
            learned.generator = Arc::new(LearnedGenerator::load(stem, "flex")?);
        }
        let builder = PlannerBuilder::pipeline_with(pipeline, &learned);
        let settings = models.settings(pipeline, &builder)?;
        let own = pipeline.settings();
        let mut builder = models.apply(builder, &settings);
        if settings.generator != own.generator
            && let Some(config) = settings.generator.clone()
        {
            builder = builder.generator(learned.generator.with_config(config));
        }
        if own.legwise_fallback.is_some() {
            // A leg-wise Transformer needs no leg-wise second try.
            let legwise = matches!(
                settings.generator.as_ref().map(|g| &g.rollout),
                Some(RolloutConfig::Legwise(_))
            );
            builder = match settings.legwise_fallback {
                _ if legwise => builder.no_fallback(),
                Some(0) | None => builder.no_fallback(),
                Some(n) if Some(n) == own.legwise_fallback => builder,
                Some(n) => builder.fallback(learned.generator.as_legwise(n)),
            };
        }
        builder
    } else {
        let builder = PlannerBuilder::pipeline(pipeline)?;
        let settings = models.settings(pipeline, &builder)?;
        models.apply(builder, &settings)
    };
    if let Some(stem) = &models.time_model {
        builder = builder.travel(LearnedTravelTime::load(stem, "flex")?);
    }
    Ok(builder)
}

/// The planner parts of `pipeline` (the plain one only: this build has no learned models).
#[cfg(not(feature = "learned"))]
pub(crate) fn planner_parts(
    pipeline: impl Into<Pipeline>,
    models: &ModelArgs,
) -> Result<PlannerBuilder, CliError> {
    let pipeline = pipeline.into();
    if models.time_model.is_some() {
        return Err(CliError::NoLearnedModels("time-model"));
    }
    if models.generator_model.is_some() {
        return Err(CliError::NoLearnedModels("generator-model"));
    }
    let builder = PlannerBuilder::pipeline(pipeline)?;
    let settings = models.settings(pipeline, &builder)?;
    Ok(models.apply(builder, &settings))
}

/// `X,Y` to a point.
pub(crate) fn parse_point(text: &str) -> Result<[f64; 2], CliError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad = || CliError::BadValue {
        flag: "start",
        value: text.to_string(),
        problem: "is not a position X,Y".into(),
    };
    if parts.len() != 2 {
        return Err(bad());
    }
    let x: f64 = parts[0].parse().map_err(|_| bad())?;
    let y: f64 = parts[1].parse().map_err(|_| bad())?;
    if !(x.is_finite() && y.is_finite()) {
        return Err(bad());
    }
    Ok([x, y])
}

pub fn run(args: PlanArgs) -> Result<Exit, CliError> {
    let task = args.task.load()?;
    let maze = &task.map.maze;
    let frame = task.map.frame;
    let kind: stl_dynamics::DynamicsKind = args.task.dynamics.into();
    let vehicle = Vehicle::new(kind);
    let planner = planner_parts(args.pipeline, &args.models)?.build();
    let plan = planner.plan(maze, task.start, &task.formula)?;
    let exec: Execution = planner.execute(&plan, maze, &vehicle)?;
    let output = &args.output;
    let (shown, shown_exec) = in_map_frame(&plan, &exec, &frame, &task.given);
    if output.json {
        let report = Report {
            plan: &shown,
            dynamics: kind.short(),
            dt: vehicle.dt(),
            origin: frame.origin(),
            executed: &shown_exec.executed,
            executed_robustness: shown_exec.executed_robustness,
            collision_free: exec.collision_free(),
            success: exec.success,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else if !output.quiet {
        print_text(&shown, &shown_exec);
    }
    let given = task.given.to_string();
    let timed =
        |kind, points: &[[f64; 2]]| TrajectoryFile::new(kind, given.clone(), points, vehicle.dt());
    output.write_trajectory(output.nominal_out.as_ref(), || {
        timed(TrajectoryKind::Nominal, &shown.nominal)
    })?;
    output.write_trajectory(output.executed_out.as_ref(), || {
        timed(TrajectoryKind::Executed, &shown_exec.executed)
    })?;
    output.write_pictures(|| {
        let title = shown.branch.to_string();
        let (nominal, executed) = (shown.nominal_robustness, shown_exec.executed_robustness);
        render_svg(
            maze,
            &frame,
            Some(&plan),
            Some(&exec),
            &title,
            (nominal, executed),
        )
    })?;
    Ok(if exec.success {
        Exit::Met
    } else {
        Exit::NotMet
    })
}

/// The plan and its execution in map coordinates: formulas, positions and robustness.
fn in_map_frame(
    plan: &Plan,
    exec: &Execution,
    frame: &MapFrame,
    given: &stl_core::Formula,
) -> (Plan, Execution) {
    let mut shown = plan.clone();
    shown.formula = given.clone();
    shown.branch = frame.globalise(&plan.branch);
    for r in shown
        .ranking
        .order
        .iter_mut()
        .chain(shown.ranking.ruled_out.iter_mut().map(|(r, _)| r))
    {
        r.branch.formula = frame.globalise(&r.branch.formula);
    }
    for a in &mut shown.attempts {
        a.branch = frame.globalise(&a.branch);
    }
    shown.nominal = frame.trajectory_to_world(&plan.nominal);
    shown.nominal_robustness = frame.to_world_distance(plan.nominal_robustness);
    let mut shown_exec = exec.clone();
    shown_exec.executed = frame.trajectory_to_world(&exec.executed);
    shown_exec.executed_robustness = frame.to_world_distance(exec.executed_robustness);
    (shown, shown_exec)
}

fn print_text(plan: &Plan, exec: &Execution) {
    println!("formula:  {}", plan.formula);
    println!(
        "branch:   {}{}",
        plan.branch,
        if plan.branch_exact {
            ""
        } else {
            "  (strengthened)"
        }
    );
    let s = &plan.score;
    println!(
        "score:    S = {:.3} = 0.2 * C_op {:.1} + 0.2 * C_map {:.1} - 0.1 * C_slack {:.3}",
        s.score, s.c_op, s.c_map, s.c_slack
    );
    println!("ranking:");
    for line in plan.ranking.explain().lines() {
        println!("  {line}");
    }
    println!("schedule:");
    for t in &plan.schedule.visits {
        println!(
            "  {:<4} anchor t = {:>4}, arrive by {:>4}, leave at {:>4}",
            t.region, t.anchor, t.arrive_by, t.depart
        );
    }
    for a in &plan.schedule.avoid {
        println!("  avoid {} during {}", a.region, a.window);
    }
    if plan.attempts.len() > 1 {
        println!("attempts:");
        for a in &plan.attempts {
            println!("  {} -> {}", a.branch, a.outcome);
        }
    } else {
        // One attempt, but a fallback made the plan: say what kept it from the first generator.
        for r in plan.passed_over() {
            println!("passed over: {r}");
        }
    }
    println!(
        "nominal:  {} steps from the {} generator, robustness {:.3}, collision-free",
        plan.nominal.len(),
        plan.parts.generator,
        plan.nominal_robustness
    );
    println!(
        "executed: {} ({}), robustness {:.3}, {}",
        exec.robot,
        if exec.collision_free() {
            "collision-free"
        } else {
            "COLLIDES"
        },
        exec.executed_robustness,
        if exec.success { "SUCCESS" } else { "FAILURE" }
    );
    let t = &plan.timings;
    println!(
        "timings:  total {:.0} us (parse {:.0}, dnf {:.0}, selection {:.0}, schedule {:.0}, generate {:.0}, check {:.0})",
        t.total_us, t.parse_us, t.dnf_us, t.selection_us, t.schedule_us, t.generate_us, t.check_us
    );
}
