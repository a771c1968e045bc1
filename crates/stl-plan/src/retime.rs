//! Re-timing a generated path to its schedule: a monotone warp of the path's time axis that puts
//! each visit's closest approach to its target at the visit's scheduled arrival, keeps stays inside
//! their regions until the scheduled departure, and never asks a step longer than the speed bound,
//! nor more than half of it through a sharp turn, nor a start (or a stop at a stay, or a start from
//! one) faster than the nominal acceleration allows; a leg with a cruise of its own drives at it
//! and holds in its region where that gets there early. The path (where to go) stays the generator's;
//! only when it gets there changes. Any generator's output can be re-timed; the learned generator
//! does it by default because the Transformer's legs keep the map's route but not the schedule's
//! clock.

use stl_dynamics::point_at_step;
use stl_maze::{CellRect, Maze};

use crate::seams::GenerationRequest;
use crate::tuning::NOMINAL_ACCEL;

/// One visit as the warp sees it: the region's cells, where to go in it, the scheduled arrival
/// and the departure (equal for a visit without a stay).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedLeg {
    /// The region.
    pub rect: CellRect,
    /// Where to go in it (world coordinates).
    pub target: [f64; 2],
    /// The scheduled arrival, step.
    pub arrive_by: usize,
    /// When to leave, step (`arrive_by` or later).
    pub depart: usize,
    /// How a leg the schedule gives more steps than it needs spends them: `None` stretches it
    /// to arrive at `arrive_by`; `Some(cruise)` drives it no slower than `cruise` metres per
    /// step (half of it through sharp turns, coming to rest in the region) and holds in the
    /// region from its arrival until `arrive_by` and its departure, as the geometric generator
    /// drives at the nominal cruise and holds at its targets; and one the schedule hurries past
    /// the cruise keeps the cruise's shape, sped up.
    pub cruise: Option<f64>,
}

/// Where the path meets each leg, in order, up to the first leg it never enters: the step
/// closest to the leg's target among those from the first entry into its region for as long as
/// the path stays inside (`near`), and the last step of that stretch (`leave`).
fn landmarks(maze: &Maze, legs: &[TimedLeg], path: &[[f64; 2]]) -> Vec<(usize, usize)> {
    let inside =
        |t: usize, rect: &CellRect| maze.cell_of(path[t]).is_some_and(|c| rect.contains(c));
    let mut from = 0;
    let mut out = Vec::with_capacity(legs.len());
    for v in legs {
        let Some(enter) = (from..path.len()).find(|&t| inside(t, &v.rect)) else {
            break;
        };
        let leave = (enter..path.len())
            .take_while(|&t| inside(t, &v.rect))
            .last()
            .unwrap_or(enter);
        let dist = |t: usize| (path[t][0] - v.target[0]).hypot(path[t][1] - v.target[1]);
        let near = (enter..=leave)
            .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))
            .unwrap_or(enter);
        out.push((near, leave));
        from = near;
    }
    out
}

/// `path` (one point per step from the request's start) re-timed to `req`'s visits: knots `(new
/// step, path step)` at each visit's closest approach and, for a stay, at the end of the path's
/// stretch inside the region (to its `depart`). Each leg takes the steps its schedule gives it, a
/// leg the path covers late hurried and one it covers early slowed, evenly (the path's own pace
/// scaled) except where that would take a step past `req.speed_bound`, a turn past what the bound
/// allows there (half of it through 90 degrees) or the start past what the nominal acceleration
/// reaches from the robot's speed along the path's first heading
/// ([`GenerationRequest::start_speed_along`]; for a leg into or out of a stay, to and from rest);
/// such steps keep their limit while the others share the rest, and a leg that cannot keep its
/// schedule so arrives as early as those limits allow instead, the later knots moving with it. A
/// leg with a cruise ([`TimedLeg::cruise`]) that gets there sooner at it arrives then, coming
/// to rest, and holds in its region to the schedule; one that does not keeps the cruise's
/// shape, sped up to its schedule (its corners slowed as the cruise's are), instead of the path's
/// own pace. A stay is linear. After the last knot the path holds its point there; when the path misses a visit, the
/// legs up to it are re-timed and the rest of the path follows at its own pace. `None` when the
/// path misses the first visit, a visit's region is not on the map, or the path is too short to
/// warp (the caller keeps the path as it is).
///
/// ```
/// use stl_maze::{Cell, CellRect, Maze, Region};
/// use stl_plan::{GenerationRequest, Visit, retime_to_schedule};
/// let mut maze = Maze::from_text("#######\n#.....#\n#######", 10.0).unwrap();
/// let rect = CellRect::single(Cell::new(1, 5));
/// maze.add_region(Region { name: "goal".into(), label: "goal".into(), rect }).unwrap();
/// let target = maze.centre_of(Cell::new(1, 5));
/// let visit = Visit {
///     task: 0, key: 0, region: "goal".into(), target, anchor: 20,
///     arrive_by: 20, depart: 20, corridor: None,
/// };
/// let req = GenerationRequest {
///     maze: &maze, start: [15.0, 15.0], start_velocity: [0.0, 0.0],
///     visits: std::slice::from_ref(&visit), avoid: &[], horizon: 25, speed_bound: 3.0,
///     draw: 0, deadline: None,
/// };
/// // A path that reaches the goal's centre (x = 55) at step 40: 1 m per step.
/// let path: Vec<[f64; 2]> = (0..=40).map(|t| [15.0 + t as f64, 15.0]).collect();
/// let warped = retime_to_schedule(&req, &path).unwrap();
/// assert_eq!(warped[20], target); // now there at the scheduled step, 2 m per step
/// assert_eq!(warped.len(), 21);
/// ```
pub fn retime_to_schedule(req: &GenerationRequest<'_>, path: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
    retime_legs(
        req.maze,
        &legs_of(req, None)?,
        req.speed_bound,
        req.start_speed_along(path),
        path,
    )
}

/// The request's visits as legs that spend spare steps as `cruise` says ([`TimedLeg::cruise`]);
/// `None` when a visit's region is not on the map.
pub(crate) fn legs_of(req: &GenerationRequest<'_>, cruise: Option<f64>) -> Option<Vec<TimedLeg>> {
    req.visits
        .iter()
        .map(|v| {
            Some(TimedLeg {
                rect: req.maze.region(&v.region)?.rect,
                target: v.target,
                arrive_by: v.arrive_by,
                depart: v.depart,
                cruise,
            })
        })
        .collect()
}

/// [`retime_to_schedule`] on legs given by their regions' cells (for paths that were not asked
/// for through a [`GenerationRequest`], such as a generator's evaluation tasks), for a robot
/// that starts at `start_speed` (metres per step; 0 at rest): the same warp, `None` under the
/// same conditions or when `legs` is empty.
pub fn retime_legs(
    maze: &Maze,
    legs: &[TimedLeg],
    speed_bound: f64,
    start_speed: f64,
    path: &[[f64; 2]],
) -> Option<Vec<[f64; 2]>> {
    if path.len() < 2 || legs.is_empty() {
        return None;
    }
    let marks = landmarks(maze, legs, path);
    if marks.is_empty() {
        return None;
    }
    let bound = speed_bound.max(1e-9);
    let limits = PaceLimits {
        bound,
        turn_reach: TURN_REACH_CELLS * maze.cell_size(),
        start_speed: if start_speed.is_finite() {
            start_speed.max(0.0)
        } else {
            0.0
        },
        accel: NOMINAL_ACCEL,
    };
    let need = step_needs(path, &limits);
    // Knots, increasing in both steps.
    let mut knots = vec![Knot {
        step: 0,
        at: 0,
        stretch: Stretch::Linear,
    }];
    // Whether the leg being placed sets off from a hold (the stay before it).
    let mut from_rest = false;
    // The needs of each paced leg, with its ramps out of and into holds, by its end knot.
    let mut paced: Vec<Vec<f64>> = Vec::new();
    // The whole path's needs at a leg's cruise (and that cruise), computed once for the legs
    // that share it.
    let mut cruise_needs: Option<(f64, Vec<f64>)> = None;
    for (v, &(near, leave)) in legs.iter().zip(&marks) {
        let Knot {
            step: t0, at: p0, ..
        } = *knots.last().expect("non-empty");
        // A leg into a stay comes to rest there; one out of a stay sets off from rest.
        let to_rest = v.depart > v.arrive_by;
        if near > p0 {
            let span = LegSpan {
                t0,
                p0,
                near,
                from_rest,
                to_rest,
            };
            let (leg_need, steps) = paced_leg(path, &need, &limits, v, span, &mut cruise_needs);
            paced.push(leg_need);
            knots.push(Knot {
                step: t0 + steps,
                at: near,
                stretch: Stretch::Paced,
            });
        } else {
            knots.push(Knot {
                step: v.arrive_by.max(t0),
                at: near,
                stretch: Stretch::Linear,
            });
        }
        // A stay: inside until the departure (`leave` is `near` when the path only touches).
        let t1 = knots.last().expect("non-empty").step;
        from_rest = v.depart > t1;
        if v.depart > t1 {
            knots.push(Knot {
                step: v.depart,
                at: leave,
                stretch: Stretch::Linear,
            });
        }
    }
    let mut out = trace_knots(path, &knots, paced);
    if marks.len() < legs.len() {
        // The legs after the last one reached keep the path's own pace from there.
        let from = knots.last().expect("non-empty").at;
        out.extend_from_slice(&path[(from + 1).min(path.len())..]);
    }
    Some(out)
}

/// Where a paced leg runs: from step `t0` at path step `p0` to path step `near`, setting off
/// from rest or not, coming to rest at its end or not.
#[derive(Clone, Copy)]
struct LegSpan {
    t0: usize,
    p0: usize,
    near: usize,
    from_rest: bool,
    to_rest: bool,
}

/// The needs of leg `v`'s path steps (`need` at the speed bound of `limits`, with its ramps)
/// and the steps it takes. The leg takes its scheduled steps: a late one is hurried, an early
/// one slowed, never past a step's limit (then it arrives as early as the limits allow). The
/// limits are kept step by step (`step_needs`, `leg_pace`), so that one long step of the path
/// does not slow the whole leg, as an even warp would (a long leg with one long step would be
/// stretched past its window). A leg with a cruise keeps the cruise's shape; `cruise_needs`
/// holds the whole path's needs at the last cruise asked for, shared by the legs with it.
fn paced_leg(
    path: &[[f64; 2]],
    need: &[f64],
    limits: &PaceLimits,
    v: &TimedLeg,
    span: LegSpan,
    cruise_needs: &mut Option<(f64, Vec<f64>)>,
) -> (Vec<f64>, usize) {
    let LegSpan {
        t0,
        p0,
        near,
        from_rest,
        to_rest,
    } = span;
    let ramped = |need: &[f64], to_rest: bool| {
        with_ramps(path, &need[p0..near], p0, from_rest, to_rest, NOMINAL_ACCEL)
    };
    let at_bound = ramped(need, to_rest);
    let fastest = (at_bound.iter().sum::<f64>() - 1e-9).ceil().max(1.0) as usize;
    let steps = v.arrive_by.saturating_sub(t0).max(fastest);
    let Some(cruise) = v.cruise else {
        return (at_bound, steps);
    };
    // The cruise's needs: nearer and slower corners than the bound's, whose limits hold as
    // well.
    let cruise = cruise.min(limits.bound);
    if cruise_needs.as_ref().is_none_or(|(c, _)| *c != cruise) {
        let limits = PaceLimits {
            bound: cruise,
            turn_reach: braking_to_corner(cruise),
            ..*limits
        };
        *cruise_needs = Some((cruise, step_needs(path, &limits)));
    }
    let at_cruise = &cruise_needs.as_ref().expect("just computed").1;
    // Each step no faster than the bound's needs `b` allow either.
    let capped =
        |c: Vec<f64>, b: &[f64]| -> Vec<f64> { c.iter().zip(b).map(|(&c, &b)| c.max(b)).collect() };
    // Where the cruise gets there before the scheduled arrival, the leg arrives then and stays
    // from then on, so it comes to rest in the region; otherwise it keeps the cruise's shape,
    // hurried evenly to its schedule.
    let early = capped(ramped(at_cruise, true), &ramped(need, true));
    let cruising = (early.iter().sum::<f64>() - 1e-9).ceil().max(1.0) as usize;
    if t0 + cruising < v.arrive_by {
        (early, cruising)
    } else {
        let shaped = capped(ramped(at_cruise, to_rest), &at_bound);
        (cruise_shape(&at_bound, &shaped, steps), steps)
    }
}

/// The positions, one per step, along `path` through `knots`: a paced stretch at the pace of
/// its leg's needs (the next of `paced`), a linear one evenly in path steps.
fn trace_knots(path: &[[f64; 2]], knots: &[Knot], paced: Vec<Vec<f64>>) -> Vec<[f64; 2]> {
    let mut paced = paced.into_iter();
    let end = knots.last().expect("non-empty").step;
    let mut out = Vec::with_capacity(end + 1);
    out.push(point_at_step(path, 0.0));
    for w in knots.windows(2) {
        let ((ta, pa), (tb, pb)) = ((w[0].step, w[0].at), (w[1].step, w[1].at));
        if tb == ta {
            continue;
        }
        let steps = tb - ta;
        if w[1].stretch == Stretch::Paced {
            let leg_need = paced.next().expect("the needs of every paced leg");
            let pace = leg_pace(&leg_need, steps);
            out.extend(
                pace.into_iter()
                    .skip(1)
                    .map(|u| point_at_step(path, pa as f64 + u)),
            );
        } else {
            out.extend((1..=steps).map(|s| {
                let u = pa as f64 + (pb as f64 - pa as f64) * s as f64 / steps as f64;
                point_at_step(path, u)
            }));
        }
    }
    out
}

/// `need` (the needs of `path`'s steps from `from` on) with the ramps of a leg that sets off
/// from rest (`from_rest`) or comes to rest at its end (`to_rest`): no step faster than the
/// nominal acceleration `accel` reaches over the arc from the leg's start, or brakes from over
/// the arc to its end.
fn with_ramps(
    path: &[[f64; 2]],
    need: &[f64],
    from: usize,
    from_rest: bool,
    to_rest: bool,
    accel: f64,
) -> Vec<f64> {
    if !from_rest && !to_rest {
        return need.to_vec();
    }
    let lens: Vec<f64> = (0..need.len())
        .map(|i| step_length(path[from + i], path[from + i + 1]))
        .collect();
    let total: f64 = lens.iter().sum();
    let mut arc = 0.0;
    need.iter()
        .zip(&lens)
        .map(|(&n, &len)| {
            let mid = arc + 0.5 * len;
            arc += len;
            let mut fastest = f64::INFINITY;
            if from_rest {
                fastest = fastest.min((2.0 * accel * mid).sqrt());
            }
            if to_rest {
                fastest = fastest.min((2.0 * accel * (total - mid)).sqrt());
            }
            n.max(len / fastest.max(1e-9))
        })
        .collect()
}

/// A knot of the warp: the new step `step` shows the path at its step `at`.
#[derive(Clone, Copy)]
struct Knot {
    step: usize,
    at: usize,
    /// How the stretch from the knot before to this one is warped.
    stretch: Stretch,
}

/// How a stretch between two knots is warped.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stretch {
    /// A leg: step by step within each step's limit ([`leg_pace`]).
    Paced,
    /// Evenly (a stay, or a knot that does not move the path on).
    Linear,
}

fn step_length(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// How fast a warped path may go, in metres per step.
struct PaceLimits {
    /// On a straight stretch.
    bound: f64,
    /// How far before and after a step its turn is measured (metres).
    turn_reach: f64,
    /// The robot's speed at the path's start.
    start_speed: f64,
    /// Speed gained per step from the start.
    accel: f64,
}

/// The share of new steps each step of `path` needs at the least: its length over the fastest
/// it may be covered. That is the bound on a straight stretch, down to `CORNER_SHARE` of it
/// through a turn of 90 degrees or more (gentler turns in between; the turn measured as the
/// change of heading from `turn_reach` metres before the step to as far after it), and near
/// the start no more than the robot gets to from its start speed at the nominal acceleration.
/// So that a hurried leg slows through its turns and sets off as a tracker can (the nominal
/// reference's corner speed is half its cruise, `stl_dynamics::SpeedProfile`), rather than
/// taking both at the bound (a robot at rest asked for the bound at once lags its reference
/// and can meet a wall).
fn step_needs(path: &[[f64; 2]], limits: &PaceLimits) -> Vec<f64> {
    let (bound, reach) = (limits.bound, limits.turn_reach);
    let n = path.len() - 1;
    let mut arc = Vec::with_capacity(n + 1);
    arc.push(0.0);
    for w in path.windows(2) {
        arc.push(arc.last().expect("non-empty") + step_length(w[0], w[1]));
    }
    let (mut back, mut ahead) = (0, 0);
    (0..n)
        .map(|i| {
            let len = arc[i + 1] - arc[i];
            let mid = arc[i] + 0.5 * len;
            while back < i && arc[back + 1] <= mid - reach {
                back += 1;
            }
            ahead = ahead.max(i + 1);
            while ahead < n && arc[ahead] < mid + reach {
                ahead += 1;
            }
            let m = point_at_step(path, i as f64 + 0.5);
            let (a, b) = (path[back], path[ahead]);
            let (u, v) = ([m[0] - a[0], m[1] - a[1]], [b[0] - m[0], b[1] - m[1]]);
            let (lu, lv) = (u[0].hypot(u[1]), v[0].hypot(v[1]));
            let share = if lu > 1e-9 && lv > 1e-9 {
                let cos = (u[0] * v[0] + u[1] * v[1]) / (lu * lv);
                (cos.clamp(-1.0, 1.0).acos() / std::f64::consts::FRAC_PI_2).min(1.0)
            } else {
                0.0
            };
            let turn = bound * (1.0 - (1.0 - CORNER_SHARE) * share);
            let start = (limits.start_speed.powi(2) + 2.0 * limits.accel * mid).sqrt();
            len / turn.min(start).max(1e-9)
        })
        .collect()
}

/// The fastest through a turn of 90 degrees or more, as a share of the speed bound: the
/// nominal reference's corner speed over its cruise.
const CORNER_SHARE: f64 = 0.5;

/// The needs of a leg hurried to `steps` in the shape of its cruise: `max(at_bound, k *
/// at_cruise)` step by step, with the `k` in 0..=1 that makes them sum to `steps` (the cruise's
/// own needs where they fit, the bound's where only they do), so that a leg the schedule wants
/// faster than the cruise still slows for its corners as the cruise does, rather than keeping
/// the model's own pace, sped up evenly (a leg hurried so drives its straights near the bound,
/// and a unicycle drifting behind it can meet a wall).
fn cruise_shape(at_bound: &[f64], at_cruise: &[f64], steps: usize) -> Vec<f64> {
    let shares = |k: f64| {
        at_bound
            .iter()
            .zip(at_cruise)
            .map(move |(&b, &c)| b.max(k * c))
    };
    let target = steps as f64;
    if shares(1.0).sum::<f64>() <= target {
        return shares(1.0).collect();
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if shares(mid).sum::<f64>() < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    shares(lo).collect()
}

/// How far before and after a step its turn is measured for a leg at its cruise
/// ([`TimedLeg::cruise`]), metres: the braking from the cruise to the corner speed at the
/// nominal acceleration (3 m from the nominal 2 m per step), as the geometric generator's
/// reference brakes just before its corners (`stl_dynamics::follow_polyline`). Were it
/// measured a cell either side, as for the speed bound, a cruising leg in a maze would slow for
/// one turn or the next nearly all the way and fall behind the nominal cruise. The speed
/// bound's own turn limit holds as well.
fn braking_to_corner(cruise: f64) -> f64 {
    let corner = CORNER_SHARE * cruise;
    (cruise * cruise - corner * corner) / (2.0 * NOMINAL_ACCEL)
}

/// How far before and after a step its turn is measured, in cells: one cell (12 m on the
/// suites' maps) covers the braking from the bound to the corner speed (under 7 m at the
/// nominal acceleration), so a hurried leg slows before its turns, not in them.
const TURN_REACH_CELLS: f64 = 1.0;

/// Where along a leg (a fractional index into its path steps) the warped path is at each of
/// `steps + 1` new steps, from 0 to the leg's last point, given each path step's `need` (the
/// least share of new steps it may take, `step_needs`): every path step gets the same share
/// (the leg's own pace, sped up or slowed evenly) except those that need more, which get their
/// need, the others sharing the rest evenly. So no step is faster than its need allows
/// whenever `steps` is at least the needs' sum, and the warp is the even one wherever that one
/// kept every need.
fn leg_pace(need: &[f64], steps: usize) -> Vec<f64> {
    let n = need.len();
    // The even share `c` such that the shares max(c, need) sum to `steps`: with the `m`
    // largest needs above it, c = (steps - their sum) / (n - m).
    let mut sorted = need.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let total = steps as f64;
    let mut top = 0.0;
    let mut even = total / n as f64;
    for (m, &largest) in sorted.iter().enumerate() {
        even = (total - top) / (n - m) as f64;
        if largest <= even {
            break;
        }
        top += largest;
        if m + 1 == n {
            even = 0.0;
        }
    }
    let share: Vec<f64> = need.iter().map(|&d| d.max(even)).collect();
    // Rounding: the shares are scaled to sum to `steps` exactly.
    let sum: f64 = share.iter().sum();
    let scale = if sum > 0.0 { total / sum } else { 1.0 };
    let mut out = Vec::with_capacity(steps + 1);
    let (mut i, mut at) = (0, 0.0);
    for s in 0..=steps {
        let s = s as f64;
        while i < n && at + share[i] * scale <= s && i + 1 < n {
            at += share[i] * scale;
            i += 1;
        }
        let d = share[i] * scale;
        let f = if d > 0.0 {
            ((s - at) / d).clamp(0.0, 1.0)
        } else {
            1.0
        };
        out.push(i as f64 + f);
    }
    // The leg's end exactly (the shares' sums carry rounding).
    out[steps] = n as f64;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Visit;
    use stl_maze::{Cell, CellRect, Maze, Region};

    fn corridor() -> Maze {
        let mut maze = Maze::from_text("#########\n#.......#\n#########", 10.0).unwrap();
        for (name, col) in [("a", 4), ("b", 7)] {
            maze.add_region(Region {
                name: name.into(),
                label: name.into(),
                rect: CellRect::single(Cell::new(1, col)),
            })
            .unwrap();
        }
        maze
    }

    fn visit(maze: &Maze, region: &str, cell: Cell, arrive_by: usize, depart: usize) -> Visit {
        Visit {
            task: 0,
            key: 0,
            region: region.into(),
            target: maze.centre_of(cell),
            anchor: arrive_by,
            arrive_by,
            depart,
            corridor: None,
        }
    }

    /// A request from x = 15 for a robot already moving east at 3 m per step, so that the
    /// start's acceleration ramp does not enter the figures worked out by hand (it has a test
    /// of its own).
    fn request<'a>(maze: &'a Maze, visits: &'a [Visit], bound: f64) -> GenerationRequest<'a> {
        GenerationRequest {
            maze,
            start: [15.0, 15.0],
            start_velocity: [3.0, 0.0],
            visits,
            avoid: &[],
            horizon: 10,
            speed_bound: bound,
            draw: 0,
            deadline: None,
        }
    }

    /// 1 m per step along the corridor from x = 15 to x = 75 (60 steps).
    fn slow_path() -> Vec<[f64; 2]> {
        (0..=60).map(|t| [15.0 + t as f64, 15.0]).collect()
    }

    #[test]
    fn visits_land_on_their_scheduled_steps_with_a_stay_between() {
        let maze = corridor();
        // a's centre x = 45 (path step 30), b's centre x = 75 (step 60).
        let visits = [
            visit(&maze, "a", Cell::new(1, 4), 15, 25),
            visit(&maze, "b", Cell::new(1, 7), 40, 40),
        ];
        let out = retime_to_schedule(&request(&maze, &visits, 3.0), &slow_path()).unwrap();
        assert_eq!(out.len(), 41);
        assert_eq!(out[15], [45.0, 15.0]);
        assert_eq!(out[40], [75.0, 15.0]);
        // The first leg comes to rest at a, the second sets off from it, both at the nominal
        // 0.5 m per step per step: the speed r metres before a stop or after a start is at
        // most sqrt(r), so the step into a and the step out of it are each under a metre (a
        // metre's middle is half a metre from the stop), and the first leg's other steps go
        // faster than its even 2 m per step to make up for them.
        let step = |t: usize| out[t + 1][0] - out[t][0];
        assert!(step(0) > 2.0 && step(0) <= 3.0 + 1e-9, "{out:?}");
        assert!(step(14) > 0.0 && step(14) < 1.0, "{out:?}");
        assert!(step(25) > 0.0 && step(25) < 1.0, "{out:?}");
        // Inside a's cell (x 40..50) through its stay.
        assert!(
            (15..=25).all(|t| (40.0..50.0).contains(&out[t][0])),
            "{out:?}"
        );
        // Monotone along the corridor: the warp never runs the path backwards.
        assert!(out.windows(2).all(|w| w[1][0] >= w[0][0]));
    }

    #[test]
    fn an_early_leg_is_slowed_to_arrive_on_time() {
        let maze = corridor();
        // The path reaches a's centre at step 30; the schedule says 60: 0.5 m per step.
        let visits = [visit(&maze, "a", Cell::new(1, 4), 60, 60)];
        let out = retime_to_schedule(&request(&maze, &visits, 3.0), &slow_path()).unwrap();
        assert_eq!(out.len(), 61);
        assert_eq!(out[60], [45.0, 15.0]);
        assert!(
            out.iter()
                .enumerate()
                .all(|(t, p)| (p[0] - 15.0 - 0.5 * t as f64).abs() < 1e-9)
        );
    }

    #[test]
    fn a_cruising_leg_gets_there_at_the_cruise_and_holds_until_its_schedule() {
        let maze = corridor();
        let leg = |arrive_by: usize, cruise: Option<f64>| TimedLeg {
            rect: CellRect::single(Cell::new(1, 4)),
            target: [45.0, 15.0],
            arrive_by,
            depart: arrive_by,
            cruise,
        };
        // 30 m to a's centre (path step 30), scheduled for step 60. At 2 m per step the 26
        // metres before the last four take half a step each; coming to rest at 0.5 m per step
        // per step the speed r metres before the stop is at most sqrt(r), so the last four
        // (middles 3.5, 2.5, 1.5, 0.5 m before it) need 1 / sqrt(r) each: 13 + 3.40 steps, so
        // a is reached at step 17 and held until 60.
        let out = retime_legs(&maze, &[leg(60, Some(2.0))], 3.0, 3.0, &slow_path()).unwrap();
        assert_eq!(out.len(), 61);
        assert_eq!(out[17], [45.0, 15.0]);
        let step = |t: usize| out[t + 1][0] - out[t][0];
        assert!((0..17).all(|t| step(t) > 0.0 && step(t) <= 2.0), "{out:?}");
        assert!(step(16) < 1.0, "{out:?}");
        assert!(
            (17..=60).all(|t| (40.0..50.0).contains(&out[t][0])),
            "{out:?}"
        );
        // Without a cruise the leg is stretched to its schedule; a schedule the cruise cannot
        // beat is kept as it would be without one.
        let stretched = retime_legs(&maze, &[leg(60, None)], 3.0, 3.0, &slow_path()).unwrap();
        assert_eq!(stretched[60], [45.0, 15.0]);
        assert!(stretched[17][0] < 25.0, "{stretched:?}");
        assert_eq!(
            retime_legs(&maze, &[leg(15, Some(2.0))], 3.0, 3.0, &slow_path()),
            retime_legs(&maze, &[leg(15, None)], 3.0, 3.0, &slow_path())
        );
    }

    /// An L-shaped corridor of 10 m cells, east along row 1, then south down column 3, with
    /// the region g at its end: the map, g's cell, the centres of the start (1, 1), the corner
    /// (1, 3) and g, and a path through them at 1 m per step (20 m to the corner, 20 from it).
    fn l_corridor() -> (Maze, Cell, [[f64; 2]; 3], Vec<[f64; 2]>) {
        let mut maze = Maze::from_text("#####\n#...#\n###.#\n###.#\n#####", 10.0).unwrap();
        let goal = Cell::new(3, 3);
        maze.add_region(Region {
            name: "g".into(),
            label: "g".into(),
            rect: CellRect::single(goal),
        })
        .unwrap();
        let (a, corner, b) = (
            maze.centre_of(Cell::new(1, 1)),
            maze.centre_of(Cell::new(1, 3)),
            maze.centre_of(goal),
        );
        let lerp =
            |p: [f64; 2], q: [f64; 2], f: f64| [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
        let path = (0..=20)
            .map(|t| lerp(a, corner, t as f64 / 20.0))
            .chain((1..=20).map(|t| lerp(corner, b, t as f64 / 20.0)))
            .collect();
        (maze, goal, [a, corner, b], path)
    }

    #[test]
    fn a_cruising_leg_slows_to_the_corner_speed_through_its_turn() {
        let (maze, goal, [_, corner, b], path) = l_corridor();
        let leg = TimedLeg {
            rect: CellRect::single(goal),
            target: b,
            arrive_by: 100,
            depart: 100,
            cruise: Some(2.0),
        };
        // From 2 m per step to the corner speed of 1 at 0.5 m per step per step: 3 m.
        assert_eq!(braking_to_corner(2.0), 3.0);
        let out = retime_legs(&maze, &[leg], 3.0, 2.0, &path).unwrap();
        let len = |w: &[[f64; 2]]| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let from_corner = |p: [f64; 2]| (p[0] - corner[0]).hypot(p[1] - corner[1]);
        let arrived = out.iter().position(|&p| p == b).unwrap();
        let steps: Vec<(f64, f64)> = out[..=arrived]
            .windows(2)
            .map(|w| (from_corner(w[0]).min(from_corner(w[1])), len(w)))
            .collect();
        // At the cruise away from the turn (the robot already at it), never past it.
        assert!(steps[0].1 > 1.9, "{steps:?}");
        assert!(steps.iter().all(|&(_, l)| l <= 2.0 + 1e-9), "{steps:?}");
        // The corner speed through the turn (the heading from 3 m before a step to 3 m after
        // it turns by 80 to 90 degrees there, little over half the cruise), the cruise again
        // from 4 m after it.
        let through: Vec<f64> = steps.iter().filter(|s| s.0 < 0.5).map(|s| s.1).collect();
        assert!(!through.is_empty(), "{steps:?}");
        assert!(through.iter().all(|&l| l < 1.25), "{steps:?}");
        assert!(through.iter().any(|&l| l <= 1.0), "{steps:?}");
        let after = steps.iter().position(|&(d, _)| d < 0.5).unwrap() + 3;
        assert!(steps[after].1 > 1.9, "{steps:?}");
        // There long before its schedule, and held.
        assert!(arrived < 40, "{arrived}");
        assert_eq!(out.len(), 101);
        assert!(out[arrived..].iter().all(|&p| p == b));
        // Hurried to 20 steps, faster than the cruise gets there (the bound allows 14 + the
        // turn), it keeps the cruise's shape: on time, the turn at well under the straights.
        let hurried = TimedLeg {
            arrive_by: 20,
            depart: 20,
            ..leg
        };
        let out = retime_legs(&maze, &[hurried], 3.0, 2.0, &path).unwrap();
        assert_eq!((out.len(), out[20]), (21, b));
        let turn = out
            .windows(2)
            .filter(|w| from_corner(w[0]).min(from_corner(w[1])) < 0.5)
            .map(len)
            .fold(f64::INFINITY, f64::min);
        assert!(
            turn < 0.7 * len(&out[..2]),
            "{turn} against {}: {out:?}",
            len(&out[..2])
        );
    }

    #[test]
    fn a_hurried_cruise_keeps_its_shape() {
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        // Bound needs 0.5 each, cruise needs 1 and 2. In 2 steps: k = 2 / 3 (2/3 + 4/3); in 3
        // or more the cruise's own; in 1 the bound's.
        let (b, c) = ([0.5, 0.5], [1.0, 2.0]);
        assert!(close(&cruise_shape(&b, &c, 2), &[2.0 / 3.0, 4.0 / 3.0]));
        assert!(close(&cruise_shape(&b, &c, 4), &c));
        assert!(close(&cruise_shape(&b, &c, 1), &b));
        // A step whose scaled cruise need falls below its bound need keeps the bound's: with
        // cruise needs 0.25 and 2 in 2 steps, k = 0.75 (0.5 + 1.5; 0.25 * 0.75 is under 0.5).
        assert!(close(&cruise_shape(&b, &[0.25, 2.0], 2), &[0.5, 1.5]));
    }

    #[test]
    fn the_speed_bound_makes_a_leg_late_rather_than_too_fast() {
        let maze = corridor();
        let visits = [visit(&maze, "b", Cell::new(1, 7), 10, 10)];
        // 60 m in 10 steps would be 6 m per step; the bound is 3: 20 steps.
        let out = retime_to_schedule(&request(&maze, &visits, 3.0), &slow_path()).unwrap();
        assert_eq!(out.len(), 21);
        assert_eq!(out[20], [75.0, 15.0]);
        let longest = out
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).abs())
            .fold(0.0, f64::max);
        assert!(longest <= 3.0 + 1e-9, "{longest}");
    }

    #[test]
    fn one_long_step_no_longer_slows_the_whole_leg() {
        let maze = corridor();
        // x = 15, 18, 19, ..., 75: one step of 3 m, then 57 of 1 m (60 m in 58 steps). The
        // bound of 3 m per step allows the leg in 20 steps; an even warp would have needed 58
        // (its longest step, 3 m, at the bound).
        let path: Vec<[f64; 2]> = std::iter::once([15.0, 15.0])
            .chain((18..=75).map(|x| [x as f64, 15.0]))
            .collect();
        let visits = [visit(&maze, "b", Cell::new(1, 7), 10, 10)];
        let out = retime_to_schedule(&request(&maze, &visits, 3.0), &path).unwrap();
        assert_eq!(out.len(), 21);
        assert_eq!(out[20], [75.0, 15.0]);
        // Every step at the bound: the long one alone, then three of the short ones at a time.
        assert!(
            out.windows(2)
                .all(|w| (w[1][0] - w[0][0] - 3.0).abs() < 1e-9 && w[1][1] == 15.0),
            "{out:?}"
        );
    }

    #[test]
    fn a_hurried_leg_slows_through_its_turn() {
        let (maze, goal, [a, corner, b], path) = l_corridor();
        let visits = [visit(&maze, "g", goal, 5, 5)];
        let req = GenerationRequest {
            start: a,
            ..request(&maze, &visits, 3.0)
        };
        let out = retime_to_schedule(&req, &path).unwrap();
        assert_eq!(*out.last().unwrap(), b);
        let len = |w: &[[f64; 2]]| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let near = |p: [f64; 2]| (p[0] - corner[0]).hypot(p[1] - corner[1]) < 2.0;
        // Within 2 m of the corner the heading turns by 80 to 90 degrees between a cell before
        // and a cell after: little over half the bound (an even warp would take the turn at
        // the bound, 3 m per step).
        for w in out.windows(2).filter(|w| near(w[0]) || near(w[1])) {
            assert!(len(w) <= 1.7, "{} m through the turn: {out:?}", len(w));
        }
        // Never past the bound, and near it on the straight start (more than a cell from the
        // turn; the leg's whole steps leave a little slack, shared by the straight steps).
        assert!(out.windows(2).all(|w| len(w) <= 3.0 + 1e-9));
        assert!(len(&out[..2]) > 2.5, "{out:?}");
        // Later than 40 m at the bound allows (14 steps), sooner than the path's own 40.
        assert!((15..40).contains(&(out.len() - 1)), "{}", out.len());
    }

    #[test]
    fn a_hurried_leg_from_rest_sets_off_at_the_nominal_acceleration() {
        let maze = corridor();
        let visits = [visit(&maze, "b", Cell::new(1, 7), 10, 10)];
        let req = GenerationRequest {
            start_velocity: [0.0, 0.0],
            ..request(&maze, &visits, 3.0)
        };
        let out = retime_to_schedule(&req, &slow_path()).unwrap();
        let speed: Vec<f64> = out.windows(2).map(|w| w[1][0] - w[0][0]).collect();
        // At 0.5 m per step per step from rest the speed at s metres is sqrt(s): under 1 m on
        // the first step (the path's first metre, at its middle sqrt(0.5)), rising to the bound.
        assert!(speed[0] > 0.0 && speed[0] < 1.0, "{speed:?}");
        assert!(speed.windows(2).take(5).all(|w| w[1] > w[0]), "{speed:?}");
        assert!(speed.iter().all(|&v| v <= 3.0 + 1e-9));
        assert!((speed.last().unwrap() - 3.0).abs() < 0.2, "{speed:?}");
        // Later than the 20 steps of 60 m at the bound, as the ramp costs, but not by much.
        assert!((22..=27).contains(&(out.len() - 1)), "{}", out.len());
    }

    #[test]
    fn a_path_that_turns_back_from_the_robots_motion_sets_off_from_rest() {
        let maze = corridor();
        // The robot at x = 65 drives towards +x at 3 m per step; the path goes back to a
        // (x = 45), hurried there in 8 steps.
        let visits = [visit(&maze, "a", Cell::new(1, 4), 8, 8)];
        let back: Vec<[f64; 2]> = (0..=20).map(|t| [65.0 - t as f64, 15.0]).collect();
        let req = GenerationRequest {
            start: [65.0, 15.0],
            ..request(&maze, &visits, 3.0)
        };
        let out = retime_to_schedule(&req, &back).unwrap();
        let step = |t: usize| out[t][0] - out[t + 1][0];
        // From rest at the nominal acceleration: under a metre in the first step.
        assert!(step(0) > 0.0 && step(0) < 1.0, "{out:?}");
        // Driven the way the robot moves, the same path sets off at its speed.
        let ahead: Vec<[f64; 2]> = back.iter().map(|p| [130.0 - p[0], p[1]]).collect();
        let req = GenerationRequest {
            start: [65.0, 15.0],
            visits: &[visit(&maze, "b", Cell::new(1, 7), 8, 8)],
            ..request(&maze, &visits, 3.0)
        };
        let out = retime_to_schedule(&req, &ahead).unwrap();
        assert!(out[1][0] - out[0][0] > 1.0, "{out:?}");
    }

    #[test]
    fn ramps_out_of_and_into_rest_follow_the_nominal_acceleration() {
        // Four steps of 1 m, each needing a third of a step at the bound: from rest at 0.5 m
        // per step per step the speed at s metres is sqrt(s), so the step with its middle at s
        // needs 1 / sqrt(s) steps (s = 0.5, 1.5, 2.5, 3.5); into rest, the same backwards.
        let path: Vec<[f64; 2]> = (0..=4).map(|t| [t as f64, 0.0]).collect();
        let need = [1.0 / 3.0; 4];
        let ramp: Vec<f64> = [0.5f64, 1.5, 2.5, 3.5]
            .iter()
            .map(|s| 1.0 / s.sqrt())
            .collect();
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        let out = with_ramps(&path, &need, 0, true, false, 0.5);
        assert!(close(&out, &ramp), "{out:?}");
        let back: Vec<f64> = ramp.iter().rev().copied().collect();
        assert!(close(&with_ramps(&path, &need, 0, false, true, 0.5), &back));
        // Both: the slower of the two at every step; neither: the needs as they were.
        let both = with_ramps(&path, &need, 0, true, true, 0.5);
        assert!(
            close(&both, &[ramp[0], ramp[1], ramp[1], ramp[0]]),
            "{both:?}"
        );
        assert_eq!(with_ramps(&path, &need, 0, false, false, 0.5), need);
    }

    #[test]
    fn leg_pace_gives_a_step_what_it_needs_and_shares_the_rest_evenly() {
        // Needs 1, 0.2, 0.2, 0.2: in 4 steps every step gets 1 (the even warp); in 2 steps
        // the first gets its 1 and the other three a third each.
        assert_eq!(
            leg_pace(&[1.0, 0.2, 0.2, 0.2], 4),
            [0.0, 1.0, 2.0, 3.0, 4.0]
        );
        let p = leg_pace(&[1.0, 0.2, 0.2, 0.2], 2);
        assert_eq!(p.len(), 3);
        assert!((p[1] - 1.0).abs() < 1e-9 && p[2] == 4.0, "{p:?}");
        // Slower than every need: even.
        let p = leg_pace(&[0.5, 0.1], 4);
        assert!(
            (p[1] - 0.5).abs() < 1e-9 && (p[2] - 1.0).abs() < 1e-9 && p[4] == 2.0,
            "{p:?}"
        );
    }

    #[test]
    fn a_missed_first_visit_is_none_and_a_later_one_keeps_the_rest_of_the_path() {
        let maze = corridor();
        let visits = [visit(&maze, "b", Cell::new(1, 7), 10, 10)];
        let short: Vec<[f64; 2]> = (0..=20).map(|t| [15.0 + t as f64, 15.0]).collect();
        assert!(retime_to_schedule(&request(&maze, &visits, 3.0), &short).is_none());
        assert!(retime_to_schedule(&request(&maze, &[], 3.0), &short).is_none());
        // a (centre x = 45, path step 30) at step 15; b never reached by a path that ends at
        // x = 65: its last 20 steps follow a's at the path's own 1 m per step.
        let visits = [
            visit(&maze, "a", Cell::new(1, 4), 15, 15),
            visit(&maze, "b", Cell::new(1, 7), 40, 40),
        ];
        let path: Vec<[f64; 2]> = (0..=50).map(|t| [15.0 + t as f64, 15.0]).collect();
        let out = retime_to_schedule(&request(&maze, &visits, 3.0), &path).unwrap();
        assert_eq!(out.len(), 16 + 20);
        assert_eq!(out[15], [45.0, 15.0]);
        assert_eq!(out[16], [46.0, 15.0]);
        assert_eq!(*out.last().unwrap(), [65.0, 15.0]);
    }
}
