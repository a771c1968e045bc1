//! A generation request as the Transformer's task: timed sub-tasks, eager legs.

use stl_learn::GenTask;
use stl_learn::generator::{GenSubTask, GenSubTaskKind};

use crate::error::GenerationError;
use crate::seams::{GenerationRequest, TravelTime};
use crate::tuning::EAGER_PACE;

/// The sub-tasks of a request, in the model's order, and the steps to generate (up to the last
/// visit's departure, at most the horizon).
pub fn request_task(req: &GenerationRequest<'_>) -> Result<GenTask, GenerationError> {
    let maze = req.maze;
    let rect = |name: &str| {
        maze.region(name)
            .map(|r| r.rect)
            .ok_or_else(|| GenerationError::UnknownRegion {
                region: name.to_string(),
            })
    };
    let centre = |r: &stl_maze::CellRect| stl_learn::generator::task::rect_centre(maze, r);
    let mut subtasks = Vec::new();
    let mut prev = 0usize;
    for v in req.visits {
        let r = rect(&v.region)?;
        if let Some(c) = &v.corridor {
            let cr = rect(c)?;
            let end = v.arrive_by.saturating_sub(1).max(prev);
            subtasks.push(GenSubTask {
                kind: GenSubTaskKind::Until,
                rect: cr,
                target: centre(&cr),
                window: (prev, end),
                time: end,
            });
        }
        let stay = v.depart > v.arrive_by;
        subtasks.push(GenSubTask {
            kind: if stay {
                GenSubTaskKind::Stay
            } else {
                GenSubTaskKind::Reach
            },
            rect: r,
            target: v.target,
            window: (v.arrive_by, v.depart.max(v.arrive_by)),
            time: v.arrive_by,
        });
        prev = v.depart.max(v.arrive_by);
    }
    let steps = prev.clamp(1, req.horizon.max(1));
    for a in req.avoid {
        let r = rect(&a.region)?;
        if a.window.start() > steps {
            continue;
        }
        subtasks.push(GenSubTask {
            kind: GenSubTaskKind::Avoid,
            rect: r,
            target: centre(&r),
            window: (a.window.start(), a.window.end().min(steps)),
            time: a.window.start(),
        });
    }
    let mut task = GenTask {
        start: req.start,
        subtasks,
        steps,
    };
    task.sort();
    Ok(task)
}

/// The request's visits as an eager rollout ([`crate::WholeRollout::eager`]) asks the model for them: each arrival
/// no later than [`EAGER_PACE`] times the leg's BFS travel time at the nominal cruise after the
/// visit before (and never later than scheduled, nor inside a window that keeps the robot out
/// of the visit's region), and a stay in the region from there until the
/// scheduled arrival or departure, whichever is later; the next leg sets off then, as
/// scheduled.
///
/// ```
/// use stl_maze::{Cell, CellRect, Maze, Region};
/// use stl_plan::{GenerationRequest, Visit, eager_visits};
/// let mut maze = Maze::from_text("#######\n#.....#\n#######", 10.0).unwrap();
/// let rect = CellRect::single(Cell::new(1, 5));
/// maze.add_region(Region { name: "goal".into(), label: "goal".into(), rect }).unwrap();
/// let target = maze.centre_of(Cell::new(1, 5));
/// let visit = Visit {
///     task: 0, key: 0, region: "goal".into(), target, anchor: 90,
///     arrive_by: 90, depart: 90, corridor: None,
/// };
/// let req = GenerationRequest {
///     maze: &maze, start: [15.0, 15.0], start_velocity: [0.0, 0.0],
///     visits: std::slice::from_ref(&visit), avoid: &[], horizon: 100, speed_bound: 3.0,
///     draw: 0, deadline: None,
/// };
/// // 40 m at the nominal 2 m/step plus 4 steps of ramps: 24 steps, asked for in 30, then a
/// // stay until the scheduled step 90.
/// let eager = eager_visits(&req);
/// assert_eq!((eager[0].arrive_by, eager[0].depart), (30, 90));
/// ```
pub fn eager_visits(req: &GenerationRequest<'_>) -> Vec<crate::Visit> {
    let mut from = req.start;
    let pairs: Vec<([f64; 2], [f64; 2])> = req
        .visits
        .iter()
        .map(|v| {
            let leg = (from, v.target);
            from = v.target;
            leg
        })
        .collect();
    let travel = crate::BfsTravelTime::default().estimate(req.maze, &pairs);
    let mut prev = 0usize;
    req.visits
        .iter()
        .zip(travel)
        .map(|(v, t)| {
            let mut v = v.clone();
            let held = v.depart.max(v.arrive_by);
            if let Some(t) = t {
                let mut soonest = prev + (EAGER_PACE * t).ceil() as usize;
                // Not into the region while it is to be avoided.
                for a in req.avoid.iter().filter(|a| a.region == v.region) {
                    if a.window.end() < v.arrive_by {
                        soonest = soonest.max(a.window.end() + 1);
                    }
                }
                v.arrive_by = v.arrive_by.min(soonest);
            }
            v.depart = held;
            prev = held;
            v
        })
        .collect()
}

/// The step each visit's region was first entered (after the previous visit's), or the
/// trajectory's length when never.
pub(super) fn arrivals(req: &GenerationRequest<'_>, points: &[[f64; 2]]) -> Vec<usize> {
    let mut from = 0;
    req.visits
        .iter()
        .map(|v| {
            let t = (from..points.len())
                .find(|&t| {
                    req.maze
                        .cell_of(points[t])
                        .is_some_and(|c| crate::seams::rect_contains(req.maze, &v.region, c))
                })
                .unwrap_or(points.len());
            from = t.min(points.len());
            t
        })
        .collect()
}
