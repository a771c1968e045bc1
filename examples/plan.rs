//! Plan on the shipped 9x9 map through the library API (the default planner: the paper's
//! pipeline with the committed time predictor and Transformer), execute under both motion
//! models and write a picture of each: `cargo run -p stl-zero --example plan`.

use stl_dynamics::{ModelKind, Vehicle};
use stl_zero::svg::render_svg;
use stl_zero::{Planner, load_map};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let maze = load_map(&root.join("examples/data/maze9.txt"), 12.0)?;
    let text = "F[0,80] (in(A) | in(B)) & F[60,200] in(C) & G[0,200] !in(D)";
    let formula = stl_core::parse(text)?;
    let planner = Planner::default();
    let plan = planner.plan(&maze, [66.0, 54.0], &formula)?;
    println!("selected branch: {}", plan.branch);
    println!(
        "travel times: {}, trajectory from the {} generator",
        plan.components[1], plan.components[2]
    );
    print!("{}", plan.ranking);
    for kind in ModelKind::ALL {
        let exec = planner.execute(&plan, &maze, &formula, Vehicle::new(kind))?;
        let out = std::env::temp_dir().join(format!("stl-zero-plan-{}.svg", kind.short()));
        std::fs::write(
            &out,
            render_svg(&maze, Some(&plan), Some(&exec), &plan.branch),
        )?;
        println!(
            "{}: executed robustness {:.3}, success {} -> {}",
            kind.short(),
            exec.executed_robustness,
            exec.success,
            out.display()
        );
    }
    Ok(())
}
