//! Plan on the shipped 9x9 map through the `stl-zero` facade alone: the paper's pipeline (with
//! the `learned` feature, the default) or the plain one, executed under both built-in motion
//! models. Run: `cargo run --example plan`.

use stl_zero::{AttemptOutcome, DynamicsKind, Maze, Pipeline, Planner, Vehicle};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let map = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/data/maze9.txt");
    let maze = Maze::from_text(&std::fs::read_to_string(map)?, 12.0)?;
    let text = "F[0,80] (in(A) | in(B)) & F[60,200] in(C) & G[0,200] !in(D)";
    let planner = Planner::for_pipeline(Pipeline::default())?;
    let plan = planner.plan_text(&maze, [66.0, 54.0], text)?;
    println!("pipeline:  {}", Pipeline::default());
    println!("branch:    {}", plan.branch);
    println!(
        "schedule:  {}",
        plan.schedule
            .visits
            .iter()
            .map(|v| format!("{} by step {}", v.region, v.arrive_by))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "parts:     travel times {}{}, trajectory from the {} generator{}",
        plan.parts.travel,
        if plan.parts.travel_fallback {
            " (fallback)"
        } else {
            ""
        },
        plan.parts.generator,
        if plan.parts.generator_fallback {
            " (fallback)"
        } else {
            ""
        },
    );
    for a in &plan.attempts {
        if let AttemptOutcome::Rejected { rejections } = &a.outcome {
            println!(
                "rejected:  {} ({} generators failed)",
                a.branch,
                rejections.len()
            );
        }
    }
    print!("{}", plan.ranking.explain());
    for kind in DynamicsKind::ALL {
        let run = planner.execute(&plan, &maze, &Vehicle::new(kind))?;
        println!(
            "{:>3}: executed robustness {:.3}, collision-free {}, success {}",
            run.robot,
            run.executed_robustness,
            run.collision_free(),
            run.success
        );
    }
    Ok(())
}
