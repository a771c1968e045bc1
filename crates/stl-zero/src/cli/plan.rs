//! `stl-zero plan`: plan on a map, execute, print and draw.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;
use stl_dynamics::Vehicle;
use stl_zero::bench::SelectorKind;
use stl_zero::planner::{Execution, Plan};
use stl_zero::svg::{render_svg, svg_to_png};
use stl_zero::{Planner, ZeroError, load_map};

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
    /// Learned time predictor record (STEM of STEM.bpk/.json) for the travel-time estimates;
    /// BFS over a nominal speed when absent.
    #[arg(long)]
    time_model: Option<PathBuf>,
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

pub(crate) fn planner_for(selector: &str, seed: u64, budget: usize) -> Result<Planner, ZeroError> {
    let kind = SelectorKind::parse(selector).ok_or_else(|| {
        ZeroError::Usage(format!(
            "unknown selector `{selector}` (expected heuristic or random)"
        ))
    })?;
    Ok(Planner::with_selector(kind.build(seed)).with_budget(budget))
}

#[cfg(feature = "learned")]
pub(crate) fn learned_travel(
    stem: &std::path::Path,
) -> Result<Box<dyn stl_zero::planner::TravelTime>, ZeroError> {
    let t = stl_zero::planner::LearnedTravelTime::load(stem, "flex")
        .map_err(|e| ZeroError::Usage(e.to_string()))?;
    Ok(Box::new(t))
}

#[cfg(not(feature = "learned"))]
pub(crate) fn learned_travel(
    _: &std::path::Path,
) -> Result<Box<dyn stl_zero::planner::TravelTime>, ZeroError> {
    Err(ZeroError::Usage(
        "this build has no learned models (feature `learned`)".into(),
    ))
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
    let mut planner = planner_for(&args.selector, args.seed, args.budget)?;
    if let Some(stem) = &args.time_model {
        planner.travel = learned_travel(stem)?;
    }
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
        "nominal:  {} steps, robustness {:.3}, collision-free",
        plan.nominal.len(),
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
