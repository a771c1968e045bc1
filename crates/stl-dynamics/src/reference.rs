//! Nominal references: polylines time-parametrised at one point per step.

use serde::{Deserialize, Serialize};

/// Speed limits of a reference, in metres per step (and per step squared).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    /// Cruise speed on straight stretches.
    pub cruise: f64,
    /// Acceleration and braking.
    pub accel: f64,
    /// Speed through a turn of 90 degrees or more; gentler turns interpolate to `cruise`.
    pub corner: f64,
}

impl Default for SpeedProfile {
    fn default() -> Self {
        SpeedProfile {
            cruise: 2.0,
            accel: 0.5,
            corner: 1.0,
        }
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// The point of `path` (one point per step, not empty) at fractional step `u`: linear between
/// steps, clamped to the ends.
///
/// ```
/// use stl_dynamics::point_at_step;
/// let path = [[0.0, 0.0], [2.0, 0.0], [2.0, 4.0]];
/// assert_eq!(point_at_step(&path, 0.5), [1.0, 0.0]);
/// assert_eq!(point_at_step(&path, 1.25), [2.0, 1.0]);
/// assert_eq!(point_at_step(&path, 7.0), [2.0, 4.0]);
/// ```
pub fn point_at_step(path: &[[f64; 2]], u: f64) -> [f64; 2] {
    let last = path.len() - 1;
    let u = u.clamp(0.0, last as f64);
    let i = (u.floor() as usize).min(last.saturating_sub(1));
    let f = u - i as f64;
    let (a, b) = (path[i], path[(i + 1).min(last)]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
}

/// The longest step of `path` (one point per step), metres; 0 for fewer than two points.
///
/// ```
/// assert_eq!(stl_dynamics::longest_step(&[[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]), 5.0);
/// ```
pub fn longest_step(path: &[[f64; 2]]) -> f64 {
    path.windows(2)
        .map(|w| dist(w[0], w[1]))
        .fold(0.0, f64::max)
}

/// Samples the polyline `points` at one point per step, starting and ending at rest: speed
/// rises by at most `accel` per step, never exceeds `cruise`, and slows to the corner speed at
/// turns and to rest at the end. The first sample is `points[0]`, the last is the last point.
///
/// ```
/// use stl_dynamics::{SpeedProfile, follow_polyline};
/// let r = follow_polyline(&[[0.0, 0.0], [10.0, 0.0]], &SpeedProfile::default());
/// assert_eq!(r[0], [0.0, 0.0]);
/// assert_eq!(*r.last().unwrap(), [10.0, 0.0]);
/// assert!(r.windows(2).all(|w| w[1][0] - w[0][0] <= 2.0 + 1e-12));
/// ```
pub fn follow_polyline(points: &[[f64; 2]], profile: &SpeedProfile) -> Vec<[f64; 2]> {
    follow_polyline_from(points, profile, 0.0)
}

/// [`follow_polyline`] for a motion that starts at `speed` (metres per step, clamped to
/// `[0, cruise]`) instead of at rest: the first step covers that speed plus at most one step of
/// acceleration, and the motion still brakes to rest at the end.
///
/// ```
/// use stl_dynamics::{SpeedProfile, follow_polyline, follow_polyline_from};
/// let line = [[0.0, 0.0], [40.0, 0.0]];
/// let (rest, moving) = (follow_polyline(&line, &SpeedProfile::default()),
///     follow_polyline_from(&line, &SpeedProfile::default(), 2.0));
/// assert!(moving.len() < rest.len());
/// assert!(moving[1][0] >= 2.0 && moving[1][0] <= 2.0 + 1e-12);
/// ```
pub fn follow_polyline_from(
    points: &[[f64; 2]],
    profile: &SpeedProfile,
    speed: f64,
) -> Vec<[f64; 2]> {
    let Some(&first) = points.first() else {
        return Vec::new();
    };
    // Drop repeated points, which have no direction.
    let mut pts = vec![first];
    for &p in &points[1..] {
        if dist(*pts.last().expect("non-empty"), p) > 1e-9 {
            pts.push(p);
        }
    }
    if pts.len() == 1 {
        return vec![first];
    }
    let mut arc = vec![0.0];
    for w in pts.windows(2) {
        arc.push(arc.last().expect("non-empty") + dist(w[0], w[1]));
    }
    let total = *arc.last().expect("non-empty");
    let cruise = profile.cruise.max(1e-6);
    let accel = profile.accel.max(1e-6);
    let corner = profile.corner.clamp(1e-6, cruise);
    // Speed cap at each vertex.
    let entry = if speed.is_finite() {
        speed.clamp(0.0, cruise)
    } else {
        0.0
    };
    let mut cap = vec![cruise; pts.len()];
    cap[0] = entry;
    *cap.last_mut().expect("non-empty") = 0.0;
    for k in 1..pts.len() - 1 {
        let (a, b, c) = (pts[k - 1], pts[k], pts[k + 1]);
        let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
        let cos = (u[0] * v[0] + u[1] * v[1]) / (dist(a, b) * dist(b, c));
        let angle = cos.clamp(-1.0, 1.0).acos();
        let share = (angle / std::f64::consts::FRAC_PI_2).min(1.0);
        cap[k] = cruise + (corner - cruise) * share;
    }
    let creep = (0.05 * cruise).min(0.1);
    let mut out = vec![first];
    // The first step goes at the entry speed (one step of acceleration is added below).
    let (mut s, mut v, mut seg) = (0.0f64, (entry - accel).max(0.0), 0usize);
    // Enough steps for the slowest possible motion.
    let max_steps = (total / creep).ceil() as usize + 4;
    for _ in 0..max_steps {
        // Vertices farther than the braking distance from the cruise cannot slow this step:
        // the scan stops there (the vertices come in arc order), so a long polyline costs
        // steps times the vertices within braking distance, not times all of them.
        let horizon = cruise * cruise / (2.0 * accel);
        let allowed = (seg + 1..pts.len())
            .take_while(|&k| arc[k] - s <= horizon)
            .map(|k| (cap[k] * cap[k] + 2.0 * accel * (arc[k] - s).max(0.0)).sqrt())
            .fold(cruise, f64::min);
        v = (v + accel).min(allowed).max(creep);
        s = (s + v).min(total);
        while seg + 1 < arc.len() - 1 && arc[seg + 1] <= s {
            seg += 1;
        }
        if s >= total {
            out.push(*pts.last().expect("non-empty"));
            break;
        }
        let t = (s - arc[seg]) / (arc[seg + 1] - arc[seg]);
        let (a, b) = (pts[seg], pts[seg + 1]);
        out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
    }
    out
}
