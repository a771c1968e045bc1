//! `stl-zero plan`: plan on a map, execute, print and draw.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;
use stl_dynamics::Vehicle;
use stl_zero::bench::SelectorKind;
use stl_zero::planner::{Execution, Plan};
use stl_zero::svg::{render_svg, svg_to_png};
use stl_zero::{ZeroError, load_map};

use super::dataset::model_kind;

/// Arguments of `stl-zero plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// Map file: the text form (`#`, `.`, region letters) or JSON.
    #[arg(long)]
    map: PathBuf,
    /// Cell size in metres for a text map.
    #[arg(long, default_value_t = 12.0)]
    cell_size: f64,
    /// Start position `X,Y` in world coordinates (metres).
    #[arg(long, allow_hyphen_values = true)]
    start: String,
    /// The STL formula.
    #[arg(long)]
    formula: String,
    /// Motion model that executes the plan: di or uni.
    #[arg(long, default_value = "di")]
    dynamics: String,
    /// Branch selection: heuristic or random.
    #[arg(long, default_value = "heuristic")]
    selector: String,
    /// Seed of the random selector.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The planner: `learned` (the paper's pipeline with the default models: time predictor
    /// with BFS estimates as its fallback, Transformer with the geometric generator as its), `plain` (BFS times, geometric generator),
    /// `learned-bfs` (BFS times, Transformer, fallback), `transformer` (learned times,
    /// Transformer, no fallback) or `transformer-bfs` (BFS times, Transformer, no fallback).
    #[arg(long, default_value = DEFAULT_PIPELINE)]
    pipeline: String,
    #[command(flatten)]
    models: ModelArgs,
    /// Branches tried before giving up.
    #[arg(long, default_value_t = 3)]
    budget: usize,
    /// Write an SVG picture.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Write a PNG picture.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Print the whole plan and execution as JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// The records and margin that `plan` and `bench` take beside `--pipeline`.
#[derive(Args)]
pub struct ModelArgs {
    /// Learned time predictor record (STEM of STEM.bpk/.json) replacing the pipeline's
    /// travel-time estimates.
    #[arg(long)]
    time_model: Option<PathBuf>,
    /// Generator record (STEM) replacing the pipeline's Transformer.
    #[arg(long)]
    generator_model: Option<PathBuf>,
    /// Margin (m) the Transformer's trajectory must keep when the fallback stands behind it
    /// (robustness above it, that far from obstacles); default 1.
    #[arg(long)]
    margin: Option<f64>,
}

/// What `--json` prints.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    plan: &'a Plan,
    dynamics: &'a str,
    executed: &'a [[f64; 2]],
    executed_robustness: f64,
    collision_free: bool,
    success: bool,
}

#[cfg(feature = "learned")]
const DEFAULT_PIPELINE: &str = "learned";
#[cfg(not(feature = "learned"))]
const DEFAULT_PIPELINE: &str = "plain";

/// The planner parts called `name`, with records replacing the default models.
#[cfg(feature = "learned")]
pub(crate) fn pipeline(
    name: &str,
    models: &ModelArgs,
) -> Result<stl_zero::bench::Pipeline, ZeroError> {
    let time_model = models.time_model.as_deref();
    let generator_model = models.generator_model.as_deref();
    use std::sync::Arc;
    use stl_zero::bench::{Pipeline, SharedGenerator};
    use stl_zero::planner::{GeometricGenerator, LearnedGenerator, LearnedTravelTime};
    let usage = |e: stl_learn::LearnError| ZeroError::Usage(e.to_string());
    let defaults = || {
        stl_zero::planner::default_models()
            .ok_or_else(|| ZeroError::Usage("the built-in models do not load".into()))
    };
    let travel = |learned: bool| -> Result<stl_zero::bench::SharedTravel, ZeroError> {
        Ok(match time_model {
            Some(stem) => Some(Arc::new(
                LearnedTravelTime::load(stem, "flex").map_err(usage)?,
            )),
            None if learned => Some(defaults()?.0),
            None => None,
        })
    };
    let generator = || -> Result<SharedGenerator, ZeroError> {
        Ok(match generator_model {
            Some(stem) => Arc::new(LearnedGenerator::load(stem, "flex").map_err(usage)?),
            None => defaults()?.1,
        })
    };
    let geometric: SharedGenerator = Arc::new(GeometricGenerator::default());
    let margin = models
        .margin
        .unwrap_or(stl_zero::planner::DEFAULT_PRIMARY_MARGIN);
    Ok(match name {
        "plain" => Pipeline {
            name: "plain".into(),
            travel: travel(false)?,
            ..Pipeline::default()
        },
        "learned" => Pipeline {
            name: "learned".into(),
            travel: travel(true)?,
            travel_fallback: Some(Arc::new(stl_zero::planner::BfsTravelTime::default())),
            generator: Some(generator()?),
            fallback: Some(geometric),
            primary_margin: margin,
        },
        "learned-bfs" => Pipeline {
            name: "learned-bfs".into(),
            travel: travel(false)?,
            travel_fallback: None,
            generator: Some(generator()?),
            fallback: Some(geometric),
            primary_margin: margin,
        },
        "transformer" => Pipeline {
            name: "transformer".into(),
            travel: travel(true)?,
            travel_fallback: None,
            generator: Some(generator()?),
            fallback: None,
            primary_margin: 0.0,
        },
        "transformer-bfs" => Pipeline {
            name: "transformer-bfs".into(),
            travel: travel(false)?,
            travel_fallback: None,
            generator: Some(generator()?),
            fallback: None,
            primary_margin: 0.0,
        },
        other => {
            return Err(ZeroError::Usage(format!(
                "unknown pipeline `{other}` (expected plain, learned, learned-bfs, transformer or transformer-bfs)"
            )));
        }
    })
}

#[cfg(not(feature = "learned"))]
pub(crate) fn pipeline(
    name: &str,
    models: &ModelArgs,
) -> Result<stl_zero::bench::Pipeline, ZeroError> {
    let learned = ["learned", "learned-bfs", "transformer", "transformer-bfs"];
    if name != "plain" && !learned.contains(&name) {
        return Err(ZeroError::Usage(format!(
            "unknown pipeline `{name}` (expected plain, learned, learned-bfs, transformer or transformer-bfs)"
        )));
    }
    if name != "plain" || models.time_model.is_some() || models.generator_model.is_some() {
        return Err(ZeroError::Usage(
            "this build has no learned models (feature `learned`)".into(),
        ));
    }
    Ok(stl_zero::bench::Pipeline::plain())
}

/// `X,Y` to a point.
pub(crate) fn parse_point(text: &str) -> Result<[f64; 2], ZeroError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad = || ZeroError::Usage(format!("`{text}` is not a position X,Y"));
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

pub fn run(args: PlanArgs) -> Result<(), ZeroError> {
    let maze = load_map(&args.map, args.cell_size)?;
    let start = parse_point(&args.start)?;
    let kind = model_kind(&args.dynamics)?;
    let kind_sel = SelectorKind::parse(&args.selector).ok_or_else(|| {
        ZeroError::Usage(format!(
            "unknown selector `{}` (expected heuristic or random)",
            args.selector
        ))
    })?;
    let planner = pipeline(&args.pipeline, &args.models)?
        .planner(kind_sel.build(args.seed))
        .with_budget(args.budget);
    let formula = stl_core::parse(&args.formula)?;
    let plan = planner.plan_text(&maze, start, &args.formula)?;
    let exec: Execution = planner.execute(&plan, &maze, &formula, Vehicle::new(kind))?;
    if args.json {
        let report = Report {
            plan: &plan,
            dynamics: kind.short(),
            executed: &exec.executed,
            executed_robustness: exec.executed_robustness,
            collision_free: exec.collision_free,
            success: exec.success,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&plan, &exec);
    }
    if args.svg.is_some() || args.png.is_some() {
        let svg = render_svg(&maze, Some(&plan), Some(&exec), &plan.branch);
        if let Some(p) = &args.svg {
            std::fs::write(p, &svg)?;
            eprintln!("wrote {}", p.display());
        }
        if let Some(p) = &args.png {
            let png = svg_to_png(&svg).map_err(ZeroError::Usage)?;
            std::fs::write(p, png)?;
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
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
    for line in plan.ranking.lines() {
        println!("  {line}");
    }
    println!("schedule:");
    for t in &plan.schedule.tasks {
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
    }
    println!(
        "nominal:  {} steps from the {} generator, robustness {:.3}, collision-free",
        plan.nominal.len(),
        plan.components[2],
        plan.nominal_robustness
    );
    println!(
        "executed: {} ({}), robustness {:.3}, {}",
        exec.dynamics.short(),
        if exec.collision_free {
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
