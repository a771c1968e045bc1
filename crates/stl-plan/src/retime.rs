//! Re-timing a generated path to its schedule: a monotone, piecewise-linear warp of the path's
//! time axis that puts each visit's closest approach to its target at the visit's scheduled
//! arrival, keeps stays inside their regions until the scheduled departure, and never asks a
//! step longer than the speed bound. The path (where to go) stays the generator's; only when it
//! gets there changes. Any generator's output can be re-timed; the learned generator does it by
//! default because the Transformer's legs keep the map's route but not the schedule's clock.

use stl_dynamics::{longest_step, point_at_step};
use stl_maze::{CellRect, Maze};

use crate::seams::GenerationRequest;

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

/// `path` (one point per step from the request's start) re-timed to `req`'s visits: knots
/// `(new step, path step)` at each visit's closest approach and, for a stay, at the end of the
/// path's stretch inside the region (to its `depart`), linear between: each leg takes the steps
/// its schedule gives it, a leg the path covers late hurried and one it covers early slowed; a
/// leg that would need steps longer than `req.speed_bound` arrives as early as the bound allows
/// instead, and the later knots move with it. After the last knot the path holds its point there;
/// when the path misses a visit, the legs up to it are re-timed and the rest of the path
/// follows at its own pace. `None` when the path misses the first visit, a visit's region is
/// not on the map, or the path is too short to warp (the caller keeps the path as it is).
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
///     attempt: 0,
/// };
/// // A path that reaches the goal's centre (x = 55) at step 40: 1 m per step.
/// let path: Vec<[f64; 2]> = (0..=40).map(|t| [15.0 + t as f64, 15.0]).collect();
/// let warped = retime_to_schedule(&req, &path).unwrap();
/// assert_eq!(warped[20], target); // now there at the scheduled step, 2 m per step
/// assert_eq!(warped.len(), 21);
/// ```
pub fn retime_to_schedule(req: &GenerationRequest<'_>, path: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
    retime_legs(req.maze, &legs_of(req)?, req.speed_bound, path)
}

/// The request's visits as legs; `None` when a visit's region is not on the map.
pub(crate) fn legs_of(req: &GenerationRequest<'_>) -> Option<Vec<TimedLeg>> {
    req.visits
        .iter()
        .map(|v| {
            Some(TimedLeg {
                rect: req.maze.region(&v.region)?.rect,
                target: v.target,
                arrive_by: v.arrive_by,
                depart: v.depart,
            })
        })
        .collect()
}

/// [`retime_to_schedule`] on legs given by their regions' cells (for paths that were not asked
/// for through a [`GenerationRequest`], such as a generator's evaluation tasks): the same warp,
/// `None` under the same conditions or when `legs` is empty.
pub fn retime_legs(
    maze: &Maze,
    legs: &[TimedLeg],
    speed_bound: f64,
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
    // Knots (new step, path step), increasing in both.
    let mut knots: Vec<(usize, usize)> = vec![(0, 0)];
    for (v, &(near, leave)) in legs.iter().zip(&marks) {
        let &(t0, p0) = knots.last().expect("non-empty");
        if near > p0 {
            // The leg takes its scheduled steps: a late one is hurried, an early one slowed,
            // never past the speed bound (then it arrives as early as the bound allows).
            let fastest = (longest_step(&path[p0..=near]) * (near - p0) as f64 / bound).ceil();
            let scheduled = v.arrive_by.saturating_sub(t0);
            let steps = scheduled.max(fastest as usize).max(1);
            knots.push((t0 + steps, near));
        } else {
            knots.push((v.arrive_by.max(t0), near));
        }
        // A stay: inside until the departure (`leave` is `near` when the path only touches).
        let &(t1, _) = knots.last().expect("non-empty");
        if v.depart > t1 {
            knots.push((v.depart, leave));
        }
    }
    let end = knots.last().expect("non-empty").0;
    let mut out = Vec::with_capacity(end + 1);
    let mut k = 0;
    for t in 0..=end {
        while k + 2 < knots.len() && t > knots[k + 1].0 {
            k += 1;
        }
        let (ta, pa) = knots[k];
        let (tb, pb) = knots[(k + 1).min(knots.len() - 1)];
        let u = if tb > ta {
            pa as f64 + (pb as f64 - pa as f64) * (t.clamp(ta, tb) - ta) as f64 / (tb - ta) as f64
        } else {
            pb as f64
        };
        out.push(point_at_step(path, u));
    }
    if marks.len() < legs.len() {
        // The legs after the last one reached keep the path's own pace from there.
        let from = knots.last().expect("non-empty").1;
        out.extend_from_slice(&path[(from + 1).min(path.len())..]);
    }
    Some(out)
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

    fn request<'a>(maze: &'a Maze, visits: &'a [Visit], bound: f64) -> GenerationRequest<'a> {
        GenerationRequest {
            maze,
            start: [15.0, 15.0],
            start_velocity: [0.0, 0.0],
            visits,
            avoid: &[],
            horizon: 10,
            speed_bound: bound,
            attempt: 0,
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
        // 2 m per step on the first leg; inside a's cell (x 40..50) through its stay.
        assert!((out[1][0] - 17.0).abs() < 1e-9);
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
