//! Executing a nominal trajectory: the tracked rollout and its first collision.

use nalgebra::{Vector2, Vector4};
use serde::{Deserialize, Serialize};
use stl_maze::Maze;

use crate::error::DynamicsError;
use crate::model::{DoubleIntegrator, Dynamics, Unicycle};
use crate::track::{KanayamaTracker, PdTracker, Tracker, initial_heading};

/// The first contact of an executed trajectory with the map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// The step whose arrival segment (from step - 1) collides, or 0 for the start.
    pub step: usize,
    /// The position reached at that step.
    pub position: [f64; 2],
}

/// An executed trajectory: one state per reference point, one input per step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// States `x_0 ..= x_T`.
    pub states: Vec<[f64; 4]>,
    /// Applied (saturated) inputs `u_0 .. u_{T-1}`.
    pub inputs: Vec<[f64; 2]>,
    /// The first collision, when a map was given and the trajectory hits it.
    pub collision: Option<Collision>,
}

impl Rollout {
    /// The planar positions.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.states.iter().map(|s| [s[0], s[1]]).collect()
    }

    /// Largest distance between the executed and the reference position at the same step.
    pub fn max_tracking_error(&self, reference: &[[f64; 2]]) -> f64 {
        self.states
            .iter()
            .zip(reference)
            .map(|(s, r)| (s[0] - r[0]).hypot(s[1] - r[1]))
            .fold(0.0, f64::max)
    }
}

fn check_reference(reference: &[[f64; 2]]) -> Result<(), DynamicsError> {
    if reference.is_empty() {
        return Err(DynamicsError::EmptyReference);
    }
    if let Some(step) = reference
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(DynamicsError::NonFiniteReference { step });
    }
    Ok(())
}

/// Runs `tracker` on `model` from `x0` along `reference` (one point per step). With a map, the
/// segment between consecutive executed positions is checked and the first collision recorded;
/// the rollout still runs to the end.
pub fn rollout<D: Dynamics, T: Tracker<D>>(
    model: &D,
    tracker: &T,
    x0: Vector4<f64>,
    reference: &[[f64; 2]],
    maze: Option<&Maze>,
) -> Result<Rollout, DynamicsError> {
    check_reference(reference)?;
    let mut states = Vec::with_capacity(reference.len());
    let mut inputs = Vec::with_capacity(reference.len().saturating_sub(1));
    let mut x = x0;
    states.push([x[0], x[1], x[2], x[3]]);
    let mut collision = maze.and_then(|m| {
        (!m.is_free_point(model.position(&x))).then_some(Collision {
            step: 0,
            position: model.position(&x),
        })
    });
    for t in 0..reference.len() - 1 {
        let u: Vector2<f64> = model.saturate(&x, &tracker.control(model, &x, reference, t));
        let next = model.step(&x, &u);
        if let (Some(m), None) = (maze, collision)
            && !m.segment_free(model.position(&x), model.position(&next))
        {
            collision = Some(Collision {
                step: t + 1,
                position: model.position(&next),
            });
        }
        inputs.push([u[0], u[1]]);
        x = next;
        states.push([x[0], x[1], x[2], x[3]]);
    }
    Ok(Rollout {
        states,
        inputs,
        collision,
    })
}

/// Which motion model executes a plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// Double integrator with the PD tracker.
    DoubleIntegrator,
    /// Unicycle with Kanayama's tracker.
    Unicycle,
}

impl ModelKind {
    /// Both models.
    pub const ALL: [ModelKind; 2] = [ModelKind::DoubleIntegrator, ModelKind::Unicycle];

    /// Short name: `di` or `uni`.
    pub fn short(self) -> &'static str {
        match self {
            ModelKind::DoubleIntegrator => "di",
            ModelKind::Unicycle => "uni",
        }
    }
}

/// A model together with its tracking controller, ready to execute references.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Vehicle {
    /// Double integrator and PD tracker.
    DoubleIntegrator(DoubleIntegrator, PdTracker),
    /// Unicycle and Kanayama tracker.
    Unicycle(Unicycle, KanayamaTracker),
}

impl Vehicle {
    /// The model of `kind` with default parameters and tracker gains.
    pub fn new(kind: ModelKind) -> Self {
        match kind {
            ModelKind::DoubleIntegrator => {
                Vehicle::DoubleIntegrator(DoubleIntegrator::default(), PdTracker::default())
            }
            ModelKind::Unicycle => {
                Vehicle::Unicycle(Unicycle::default(), KanayamaTracker::default())
            }
        }
    }

    /// Which model this is.
    pub fn kind(&self) -> ModelKind {
        match self {
            Vehicle::DoubleIntegrator(..) => ModelKind::DoubleIntegrator,
            Vehicle::Unicycle(..) => ModelKind::Unicycle,
        }
    }

    /// Executes `reference` from rest at its first point, facing its first move.
    ///
    /// ```
    /// use stl_dynamics::{ModelKind, Vehicle};
    /// let reference: Vec<[f64; 2]> = (0..30).map(|t| [6.0 + (t.min(20) as f64), 6.0]).collect();
    /// let r = Vehicle::new(ModelKind::Unicycle).execute(&reference, None).unwrap();
    /// let end = r.positions()[29];
    /// assert!((end[0] - 26.0).abs() < 0.5 && (end[1] - 6.0).abs() < 0.5);
    /// ```
    pub fn execute(
        &self,
        reference: &[[f64; 2]],
        maze: Option<&Maze>,
    ) -> Result<Rollout, DynamicsError> {
        check_reference(reference)?;
        let heading = initial_heading(reference);
        match self {
            Vehicle::DoubleIntegrator(m, t) => {
                rollout(m, t, m.rest_state(reference[0], heading), reference, maze)
            }
            Vehicle::Unicycle(m, t) => {
                rollout(m, t, m.rest_state(reference[0], heading), reference, maze)
            }
        }
    }
}
