//! What becomes of a rollout before it is a candidate: loops cut, smoothing, wall clearance,
//! re-timing to the schedule, fitting to the horizon.

use stl_learn::GenTask;
use stl_learn::generator::GenSubTaskKind;
use stl_maze::{Cell, CellRect, Maze};

use crate::seams::GenerationRequest;

/// What becomes of a rollout before it is a candidate, one stage a method and [`PostProcess::apply`]
/// composing them: loops cut ([`PostProcess::cut_loops`]), smoothed, moved clear of the walls
/// and re-timed to the legs ([`PostProcess::smooth_and_retime`]), fitted to the horizon
/// ([`PostProcess::fit`]). The planner's generator ([`crate::LearnedGenerator`]) and
/// `stl-zero eval generator` both run it, each with its own settings.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::{DEFAULT_SPEED_BOUND, DEFAULT_WALL_CLEARANCE, PostProcess};
/// let maze = Maze::from_text("......", 12.0).unwrap();
/// let post = PostProcess {
///     loops_kept_in: None,
///     smoothing: 2,
///     wall_clearance: DEFAULT_WALL_CLEARANCE,
///     legs: None,
///     speed_bound: DEFAULT_SPEED_BOUND,
///     length: 11,
///     start: [6.0, 6.0],
///     start_velocity: [0.0, 0.0],
///     cut: false,
/// };
/// let raw: Vec<[f64; 2]> = (0..6).map(|t| [6.0 + 2.0 * t as f64, 6.0]).collect();
/// let out = post.apply(&maze, &raw);
/// assert_eq!(out.len(), 11); // held at its end up to the horizon
/// assert_eq!(out[0], [6.0, 6.0]);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct PostProcess {
    /// The regions a loop may run through ([`cut_loops`]); `None` keeps every loop.
    pub loops_kept_in: Option<Vec<CellRect>>,
    /// Half-width of the centred moving average, steps.
    pub smoothing: usize,
    /// Metres moved clear of the walls where the map allows ([`keep_clear`]).
    pub wall_clearance: f64,
    /// The legs the path is re-timed to ([`crate::retime_legs`]); `None` keeps the model's
    /// own timing.
    pub legs: Option<Vec<crate::TimedLeg>>,
    /// The re-timing's speed bound, metres per step.
    pub speed_bound: f64,
    /// Points of the result: the horizon plus one.
    pub length: usize,
    /// Where the result starts (and stays, for an empty path).
    pub start: [f64; 2],
    /// The robot's velocity at the start, metres per step: its part along the path is the
    /// re-timing's start speed.
    pub start_velocity: [f64; 2],
    /// Whether the path may run on past its steps (an overrun): then it is cut at the horizon.
    pub cut: bool,
}

impl PostProcess {
    /// How `stl-zero eval generator` post-processes a rollout for `task` (a task cut from a
    /// demonstration, the robot at rest at its start) with the planner's settings `post`:
    /// loops cut outside the task's regions (with [`crate::Timing::Schedule`]'s `cut_loops`),
    /// smoothed, clear of the walls, re-timed to the task's reach and stay sub-tasks at
    /// [`crate::DEFAULT_SPEED_BOUND`] (a reach arrives and leaves at its step, a stay leaves at
    /// its window's end; [`crate::Timing::Model`] keeps the model's timing), fitted to the
    /// task's steps, cut there when the rollout may have run on (`cut`).
    pub fn for_task(task: &GenTask, post: &crate::PostConfig, cut: bool) -> Self {
        let legs = task
            .legs()
            .iter()
            .map(|s| crate::TimedLeg {
                rect: s.rect,
                target: s.target,
                arrive_by: s.time,
                depart: match s.kind {
                    GenSubTaskKind::Stay => s.window.1.max(s.time),
                    _ => s.time,
                },
                // The evaluation measures the arrival at the scheduled step.
                cruise: None,
            })
            .collect();
        PostProcess {
            loops_kept_in: post
                .timing
                .cuts_loops()
                .then(|| task.subtasks.iter().map(|s| s.rect).collect()),
            smoothing: post.smoothing,
            wall_clearance: post.wall_clearance,
            legs: post.timing.retimes().then_some(legs),
            speed_bound: crate::DEFAULT_SPEED_BOUND,
            length: task.steps + 1,
            start: task.start,
            start_velocity: [0.0, 0.0],
            cut,
        }
    }

    /// `raw` with its loops cut, where [`PostProcess::loops_kept_in`] says.
    pub fn cut_loops(&self, maze: &Maze, raw: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
        match &self.loops_kept_in {
            Some(kept) => cut_loops(maze, kept, &raw),
            None => raw,
        }
    }

    /// `path` smoothed, moved clear of the walls and re-timed to the legs
    /// ([`smooth_and_retime`]).
    pub fn smooth_and_retime(&self, maze: &Maze, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
        smooth_and_retime(
            maze,
            path,
            self.smoothing,
            self.legs.as_deref(),
            self.speed_bound,
            crate::seams::speed_along(self.start_velocity, path),
            self.wall_clearance,
        )
    }

    /// `points` to [`PostProcess::length`] points ([`fit_to_length`]).
    pub fn fit(&self, points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
        fit_to_length(points, self.length, self.start, self.cut)
    }

    /// Every stage in turn: the trajectory a rollout `raw` becomes.
    pub fn apply(&self, maze: &Maze, raw: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let path = self.cut_loops(maze, raw.to_vec());
        self.fit(self.smooth_and_retime(maze, &path))
    }
}

/// The cells of a request's visits and of the regions it keeps out of: a loop through one may be
/// how a path visits it, or waits for its window, so [`cut_loops`] leaves it.
pub(super) fn loop_regions(req: &GenerationRequest<'_>) -> Vec<CellRect> {
    let names = req
        .visits
        .iter()
        .map(|v| v.region.as_str())
        .chain(req.avoid.iter().map(|a| a.region.as_str()));
    names
        .filter_map(|name| req.maze.region(name).map(|r| r.rect))
        .collect()
}

/// A loop is a stretch of a path that comes back to within this share of a cell of where it
/// began ([`cut_loops`]) ...
const LOOP_CLOSE_CELLS: f64 = 0.25;

/// ... after at least this many cells of travel.
const LOOP_LENGTH_CELLS: f64 = 2.0;

/// `path` with its loops cut out: wherever the path comes back to within a quarter of a cell
/// of a point after at least two cells of travel, touching none of the cells of `keep` (the
/// regions it visits or keeps out of) on the way, it goes straight from that point to the
/// last such return (when that step is free of obstacles). The first point stays. A path that
/// drives a loop spends steps going nowhere; once the loop is cut, the re-timing
/// ([`smooth_and_retime`]) spends them where the schedule says, holding in a region rather
/// than driving around outside it.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::cut_loops;
/// let maze = Maze::from_text("#######\n#.....#\n#.....#\n#######", 10.0).unwrap();
/// // East 30 m, around a 10 m square back to x = 40, then on east: the square is cut.
/// let mut path: Vec<[f64; 2]> = (0..=30).map(|t| [10.0 + t as f64, 15.0]).collect();
/// path.extend((1..=10).map(|t| [40.0, 15.0 + t as f64]));
/// path.extend((1..=10).map(|t| [40.0 - t as f64, 25.0]));
/// path.extend((1..=10).map(|t| [30.0, 25.0 - t as f64]));
/// path.extend((1..=20).map(|t| [30.0 + t as f64, 15.0]));
/// let out = cut_loops(&maze, &[], &path);
/// // From x = 28, 2 m before the square, straight on to x = 30 after it (within a quarter of
/// // the 10 m cells): x = 10..=28, then 30..=50.
/// assert_eq!(out.len(), 19 + 21);
/// assert!(out.windows(2).all(|w| w[1][0] > w[0][0] && w[1][1] == 15.0));
/// ```
pub fn cut_loops(maze: &Maze, keep: &[CellRect], path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = path.len();
    let cell = maze.cell_size();
    let (close, long) = (LOOP_CLOSE_CELLS * cell, LOOP_LENGTH_CELLS * cell);
    let cells: Vec<Option<Cell>> = path.iter().map(|&p| maze.cell_of(p)).collect();
    let kept = |t: usize| cells[t].is_some_and(|c| keep.iter().any(|r| r.contains(c)));
    // The first kept point from each point on (`n` when none): a loop ends before it.
    let mut next_kept = vec![n; n + 1];
    for t in (0..n).rev() {
        next_kept[t] = if kept(t) { t } else { next_kept[t + 1] };
    }
    let mut arc = vec![0.0; n];
    for t in 1..n {
        arc[t] = arc[t - 1] + (path[t][0] - path[t - 1][0]).hypot(path[t][1] - path[t - 1][1]);
    }
    // The points in each cell, in order: a return within a quarter of a cell lies in the
    // same cell or a neighbour.
    let mut by_cell: std::collections::HashMap<Cell, Vec<usize>> = Default::default();
    for (t, c) in cells.iter().enumerate() {
        if let Some(c) = c {
            by_cell.entry(*c).or_default().push(t);
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        out.push(path[i]);
        let end = next_kept[i];
        let mut back: Option<usize> = None;
        if let Some(c) = cells[i].filter(|_| end > i) {
            for (dr, dc) in (-1i64..=1).flat_map(|dr| (-1i64..=1).map(move |dc| (dr, dc))) {
                let (row, col) = (c.row as i64 + dr, c.col as i64 + dc);
                if row < 0 || col < 0 {
                    continue;
                }
                let Some(ts) = by_cell.get(&Cell::new(row as usize, col as usize)) else {
                    continue;
                };
                // The latest return in this cell beyond the best so far.
                let found = ts.iter().rev().copied().find(|&j| {
                    j > back.unwrap_or(i)
                        && j < end
                        && (path[j][0] - path[i][0]).hypot(path[j][1] - path[i][1]) < close
                        && arc[j] - arc[i] > long
                        && maze.segment_free(path[i], path[j])
                });
                if found.is_some() {
                    back = found;
                }
            }
        }
        i = back.unwrap_or(i + 1);
    }
    out
}

/// What the learned generator makes of a raw rollout: smoothed by [`smooth`] (the raw points
/// kept where smoothing would cut into an obstacle) and its points moved `clearance` metres
/// clear of the walls where the map allows ([`keep_clear`]), then, with `legs`, re-timed to
/// them for a robot that starts at `start_speed` ([`crate::retime_legs`], after smoothing so
/// that the speed bound is checked on the steps the robot is asked to follow rather than on
/// the model's per-step noise), smoothed once more, since the warp changes pace at each knot
/// (unless that collides), and moved clear again (a move shifts a point by at most what it
/// lacked of the clearance, so a step's length changes little). A path the warp cannot use (its
/// first leg never reached) stays as smoothed and moved.
pub fn smooth_and_retime(
    maze: &Maze,
    raw: &[[f64; 2]],
    smoothing: usize,
    legs: Option<&[crate::TimedLeg]>,
    speed_bound: f64,
    start_speed: f64,
    clearance: f64,
) -> Vec<[f64; 2]> {
    let points = unless_it_collides(maze, smooth(raw, smoothing), raw);
    let points = keep_clear(maze, &points, clearance);
    let Some(warped) =
        legs.and_then(|l| crate::retime_legs(maze, l, speed_bound, start_speed, &points))
    else {
        return points;
    };
    let again = smooth(&warped, smoothing);
    let out = if maze.first_collision(&again).is_some() {
        warped
    } else {
        again
    };
    keep_clear(maze, &out, clearance)
}

/// `points` with each point but the first (the robot's) that lies nearer an obstacle than
/// `keep` metres moved straight away from the nearest one, out to `keep` where the map allows
/// (up to three moves, each only if it gains clearance: in a passage narrower than `2 * keep`
/// a point settles between the walls), so that a path that slid along a wall (the shield's
/// doing: the model's steps that would cross one) keeps a clearance a tracker can use. The
/// direction is the clearance's gradient, by central differences of
/// [`Maze::obstacle_distance`]. Unchanged when the moved path would cross a wall where
/// `points` does not, or when `keep` is not positive.
///
/// ```
/// use stl_maze::Maze;
/// use stl_plan::keep_clear;
/// let maze = Maze::from_text("#####\n#...#\n#####", 10.0).unwrap(); // free: y in 10..20
/// let path = [[15.0, 15.0], [20.0, 10.5], [25.0, 15.0]];
/// let out = keep_clear(&maze, &path, 2.0);
/// assert_eq!(out[0], path[0]);
/// assert!((out[1][1] - 12.0).abs() < 1e-6 && (out[1][0] - 20.0).abs() < 1e-6);
/// assert_eq!(out[2], path[2]);
/// ```
pub fn keep_clear(maze: &Maze, points: &[[f64; 2]], keep: f64) -> Vec<[f64; 2]> {
    if keep.is_nan() || keep <= 0.0 {
        return points.to_vec();
    }
    let mut out = points.to_vec();
    let e = 0.05;
    let clearance = |p: [f64; 2]| maze.obstacle_distance(p);
    for p in out.iter_mut().skip(1) {
        for _ in 0..3 {
            let d = clearance(*p);
            if d >= keep || d <= 0.0 {
                break;
            }
            let gx = clearance([p[0] + e, p[1]]) - clearance([p[0] - e, p[1]]);
            let gy = clearance([p[0], p[1] + e]) - clearance([p[0], p[1] - e]);
            let g = gx.hypot(gy);
            if g < 1e-9 {
                break;
            }
            let q = [p[0] + gx / g * (keep - d), p[1] + gy / g * (keep - d)];
            if clearance(q) > d {
                *p = q;
            } else {
                break;
            }
        }
    }
    unless_it_collides(maze, out, points)
}

/// `changed`, unless it collides where `original` does not: then `original`.
fn unless_it_collides(maze: &Maze, changed: Vec<[f64; 2]>, original: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if maze.first_collision(&changed).is_some() && maze.first_collision(original).is_none() {
        original.to_vec()
    } else {
        changed
    }
}

/// `points` made at least `len` long, held at their last point (`start` when empty); with
/// `cut`, what lies past `len` is dropped (what re-timing left of an overrun: a path that missed
/// a visit). The learned generator's candidates and `eval generator --retime` use the same rule.
///
/// ```
/// use stl_plan::fit_to_length;
/// let p = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
/// assert_eq!(fit_to_length(p.clone(), 4, [9.0, 9.0], false), [p.clone(), vec![[2.0, 0.0]]].concat());
/// assert_eq!(fit_to_length(p.clone(), 2, [9.0, 9.0], false), p);
/// assert_eq!(fit_to_length(p.clone(), 2, [9.0, 9.0], true), p[..2].to_vec());
/// assert_eq!(fit_to_length(Vec::new(), 2, [9.0, 9.0], false), vec![[9.0, 9.0]; 2]);
/// ```
pub fn fit_to_length(
    mut points: Vec<[f64; 2]>,
    len: usize,
    start: [f64; 2],
    cut: bool,
) -> Vec<[f64; 2]> {
    let last = *points.last().unwrap_or(&start);
    if cut {
        points.truncate(len);
    }
    points.resize(len.max(points.len()), last);
    points
}

/// Centred moving average of half-width `w`, the start kept: near the start the half-width
/// shrinks to the steps there are before the point (so a path that sets off from rest is not
/// pulled ahead of itself: clipped there, the first step came out half again as long, past
/// the speed bound on a hurried start); near the end the windows are clipped.
pub fn smooth(points: &[[f64; 2]], w: usize) -> Vec<[f64; 2]> {
    if w == 0 || points.len() < 3 {
        return points.to_vec();
    }
    let n = points.len();
    let mut out: Vec<[f64; 2]> = (0..n)
        .map(|t| {
            let h = w.min(t);
            let (a, b) = (t - h, (t + h).min(n - 1));
            let k = (b - a + 1) as f64;
            let s = points[a..=b]
                .iter()
                .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
            [s[0] / k, s[1] / k]
        })
        .collect();
    out[0] = points[0];
    out
}
