//! `stl-zero plan`: plan on a map, execute, print and draw.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;
use stl_dynamics::Vehicle;
use stl_plan::{Chaining, Execution, FallbackTimes, Pipeline, Plan, PlannerBuilder, SelectorKind};

use super::values::DynamicsArg;
use crate::error::{CliError, Exit, parse_formula_with};
use stl_maze::MapFrame;

use crate::files::write_file;
use crate::map_file::{LoadedMap, MapArgs};
use crate::picture::{render_svg, svg_to_png};
use crate::trajectory_file::{TrajectoryFile, TrajectoryKind};

/// The planning problem that `plan` and `simulate` take: the map, the start, the formula, the
/// robot and the branch selection.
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
    /// Branch selection: heuristic or random.
    #[arg(long, default_value_t = SelectorKind::Heuristic)]
    pub selector: SelectorKind,
    /// Seed of the random selector.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Branches tried before giving up (at each plan).
    #[arg(long, default_value_t = 3)]
    pub budget: usize,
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
    /// Write an SVG picture.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Write a PNG picture.
    #[arg(long)]
    pub png: Option<PathBuf>,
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
    /// Writes `svg` (made on demand) to the SVG and PNG files asked for.
    pub fn write_pictures(&self, svg: impl FnOnce() -> String) -> Result<(), CliError> {
        if self.svg.is_none() && self.png.is_none() {
            return Ok(());
        }
        let svg = svg();
        if let Some(p) = &self.svg {
            write_file(p, &svg)?;
            self.wrote(p);
        }
        if let Some(p) = &self.png {
            write_file(p, svg_to_png(&svg)?)?;
            self.wrote(p);
        }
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
    /// The planner: `learned` (the paper's pipeline with the default models: time predictor
    /// with BFS estimates as its fallback, Transformer with the geometric generator as its),
    /// `plain` (BFS times, geometric generator), `learned-bfs` (BFS times, Transformer,
    /// geometric fallback), `transformer` (learned times, the Transformer alone: whole
    /// trajectories, then leg by leg) or `transformer-bfs` (BFS times, the Transformer alone).
    #[arg(long, default_value_t = Pipeline::default(), help_heading = "Pipeline and model settings")]
    pipeline: Pipeline,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// The records and planner options that `plan` and `bench` take beside `--pipeline`.
#[derive(Args)]
#[command(next_help_heading = "Pipeline and model settings")]
pub struct ModelArgs {
    /// Learned time predictor record (STEM of STEM.bpk/.json) replacing the pipeline's
    /// travel-time estimates.
    #[arg(long)]
    time_model: Option<PathBuf>,
    /// Generator record (STEM) replacing the pipeline's Transformer.
    #[arg(long)]
    generator_model: Option<PathBuf>,
    /// Margin (m) the Transformer's trajectory must keep when the fallback stands behind it
    /// (robustness above it, that far from obstacles); default 1.5.
    #[arg(long)]
    margin: Option<f64>,
    /// Time margin (steps) the Transformer's trajectory must keep when the fallback stands
    /// behind it: shifted that many steps later and earlier it must still meet the formula;
    /// 0: off; default 1.
    #[arg(long)]
    time_margin: Option<usize>,
    /// Try first the branches whose sub-tasks can be scheduled with the travel estimates
    /// (schedulable-first ranking); off: the selector's order alone.
    #[arg(long)]
    schedulable_first: bool,
    /// The fastest cruise (metres per step) schedules may assume and generators may use to
    /// keep them; the default is the offline data's top cruise. With the nominal cruise (2),
    /// plain BFS legs are never hurried past it (a visit may still be scheduled from the
    /// region's edge rather than its target).
    #[arg(long, default_value_t = stl_plan::DEFAULT_SPEED_BOUND)]
    speed_bound: f64,
    /// Seconds the Transformer may take per plan, all branches together; then the geometric
    /// fallback plans (the Transformer alone: no plan). Default: no limit (the same plan on
    /// any machine).
    #[arg(long, value_parser = super::values::seconds_duration)]
    time_budget: Option<std::time::Duration>,
    /// Trajectories the Transformer samples per request (per leg with `--legwise`); default the
    /// pipeline's (32 for the Transformer alone, 4 where the geometric fallback stands behind it).
    #[arg(long)]
    candidates: Option<usize>,
    /// How many times the previous draw's candidates each resampling round of the Transformer
    /// draws (1: the same number every round); default the pipeline's (2 where the geometric
    /// fallback stands behind it: draws of 4, 8 and 16; 1 for the Transformer alone).
    #[arg(long)]
    resample_growth: Option<usize>,
    /// Generate with the Transformer one leg at a time, keeping each leg's best verified
    /// candidate (leg-wise best-of-N).
    #[arg(long)]
    legwise: bool,
    /// When the Transformer generates a whole trajectory one leg at a time, each leg from a
    /// fresh context primed with the path's last tokens (chained generation): `never`, `long`
    /// (a task with more than three legs or a leg split at `--waypoints`) or `always`; default
    /// the pipeline's (`long`).
    #[arg(long)]
    chaining: Option<Chaining>,
    /// Do not shield the Transformer's steps (by default a step that would cross a wall slides
    /// along it or holds, and the model continues from there).
    #[arg(long)]
    no_shield: bool,
    /// Standard deviation (cells per step) of the Transformer's sampled candidates' offsets;
    /// default 0.05 for whole trajectories, 0.08 with `--legwise`.
    #[arg(long)]
    noise: Option<f64>,
    /// Keep the Transformer's own timing instead of re-timing its paths to the schedule.
    #[arg(long)]
    no_retime: bool,
    /// Ask the Transformer for each visit at the schedule's arrival rather than as soon as a
    /// brisk pace gets there (1.25 times the nominal cruise's BFS time), re-timed to drive the
    /// path at the nominal cruise, with a stay until the schedule's time.
    #[arg(long)]
    no_eager: bool,
    /// Keep the loops of the Transformer's paths instead of cutting them out before they are
    /// re-timed.
    #[arg(long)]
    no_cut_loops: bool,
    /// How far (m) the Transformer's points are moved clear of the walls where the map allows
    /// (its shield lets it slide along them); 0: off; default 2.
    #[arg(long)]
    clearance: Option<f64>,
    /// How far past the last scheduled step the Transformer's whole-trajectory rollout may go
    /// on while a visit is not yet reached, as a fraction of the steps (the re-timing then
    /// hurries the late leg to its schedule); default 0.5; 0: cut at the last scheduled step.
    #[arg(long)]
    overrun: Option<f64>,
    /// How far the pieces of a chained rollout may go on past their scheduled ends, all
    /// together, while a piece's legs are not entered, as a fraction of the task's steps (the
    /// rest is shifted by what is late, and the re-timing hurries it back); default the
    /// pipeline's (0.5 where the geometric fallback stands behind the Transformer, 0 for the
    /// Transformer alone); 0: each piece ends at its scheduled end.
    #[arg(long)]
    chained_overrun: Option<f64>,
    /// In a chained rollout, let every candidate go on from its own piece (by default the
    /// candidates that missed a piece, a leg not entered, a collision, an avoid window or
    /// corridor broken, go on from copies of those that met it).
    #[arg(long)]
    no_select_pieces: bool,
    /// Longest leg (scheduled steps) the Transformer is asked for: longer legs are split at
    /// waypoints on their shortest path; 0: legs are left whole; default the pipeline's (30).
    #[arg(long)]
    waypoints: Option<usize>,
    /// Which travel estimates schedule the geometric fallback of the default pipeline: `own`
    /// (its BFS times first, as the plain planner schedules it) or `shared` (the Transformer's
    /// schedule, learned times first).
    #[arg(long, default_value_t = FallbackTimes::default())]
    fallback_times: FallbackTimes,
    /// Extra rounds of sampling the Transformer gets for a branch when none of its candidates
    /// passes the nominal check (and no leg ran late); default the pipeline's (4 for the
    /// Transformer alone, 2 where the geometric fallback stands behind it).
    #[arg(long)]
    resample_rounds: Option<usize>,
    /// The Transformer-alone pipelines: candidates per leg when the Transformer is asked again
    /// leg by leg after every whole-trajectory draw failed; 0: no second try. Default the
    /// pipeline's (16). With `--legwise` the first try is leg-wise already and nothing stands
    /// behind it.
    #[arg(long)]
    legwise_fallback: Option<usize>,
}

impl Default for ModelArgs {
    /// What the command line gives when no flag is set.
    fn default() -> Self {
        ModelArgs {
            time_model: None,
            generator_model: None,
            margin: None,
            time_margin: None,
            schedulable_first: false,
            speed_bound: stl_plan::DEFAULT_SPEED_BOUND,
            time_budget: None,
            candidates: None,
            resample_growth: None,
            legwise: false,
            chaining: None,
            no_shield: false,
            noise: None,
            no_retime: false,
            no_eager: false,
            no_cut_loops: false,
            clearance: None,
            overrun: None,
            chained_overrun: None,
            no_select_pieces: false,
            waypoints: None,
            fallback_times: FallbackTimes::default(),
            resample_rounds: None,
            legwise_fallback: None,
        }
    }
}

impl ModelArgs {
    /// Whether a flag changes the Transformer's generation settings (the learned pipelines'
    /// only).
    fn tunes_generator(&self) -> bool {
        self.candidates.is_some()
            || self.resample_growth.is_some()
            || self.legwise
            || self.chaining.is_some()
            || self.no_shield
            || self.no_retime
            || self.no_eager
            || self.no_cut_loops
            || self.clearance.is_some()
            || self.noise.is_some()
            || self.overrun.is_some()
            || self.chained_overrun.is_some()
            || self.no_select_pieces
            || self.waypoints.is_some()
    }

    /// `--legwise-fallback` on a pipeline that has no leg-wise second try is an error.
    fn check_legwise_fallback(&self, pipeline: Pipeline) -> Result<(), CliError> {
        match self.legwise_fallback {
            Some(n) if pipeline.legwise_fallback().is_none() => Err(CliError::BadValue {
                flag: "legwise-fallback",
                value: n.to_string(),
                problem: format!(
                    "applies to the transformer and transformer-bfs pipelines only, not {pipeline}"
                ),
            }),
            _ => Ok(()),
        }
    }

    /// The options every pipeline shares, applied to `builder`.
    fn apply(&self, mut builder: PlannerBuilder) -> Result<PlannerBuilder, CliError> {
        if !(self.speed_bound.is_finite() && self.speed_bound > 0.0) {
            return Err(CliError::BadValue {
                flag: "speed-bound",
                value: self.speed_bound.to_string(),
                problem: "is not a positive speed in metres per step".into(),
            });
        }
        if let Some(m) = self.margin {
            builder = builder.primary_margin(m);
        }
        if let Some(steps) = self.time_margin {
            builder = builder.primary_time_margin(steps);
        }
        if let Some(rounds) = self.resample_rounds {
            builder = builder.resample_rounds(rounds);
        }
        Ok(builder
            .schedulable_first(self.schedulable_first)
            .speed_bound(self.speed_bound)
            .time_budget(self.time_budget)
            .fallback_times(self.fallback_times))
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
/// learned ones: `--time-model` replaces the travel times of every pipeline (the plain one
/// too), `--generator-model` the Transformer of the pipelines that have one.
#[cfg(feature = "learned")]
pub(crate) fn planner_parts(
    pipeline: Pipeline,
    models: &ModelArgs,
) -> Result<PlannerBuilder, CliError> {
    use std::sync::Arc;
    use stl_plan::{LearnedGenerator, LearnedModels, LearnedTravelTime};
    models.check_legwise_fallback(pipeline)?;
    let mut builder = if pipeline.needs_learned() {
        let mut learned = LearnedModels::embedded()?;
        if let Some(stem) = &models.generator_model {
            learned.generator = Arc::new(LearnedGenerator::load(stem, "flex")?);
        }
        let mut builder = PlannerBuilder::pipeline_with(pipeline, &learned);
        if pipeline.legwise_fallback().is_some() {
            builder = match (models.legwise, models.legwise_fallback) {
                (true, _) | (false, Some(0)) => builder.no_fallback(),
                (false, Some(n)) => builder.fallback(learned.generator.as_legwise(n)),
                (false, None) => builder,
            };
        }
        if models.tunes_generator() && pipeline.learned_generator() {
            // The pipeline's settings, then what the flags change.
            let mut g = learned.generator.for_pipeline(pipeline);
            if let Some(n) = at_least_one("candidates", models.candidates, "")? {
                g.candidates = n;
            }
            let same = " (1: every round draws the same number)";
            if let Some(k) = at_least_one("resample-growth", models.resample_growth, same)? {
                g.resample_growth = k;
            }
            if let Some(noise) = models.noise {
                non_negative("noise", noise, "a standard deviation (a number >= 0)")?;
                if models.legwise {
                    g.leg_noise = noise;
                } else {
                    g.noise = noise;
                }
            }
            if let Some(clearance) = models.clearance {
                non_negative("clearance", clearance, "a distance (metres, >= 0)")?;
                g.clearance = clearance;
            }
            if let Some(overrun) = models.overrun {
                let not_whole = models.legwise || models.chaining == Some(Chaining::Always);
                check_overrun(
                    "overrun",
                    overrun,
                    not_whole.then_some(
                        "whole-trajectory rollouts, not with --legwise or --chaining always",
                    ),
                )?;
                g.overrun = overrun;
            }
            if let Some(overrun) = models.chained_overrun {
                let not_chained = models.legwise || models.chaining == Some(Chaining::Never);
                check_overrun(
                    "chained-overrun",
                    overrun,
                    not_chained
                        .then_some("chained rollouts, not with --legwise or --chaining never"),
                )?;
                g.chained_overrun = overrun;
            }
            if let Some(chaining) = models.chaining {
                g.chaining = chaining;
            }
            if models.no_select_pieces {
                g.select_pieces = false;
            }
            if let Some(waypoints) = models.waypoints {
                g.waypoints = waypoints;
            }
            g.legwise = models.legwise;
            g.shield = !models.no_shield;
            g.retime = !models.no_retime;
            g.eager = !models.no_eager;
            g.cut_loops = !models.no_cut_loops;
            builder.generator(g)
        } else {
            builder
        }
    } else {
        PlannerBuilder::pipeline(pipeline)?
    };
    if let Some(stem) = &models.time_model {
        builder = builder.travel(LearnedTravelTime::load(stem, "flex")?);
    }
    models.apply(builder)
}

/// The planner parts of `pipeline` (the plain one only: this build has no learned models).
#[cfg(not(feature = "learned"))]
pub(crate) fn planner_parts(
    pipeline: Pipeline,
    models: &ModelArgs,
) -> Result<PlannerBuilder, CliError> {
    models.check_legwise_fallback(pipeline)?;
    if models.time_model.is_some() {
        return Err(CliError::NoLearnedModels("time-model"));
    }
    if models.generator_model.is_some() {
        return Err(CliError::NoLearnedModels("generator-model"));
    }
    if models.tunes_generator() {
        return Err(CliError::NoLearnedModels(
            "candidates/resample-growth/legwise/chaining/no-shield/noise/no-retime/no-eager/no-cut-loops/clearance/overrun/chained-overrun/no-select-pieces/waypoints",
        ));
    }
    models.apply(PlannerBuilder::pipeline(pipeline)?)
}

/// A count `flag` was given, if it was, when it is at least 1; 0 is an error whose problem
/// ends with `hint`.
#[cfg(feature = "learned")]
fn at_least_one(
    flag: &'static str,
    value: Option<usize>,
    hint: &str,
) -> Result<Option<usize>, CliError> {
    match value {
        Some(0) => Err(CliError::BadValue {
            flag,
            value: "0".into(),
            problem: format!("must be at least 1{hint}"),
        }),
        other => Ok(other),
    }
}

/// `value` of `flag` when it is finite and not negative; otherwise the error that says it is
/// not `what`.
#[cfg(feature = "learned")]
fn non_negative(flag: &'static str, value: f64, what: &str) -> Result<(), CliError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(CliError::BadValue {
            flag,
            value: value.to_string(),
            problem: format!("is not {what}"),
        })
    }
}

/// `--overrun F` or `--chained-overrun F` (`flag`): a fraction of the steps, a number >= 0,
/// and asked only of the rollouts it applies to: `conflict` says which those are and the
/// flags that make them otherwise, when they are given.
#[cfg(feature = "learned")]
pub(crate) fn check_overrun(
    flag: &'static str,
    overrun: f64,
    conflict: Option<&str>,
) -> Result<(), CliError> {
    non_negative(flag, overrun, "a fraction of the steps (a number >= 0)")?;
    match conflict {
        Some(rollouts) => Err(CliError::BadValue {
            flag,
            value: overrun.to_string(),
            problem: format!("applies to {rollouts}"),
        }),
        None => Ok(()),
    }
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
    let planner = planner_parts(args.pipeline, &args.models)?
        .selector_kind(args.task.selector, args.task.seed)
        .budget(args.task.budget)
        .build();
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
