//! The motion models: a double integrator and a unicycle, each a discrete step
//! `x_{t+1} = f(x_t, u_t)` with input saturation that keeps the state inside its bounds.

use nalgebra::{Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// A discrete-time motion model with a planar position. The state and input are the model's
/// own types, so a user's robot (a bicycle model, a vehicle with actuator lag) implements this
/// trait, pairs it with a [`crate::Tracker`] and runs through [`crate::rollout`] like the
/// built-in models.
pub trait Dynamics {
    /// The state (the built-in models use `Vector4<f64>`).
    type State: Clone;
    /// The input (the built-in models use `Vector2<f64>`).
    type Input: Clone;

    /// Seconds per step.
    fn dt(&self) -> f64;

    /// The input actually applied for `u` in state `x`: `u` saturated to the input bounds, and
    /// further so that the next state keeps its speed bound.
    fn saturate(&self, x: &Self::State, u: &Self::Input) -> Self::Input;

    /// One step with the saturated input.
    fn step(&self, x: &Self::State, u: &Self::Input) -> Self::State;

    /// The planar position of a state.
    fn position(&self, x: &Self::State) -> [f64; 2];

    /// A state at rest at `p`, facing `heading` (ignored where the model has none).
    fn rest_state(&self, p: [f64; 2], heading: f64) -> Self::State;

    /// The state's speed.
    fn speed(&self, x: &Self::State) -> f64;
}

/// Planar double integrator: state `(px, py, vx, vy)`, input acceleration `(ax, ay)`.
///
/// Integration is exact for the (zero-order-held) input:
/// `p' = p + v dt + a dt^2 / 2`, `v' = v + a dt`. Bounds: `|a| <= max_accel` and
/// `|v'| <= max_speed` (Euclidean norms); the speed bound is kept by shortening the input along
/// its own direction, so the speed never exceeds the bound between samples either (it is linear
/// in time within a step).
///
/// ```
/// use nalgebra::{Vector2, Vector4};
/// use stl_dynamics::{DoubleIntegrator, Dynamics};
/// let di = DoubleIntegrator::default();
/// let x = di.step(&Vector4::new(0.0, 0.0, 1.0, 0.0), &Vector2::new(2.0, 0.0));
/// // dt = 0.5: p = 0 + 1*0.5 + 2*0.25/2 = 0.75, v = 1 + 2*0.5 = 2.
/// assert_eq!(x, Vector4::new(0.75, 0.0, 2.0, 0.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoubleIntegrator {
    /// Seconds per step (default 0.5).
    pub dt: f64,
    /// Speed bound in m/s (default 6: half a 12 m cell per step).
    pub max_speed: f64,
    /// Acceleration bound in m/s^2 (default 4).
    pub max_accel: f64,
}

impl Default for DoubleIntegrator {
    fn default() -> Self {
        DoubleIntegrator {
            dt: 0.5,
            max_speed: 6.0,
            max_accel: 4.0,
        }
    }
}

impl Dynamics for DoubleIntegrator {
    type State = Vector4<f64>;
    type Input = Vector2<f64>;

    fn dt(&self) -> f64 {
        self.dt
    }

    fn saturate(&self, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector2<f64> {
        let u = if u.iter().all(|c| c.is_finite()) {
            *u
        } else {
            Vector2::zeros()
        };
        let n = u.norm();
        let a = if n > self.max_accel {
            u * (self.max_accel / n)
        } else {
            u
        };
        let v = Vector2::new(x[2], x[3]);
        let w = a * self.dt;
        let vmax2 = self.max_speed * self.max_speed;
        if (v + w).norm_squared() <= vmax2 {
            return a;
        }
        if v.norm_squared() > vmax2 {
            // Already too fast (a state given from outside): brake as hard as allowed.
            let s = v.norm();
            let brake = (s - self.max_speed).min(self.max_accel * self.dt) / self.dt;
            return -v / s * brake;
        }
        // Largest lambda in [0, 1] with |v + lambda w| <= vmax: the root of
        // |w|^2 l^2 + 2 (v.w) l + |v|^2 - vmax^2 = 0.
        let (qa, qb, qc) = (w.norm_squared(), 2.0 * v.dot(&w), v.norm_squared() - vmax2);
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
        let lambda = ((-qb + disc.sqrt()) / (2.0 * qa)).clamp(0.0, 1.0);
        // Shave a hair so rounding never lands just above the bound.
        a * (lambda * (1.0 - 1e-12))
    }

    fn step(&self, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let a = self.saturate(x, u);
        let dt = self.dt;
        Vector4::new(
            x[0] + x[2] * dt + 0.5 * a[0] * dt * dt,
            x[1] + x[3] * dt + 0.5 * a[1] * dt * dt,
            x[2] + a[0] * dt,
            x[3] + a[1] * dt,
        )
    }

    fn position(&self, x: &Vector4<f64>) -> [f64; 2] {
        [x[0], x[1]]
    }

    fn rest_state(&self, p: [f64; 2], _heading: f64) -> Vector4<f64> {
        Vector4::new(p[0], p[1], 0.0, 0.0)
    }

    fn speed(&self, x: &Vector4<f64>) -> f64 {
        x[2].hypot(x[3])
    }
}

/// Unicycle: state `(px, py, heading, speed)`, input `(acceleration, turn rate)`.
///
/// Each step first updates the speed, `v' = v + a dt`, then moves along the exact arc of
/// constant speed `v'` and turn rate `w`:
/// `theta' = theta + w dt`, `p' = p + (v'/w) (sin theta' - sin theta, cos theta - cos theta')`
/// (a straight segment when `w = 0`). Bounds: `|a| <= max_accel`, `|w| <= max_turn_rate`,
/// `0 <= v' <= max_speed` (forward only).
///
/// ```
/// use nalgebra::{Vector2, Vector4};
/// use stl_dynamics::{Dynamics, Unicycle};
/// let uni = Unicycle::default();
/// let x = uni.step(&Vector4::new(0.0, 0.0, 0.0, 2.0), &Vector2::new(0.0, 0.0));
/// assert_eq!(x, Vector4::new(1.0, 0.0, 0.0, 2.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unicycle {
    /// Seconds per step (default 0.5).
    pub dt: f64,
    /// Speed bound in m/s (default 6).
    pub max_speed: f64,
    /// Acceleration bound in m/s^2 (default 4).
    pub max_accel: f64,
    /// Turn-rate bound in rad/s (default 2).
    pub max_turn_rate: f64,
}

impl Default for Unicycle {
    fn default() -> Self {
        Unicycle {
            dt: 0.5,
            max_speed: 6.0,
            max_accel: 4.0,
            max_turn_rate: 2.0,
        }
    }
}

impl Dynamics for Unicycle {
    type State = Vector4<f64>;
    type Input = Vector2<f64>;

    fn dt(&self) -> f64 {
        self.dt
    }

    fn saturate(&self, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector2<f64> {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let mut a = finite(u[0]).clamp(-self.max_accel, self.max_accel);
        let w = finite(u[1]).clamp(-self.max_turn_rate, self.max_turn_rate);
        let v = x[3];
        // Keep 0 <= v + a dt <= max_speed.
        let hi = (self.max_speed - v) / self.dt;
        let lo = -v / self.dt;
        a = a.min(hi.max(-self.max_accel)).max(lo.min(self.max_accel));
        Vector2::new(a, w)
    }

    fn step(&self, x: &Vector4<f64>, u: &Vector2<f64>) -> Vector4<f64> {
        let u = self.saturate(x, u);
        let dt = self.dt;
        let v = (x[3] + u[0] * dt).clamp(0.0, self.max_speed);
        let (th, w) = (x[2], u[1]);
        let th2 = th + w * dt;
        let (px, py) = if w.abs() < 1e-9 {
            (x[0] + v * th.cos() * dt, x[1] + v * th.sin() * dt)
        } else {
            (
                x[0] + v / w * (th2.sin() - th.sin()),
                x[1] + v / w * (th.cos() - th2.cos()),
            )
        };
        Vector4::new(px, py, wrap_angle(th2), v)
    }

    fn position(&self, x: &Vector4<f64>) -> [f64; 2] {
        [x[0], x[1]]
    }

    fn rest_state(&self, p: [f64; 2], heading: f64) -> Vector4<f64> {
        Vector4::new(p[0], p[1], wrap_angle(heading), 0.0)
    }

    fn speed(&self, x: &Vector4<f64>) -> f64 {
        x[3]
    }
}

/// The angle in `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI {
        r + two_pi
    } else {
        r
    }
}
