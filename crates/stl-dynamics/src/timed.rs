//! Trajectories with time stamps, velocities and headings, as a robot's controller takes them.

use serde::{Deserialize, Serialize};

use crate::error::DynamicsError;

/// One sample of a [`TimedTrajectory`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimedSample {
    /// Time in seconds from the trajectory's start: `step * dt`.
    pub t: f64,
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Velocity over the step that leaves this sample (over the step that reached it, for the
    /// last sample), metres per second.
    pub vx: f64,
    /// As `vx`.
    pub vy: f64,
    /// Direction of that velocity, radians counter-clockwise from `+x` (as `atan2`); where the
    /// robot stands still, the heading it last had (or first will have).
    pub heading: f64,
}

/// A trajectory of one position per step, stamped with the step's time `dt`: what `plan` and
/// `simulate` write for a robot to follow. Positions step by step re-integrate exactly:
/// `x[k + 1] = x[k] + vx[k] * dt`.
///
/// ```
/// use stl_dynamics::TimedTrajectory;
/// let t = TimedTrajectory::from_positions(&[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], 0.5).unwrap();
/// let s = t.samples();
/// assert_eq!((s[1].t, s[1].vx, s[1].vy), (0.5, 0.0, 4.0));
/// assert_eq!(s[0].heading, 0.0);
/// assert_eq!(s[2].heading, std::f64::consts::FRAC_PI_2);
/// assert_eq!(t.positions(), vec![[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimedTrajectory {
    /// Seconds per step.
    pub dt: f64,
    /// The samples, one per step.
    pub samples: Vec<TimedSample>,
}

impl TimedTrajectory {
    /// Stamps `positions` (one per step) with time `dt` per step. Errors for no positions, a
    /// non-finite one, or a `dt` that is not positive and finite.
    pub fn from_positions(positions: &[[f64; 2]], dt: f64) -> Result<Self, DynamicsError> {
        if positions.is_empty() {
            return Err(DynamicsError::EmptyReference);
        }
        if let Some(step) = positions
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(DynamicsError::NonFiniteReference { step });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DynamicsError::Config(format!(
                "time step must be a positive number of seconds, got {dt}"
            )));
        }
        let n = positions.len();
        let velocity = |k: usize| {
            let (a, b) = if k + 1 < n {
                (k, k + 1)
            } else {
                (k.saturating_sub(1), k)
            };
            [
                (positions[b][0] - positions[a][0]) / dt,
                (positions[b][1] - positions[a][1]) / dt,
            ]
        };
        let velocities: Vec<[f64; 2]> = (0..n).map(velocity).collect();
        let moving = |v: &[f64; 2]| v[0] != 0.0 || v[1] != 0.0;
        // Standing still keeps the last heading; before the first move, that move's heading.
        let mut heading = velocities
            .iter()
            .find(|v| moving(v))
            .map_or(0.0, |v| v[1].atan2(v[0]));
        let samples = positions
            .iter()
            .zip(&velocities)
            .enumerate()
            .map(|(k, (p, v))| {
                if moving(v) {
                    heading = v[1].atan2(v[0]);
                }
                TimedSample {
                    t: k as f64 * dt,
                    x: p[0],
                    y: p[1],
                    vx: v[0],
                    vy: v[1],
                    heading,
                }
            })
            .collect();
        Ok(TimedTrajectory { dt, samples })
    }

    /// The samples.
    pub fn samples(&self) -> &[TimedSample] {
        &self.samples
    }

    /// The positions, one per step.
    pub fn positions(&self) -> Vec<[f64; 2]> {
        self.samples.iter().map(|s| [s.x, s.y]).collect()
    }

    /// The same trajectory with every position moved by `offset` (into map coordinates, say).
    pub fn translated(mut self, offset: [f64; 2]) -> Self {
        for s in &mut self.samples {
            s.x += offset[0];
            s.y += offset[1];
        }
        self
    }
}
