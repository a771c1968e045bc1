//! Executing a plan on a robot of your own: a planar vehicle with first-order actuator lag (its
//! velocity follows the command with time constant `tau`), a state type of its own, and a
//! proportional tracker. The planner never learns about it; `execute` runs the plan through
//! `rollout` and `score` judges the result. Run: `cargo run --example custom_robot`.

use stl_zero::dynamics::{Dynamics, Tracker};
use stl_zero::{Maze, Planner, Tracked};

/// State: position and velocity, as the user's own type.
#[derive(Clone, Debug)]
struct LagState {
    p: [f64; 2],
    v: [f64; 2],
}

/// Velocity commands reach the wheels through a first-order lag.
struct LaggedVehicle {
    dt: f64,
    tau: f64,
    max_speed: f64,
}

impl Dynamics for LaggedVehicle {
    type State = LagState;
    type Input = [f64; 2];

    fn dt(&self) -> f64 {
        self.dt
    }

    fn saturate(&self, _x: &LagState, u: &[f64; 2]) -> [f64; 2] {
        let n = u[0].hypot(u[1]);
        if n > self.max_speed && n.is_finite() {
            [u[0] * self.max_speed / n, u[1] * self.max_speed / n]
        } else if n.is_finite() {
            *u
        } else {
            [0.0, 0.0]
        }
    }

    fn step(&self, x: &LagState, u: &[f64; 2]) -> LagState {
        let u = self.saturate(x, u);
        let k = (self.dt / self.tau).min(1.0);
        let v = [x.v[0] + k * (u[0] - x.v[0]), x.v[1] + k * (u[1] - x.v[1])];
        LagState {
            p: [x.p[0] + v[0] * self.dt, x.p[1] + v[1] * self.dt],
            v,
        }
    }

    fn position(&self, x: &LagState) -> [f64; 2] {
        x.p
    }

    fn rest_state(&self, p: [f64; 2], _heading: f64) -> LagState {
        LagState { p, v: [0.0, 0.0] }
    }

    fn speed(&self, x: &LagState) -> f64 {
        x.v[0].hypot(x.v[1])
    }
}

/// Commands the velocity that reaches the next reference point, plus a correction.
struct LeadTracker {
    gain: f64,
}

impl Tracker<LaggedVehicle> for LeadTracker {
    fn control(
        &self,
        model: &LaggedVehicle,
        x: &LagState,
        reference: &[[f64; 2]],
        t: usize,
    ) -> [f64; 2] {
        let next = reference[(t + 1).min(reference.len() - 1)];
        let e = [next[0] - x.p[0], next[1] - x.p[1]];
        [self.gain * e[0] / model.dt, self.gain * e[1] / model.dt]
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let maze = Maze::from_text("#######\n#A....#\n#.###.#\n#....B#\n#######", 12.0)?;
    let planner = Planner::plain();
    // From the top corridor to B, around the wall block: two turns.
    let plan = planner.plan_text(&maze, [42.0, 18.0], "F[0,40] in(B) & G[0,40] !in(A)")?;
    let robot = Tracked::new(
        "lagged",
        LaggedVehicle {
            dt: 0.5,
            tau: 0.3,
            max_speed: 6.0,
        },
        LeadTracker { gain: 0.9 },
    );
    let run = planner.execute(&plan, &maze, &robot)?;
    println!("branch {}", plan.branch);
    println!(
        "{}: executed robustness {:.3} (nominal {:.3}), collision-free {}, success {}",
        run.robot,
        run.executed_robustness,
        plan.nominal_robustness,
        run.collision_free(),
        run.success
    );
    assert!(run.success);
    // The same claims read straight off the executed positions and the map: B's cell reached
    // by step 40, A's never entered, no point in a wall.
    let (a, b) = (maze.region("A").unwrap(), maze.region("B").unwrap());
    let cell_at = |t: usize| maze.cell_of(run.executed[t]);
    assert!((0..=40).any(|t| cell_at(t).is_some_and(|c| b.rect.contains(c))));
    assert!((0..=40).all(|t| cell_at(t).is_some_and(|c| !a.rect.contains(c) && maze.is_free(c))));
    Ok(())
}
