//! Test generators shared by the planner's integration tests.

use stl_plan::{Generated, GenerationError, GenerationRequest, TrajectoryGenerator};

/// Six steps where it starts, then the centre of cell (1, 5) (x 66, y 18 with 12 m cells) to
/// the request's horizon, and for at least six steps: it stays in its start's region for steps
/// 0-5 and not a step longer.
pub struct LeavesAfterFive;

impl TrajectoryGenerator for LeavesAfterFive {
    fn name(&self) -> &'static str {
        "leaves-after-five"
    }
    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        let mut points = vec![req.start; 6];
        points.resize(req.horizon.max(11) + 1, [66.0, 18.0]);
        Ok(Generated {
            points,
            arrivals: vec![0; req.visits.len()],
        })
    }
}
