//! A trajectory generator of your own behind the planner's seam. This one wraps the geometric
//! generator and offers two candidates, its trajectory and the same one a step later; the
//! planner checks both and keeps the passing one with the best nominal robustness. Run:
//! `cargo run --example custom_generator`.

use stl_zero::plan::{
    Generated, GenerationError, GenerationRequest, GeometricGenerator, TrajectoryGenerator,
};
use stl_zero::{Maze, Planner};

/// Offers the geometric trajectory and a copy that waits one step at the start.
struct HesitantGenerator {
    inner: GeometricGenerator,
}

impl TrajectoryGenerator for HesitantGenerator {
    fn name(&self) -> &'static str {
        "hesitant"
    }

    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.inner.generate(request)
    }

    fn candidates(
        &self,
        request: &GenerationRequest<'_>,
    ) -> Result<Vec<Generated>, GenerationError> {
        let first = self.inner.generate(request)?;
        if first.points.len() < 2 {
            return Err(GenerationError::Custom {
                reason: "a one-point trajectory cannot wait".into(),
            });
        }
        let mut waited = first.points.clone();
        waited.insert(0, request.start);
        waited.pop();
        let delayed = Generated {
            points: waited,
            arrivals: first.arrivals.iter().map(|t| t + 1).collect(),
        };
        Ok(vec![first, delayed])
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let maze = Maze::from_text(
        "#########\n#A.....B#\n#.##.##.#\n#.......#\n#########",
        12.0,
    )?;
    let planner = Planner::builder()
        .generator(HesitantGenerator {
            inner: GeometricGenerator::default(),
        })
        .build();
    let plan = planner.plan_text(&maze, [54.0, 42.0], "F[0,40] in(A) | F[0,40] in(B)")?;
    println!(
        "branch {} by the {} generator",
        plan.branch, plan.parts.generator
    );
    println!(
        "nominal robustness {:.3}, {} steps",
        plan.nominal_robustness,
        plan.nominal.len()
    );
    assert_eq!(plan.parts.generator, "hesitant");
    assert!(plan.nominal_robustness > 0.0);
    Ok(())
}
