//! Executing plans: a [`Robot`] follows the nominal trajectory, [`score`] judges what it did.
//! The built-in [`Vehicle`]s are robots; so is any motion model with its tracker
//! ([`Tracked`]), and a user's own type can implement [`Robot`] directly.

use serde::{Deserialize, Serialize};
use stl_core::{Formula, Monitor, MonitorOptions, pnf};
use stl_dynamics::{Dynamics, DynamicsError, Tracker, Vehicle, initial_heading, rollout};
use stl_maze::Maze;

use crate::error::ExecuteError;
use crate::planner::Plan;
use crate::signal::{needs_clearance, trajectory_signal_on};

/// Something that executes a nominal trajectory (one position per step) and reports where it
/// went, one position per step.
pub trait Robot {
    /// A short name for reports (`di`, `uni`, or the user's).
    fn name(&self) -> &str;

    /// The executed positions when following `nominal` from rest at its first point.
    fn follow(&self, nominal: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, DynamicsError>;
}

impl Robot for Vehicle {
    fn name(&self) -> &str {
        self.kind().short()
    }

    fn follow(&self, nominal: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, DynamicsError> {
        Ok(self.execute(nominal, None)?.positions)
    }
}

/// A motion model and its tracking controller as a [`Robot`]: it starts at rest at the
/// nominal's first point, facing its first move, and runs [`rollout`].
///
/// ```
/// use stl_dynamics::{DoubleIntegrator, PdTracker};
/// use stl_plan::{Robot, Tracked};
/// let robot = Tracked::new("slow-di", DoubleIntegrator { max_speed: 2.0, ..Default::default() }, PdTracker::default());
/// let line: Vec<[f64; 2]> = (0..40).map(|t| [6.0 + t as f64 * 0.5, 6.0]).collect();
/// let went = robot.follow(&line).unwrap();
/// assert_eq!(went.len(), 40);
/// assert!((went[39][0] - 25.5).abs() < 1.0);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Tracked<D, T> {
    /// The name in reports.
    pub name: String,
    /// The motion model.
    pub model: D,
    /// Its tracking controller.
    pub tracker: T,
}

impl<D, T> Tracked<D, T> {
    /// A named model and tracker.
    pub fn new(name: impl Into<String>, model: D, tracker: T) -> Self {
        Tracked {
            name: name.into(),
            model,
            tracker,
        }
    }
}

impl<D: Dynamics, T: Tracker<D>> Robot for Tracked<D, T> {
    fn name(&self) -> &str {
        &self.name
    }

    fn follow(&self, nominal: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, DynamicsError> {
        let first = *nominal.first().ok_or(DynamicsError::EmptyReference)?;
        let x0 = self.model.rest_state(first, initial_heading(nominal));
        Ok(rollout(&self.model, &self.tracker, x0, nominal, None)?.positions)
    }
}

/// A plan as executed: where the robot went and how that scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// The robot's name.
    pub robot: String,
    /// Executed positions.
    pub executed: Vec<[f64; 2]>,
    /// Robustness of the plan's formula on the executed trajectory.
    pub executed_robustness: f64,
    /// The first executed segment (from step `k` to `k + 1`) that touches an obstacle.
    pub collision: Option<usize>,
    /// Collision-free and positive robustness.
    pub success: bool,
}

impl Execution {
    /// Whether no executed segment touches an obstacle.
    pub fn collision_free(&self) -> bool {
        self.collision.is_none()
    }
}

/// Executes a plan's nominal trajectory with `robot` and scores what it did ([`score`]).
pub fn execute(
    plan: &Plan,
    maze: &Maze,
    robot: &dyn Robot,
    options: &MonitorOptions,
) -> Result<Execution, ExecuteError> {
    let executed = robot.follow(&plan.nominal)?;
    score(plan, maze, robot.name(), executed, options)
}

/// Judges an executed trajectory (one position per step, from any source: a simulator, a log
/// of the real robot) against the plan's formula on `maze`: the first colliding segment, the
/// robustness, and success (collision-free with positive robustness).
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::{Planner, score};
/// let maze = Maze::from_text("#####\n#A..#\n#...#\n#####", 12.0).unwrap();
/// let plan = Planner::plain().plan_text(&maze, [42.0, 18.0], "F[0,30] in(A)").unwrap();
/// // A robot that never moved.
/// let stood_still = vec![[42.0, 18.0]; plan.nominal.len()];
/// let e = score(&plan, &maze, "statue", stood_still, &Default::default()).unwrap();
/// assert!(!e.success && e.collision_free());
/// ```
pub fn score(
    plan: &Plan,
    maze: &Maze,
    robot: &str,
    executed: Vec<[f64; 2]>,
    options: &MonitorOptions,
) -> Result<Execution, ExecuteError> {
    score_formula(&plan.formula, maze, robot, executed, options)
}

/// Judges an executed trajectory against `formula` on `maze`, as [`score`] does for a plan's
/// formula: for a trajectory that no [`Plan`] of this process made (a saved plan replayed, a
/// log of the robot).
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::score_formula;
/// let maze = Maze::from_text("#####\n#A..#\n#...#\n#####", 12.0).unwrap();
/// let f = stl_core::parse("F[0,2] in(A)").unwrap();
/// let e = score_formula(&f, &maze, "log", vec![[42.0, 18.0], [30.0, 18.0], [18.0, 18.0]], &Default::default()).unwrap();
/// assert!(e.success && e.executed_robustness == 6.0);
/// ```
pub fn score_formula(
    formula: &Formula,
    maze: &Maze,
    robot: &str,
    executed: Vec<[f64; 2]>,
    options: &MonitorOptions,
) -> Result<Execution, ExecuteError> {
    if executed.is_empty() {
        return Err(ExecuteError::EmptyTrajectory);
    }
    let monitor = Monitor::new(&pnf(formula), maze, options.clone())?;
    let signal = trajectory_signal_on(maze, &executed, needs_clearance(formula))?;
    let rho = monitor.robustness(&signal)?;
    let collision = maze.first_collision(&executed);
    Ok(Execution {
        robot: robot.to_string(),
        executed,
        executed_robustness: rho,
        collision,
        success: collision.is_none() && rho > 0.0,
    })
}
