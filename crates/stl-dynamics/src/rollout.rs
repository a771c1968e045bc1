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

/// An executed trajectory: one state and position per reference point, one input per step.
/// `S` and `U` are the model's state and input types ([`Dynamics::State`], [`Dynamics::Input`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rollout<S = Vector4<f64>, U = Vector2<f64>> {
    /// States `x_0 ..= x_T`.
    pub states: Vec<S>,
    /// Applied (saturated) inputs `u_0 .. u_{T-1}`.
    pub inputs: Vec<U>,
    /// The planar position of each state.
    pub positions: Vec<[f64; 2]>,
    /// The first collision, when a map was given and the trajectory hits it.
    pub collision: Option<Collision>,
}

impl<S, U> Rollout<S, U> {
    /// The planar positions.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.positions.clone()
    }

    /// Largest distance between the executed and the reference position at the same step.
    pub fn max_tracking_error(&self, reference: &[[f64; 2]]) -> f64 {
        self.positions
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
    x0: D::State,
    reference: &[[f64; 2]],
    maze: Option<&Maze>,
) -> Result<Rollout<D::State, D::Input>, DynamicsError> {
    check_reference(reference)?;
    let mut states = Vec::with_capacity(reference.len());
    let mut positions = Vec::with_capacity(reference.len());
    let mut inputs = Vec::with_capacity(reference.len().saturating_sub(1));
    let mut x = x0;
    positions.push(model.position(&x));
    states.push(x.clone());
    let mut collision = maze.and_then(|m| {
        (!m.is_free_point(model.position(&x))).then_some(Collision {
            step: 0,
            position: model.position(&x),
        })
    });
    for t in 0..reference.len() - 1 {
        let u = model.saturate(&x, &tracker.control(model, &x, reference, t));
        let next = model.step(&x, &u);
        if let (Some(m), None) = (maze, collision)
            && !m.segment_free(model.position(&x), model.position(&next))
        {
            collision = Some(Collision {
                step: t + 1,
                position: model.position(&next),
            });
        }
        inputs.push(u);
        x = next;
        positions.push(model.position(&x));
        states.push(x.clone());
    }
    Ok(Rollout {
        states,
        inputs,
        positions,
        collision,
    })
}

/// Which built-in motion model executes a plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DynamicsKind {
    /// Double integrator with the PD tracker.
    DoubleIntegrator,
    /// Unicycle with Kanayama's tracker.
    Unicycle,
}

impl DynamicsKind {
    /// Both models.
    pub const ALL: [DynamicsKind; 2] = [DynamicsKind::DoubleIntegrator, DynamicsKind::Unicycle];

    /// Short name: `di` or `uni`.
    pub fn short(self) -> &'static str {
        match self {
            DynamicsKind::DoubleIntegrator => "di",
            DynamicsKind::Unicycle => "uni",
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
    pub fn new(kind: DynamicsKind) -> Self {
        match kind {
            DynamicsKind::DoubleIntegrator => {
                Vehicle::DoubleIntegrator(DoubleIntegrator::default(), PdTracker::default())
            }
            DynamicsKind::Unicycle => {
                Vehicle::Unicycle(Unicycle::default(), KanayamaTracker::default())
            }
        }
    }

    /// Seconds per step of the model.
    pub fn dt(&self) -> f64 {
        match self {
            Vehicle::DoubleIntegrator(m, _) => m.dt(),
            Vehicle::Unicycle(m, _) => m.dt(),
        }
    }

    /// Which model this is.
    pub fn kind(&self) -> DynamicsKind {
        match self {
            Vehicle::DoubleIntegrator(..) => DynamicsKind::DoubleIntegrator,
            Vehicle::Unicycle(..) => DynamicsKind::Unicycle,
        }
    }

    /// Executes `reference` from rest at its first point, facing its first move.
    ///
    /// ```
    /// use stl_dynamics::{DynamicsKind, Vehicle};
    /// let reference: Vec<[f64; 2]> = (0..30).map(|t| [6.0 + (t.min(20) as f64), 6.0]).collect();
    /// let r = Vehicle::new(DynamicsKind::Unicycle).execute(&reference, None).unwrap();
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
