//! Tracking controllers: drive a model along a nominal position sequence (one point per step),
//! knowing nothing of the planner, only the reference.

use nalgebra::{Vector2, Vector4};
use serde::{Deserialize, Serialize};

use crate::model::{DoubleIntegrator, Dynamics, Unicycle, wrap_angle};

/// A feedback law: the input at step `t` for state `x`, aiming at `reference[t + 1]`.
pub trait Tracker<D: Dynamics> {
    /// The (unsaturated) input; the model saturates it.
    fn control(&self, model: &D, x: &D::State, reference: &[[f64; 2]], t: usize) -> D::Input;
}

fn at(reference: &[[f64; 2]], t: usize) -> Vector2<f64> {
    let p = reference[t.min(reference.len() - 1)];
    Vector2::new(p[0], p[1])
}

/// PD with feed-forward for the double integrator, in its one-step optimal form: the
/// acceleration minimises `|p' - r_{t+1}|^2 + w dt^2 |v' - v_ref|^2` over the exact step, where
/// `v_ref = (r_{t+2} - r_t) / (2 dt)`. Written out it is `a = k_p e_p + k_v e_v` with the
/// predicted position error `e_p = r_{t+1} - p - v dt` (the reference's motion is the
/// feed-forward) and `e_v = v_ref - v`, gains `k_p = (dt^2/2) / D`, `k_v = w dt^3 / D`,
/// `D = dt^4/4 + w dt^4`. Saturation is the model's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PdTracker {
    /// Velocity weight `w` (default 0.5: well damped on corners, see the crate tests).
    pub velocity_weight: f64,
}

impl Default for PdTracker {
    fn default() -> Self {
        PdTracker {
            velocity_weight: 0.5,
        }
    }
}

impl Tracker<DoubleIntegrator> for PdTracker {
    fn control(
        &self,
        model: &DoubleIntegrator,
        x: &Vector4<f64>,
        reference: &[[f64; 2]],
        t: usize,
    ) -> Vector2<f64> {
        let dt = model.dt;
        let (p, v) = (Vector2::new(x[0], x[1]), Vector2::new(x[2], x[3]));
        let r1 = at(reference, t + 1);
        let v_ref = (at(reference, t + 2) - at(reference, t)) / (2.0 * dt);
        let e_p = r1 - p - v * dt;
        let e_v = v_ref - v;
        let (a, b, w) = (0.5 * dt * dt, dt, self.velocity_weight);
        (e_p * a + e_v * (w * dt * dt * b)) / (a * a + w * dt * dt * b * b)
    }
}

/// Kanayama's tracking law for the unicycle. With the error to the next reference pose in the
/// robot frame `(e_x, e_y, e_theta)` and the reference speed and turn rate `v_r`, `w_r` (from
/// finite differences of the reference), the commanded speed is
/// `v_r cos e_theta + k_x e_x` and the turn rate `w_r + v_r (k_y e_y + k_theta sin e_theta)`;
/// the acceleration input reaches the commanded speed in one step, then the model saturates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KanayamaTracker {
    /// `k_x` in 1/s (default 1).
    pub k_x: f64,
    /// `k_y` in 1/m^2 (default 0.5).
    pub k_y: f64,
    /// `k_theta` in 1/m (default 1).
    pub k_theta: f64,
}

impl Default for KanayamaTracker {
    fn default() -> Self {
        KanayamaTracker {
            k_x: 1.0,
            k_y: 0.5,
            k_theta: 1.0,
        }
    }
}

/// Heading of the reference at step `t`: the direction of the next move, or the last one while
/// the reference stands still (or `fallback` before it first moves).
fn reference_heading(reference: &[[f64; 2]], t: usize, fallback: f64) -> f64 {
    let n = reference.len();
    let mut heading = fallback;
    for k in 0..=t.min(n.saturating_sub(2)) {
        let (a, b) = (reference[k], reference[k + 1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        if dx.hypot(dy) > 1e-9 {
            heading = dy.atan2(dx);
        }
    }
    heading
}

impl Tracker<Unicycle> for KanayamaTracker {
    fn control(
        &self,
        model: &Unicycle,
        x: &Vector4<f64>,
        reference: &[[f64; 2]],
        t: usize,
    ) -> Vector2<f64> {
        let dt = model.dt;
        let (px, py, th, v) = (x[0], x[1], x[2], x[3]);
        let r1 = at(reference, t + 1);
        let r2 = at(reference, t + 2);
        let th_r1 = reference_heading(reference, t + 1, th);
        let th_r0 = reference_heading(reference, t, th);
        let v_r = (r2 - r1).norm() / dt;
        let w_r = wrap_angle(th_r1 - th_r0) / dt;
        let (dx, dy) = (r1[0] - px, r1[1] - py);
        let e_x = th.cos() * dx + th.sin() * dy;
        let e_y = -th.sin() * dx + th.cos() * dy;
        let e_th = wrap_angle(th_r1 - th);
        let v_cmd = v_r * e_th.cos() + self.k_x * e_x;
        let w_cmd = w_r + v_r * (self.k_y * e_y + self.k_theta * e_th.sin());
        Vector2::new((v_cmd - v) / dt, w_cmd)
    }
}

/// The direction of a reference's first move (radians, 0 when it never moves): the heading a
/// vehicle should start with to follow it.
pub fn initial_heading(reference: &[[f64; 2]]) -> f64 {
    // The direction of the first move.
    for w in reference.windows(2) {
        let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
        if dx.hypot(dy) > 1e-9 {
            return dy.atan2(dx);
        }
    }
    0.0
}
