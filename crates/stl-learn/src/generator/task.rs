//! What the generator is asked for, as plain data: sub-tasks with a region box, a kind and a
//! time window; and the hindsight sampler that makes such tasks out of offline trajectories.

use rand::Rng;
use serde::{Deserialize, Serialize};
use stl_maze::{Cell, CellRect, Maze};

use crate::error::LearnError;

/// Steps either side of a waypoint's scheduled step in its window ([`GenTask::with_waypoints`]):
/// the widest reach window of the hindsight tasks the model trained on
/// ([`HindsightConfig::reach_slack`] by default).
pub const WAYPOINT_SLACK: usize = 8;

/// What a sub-task asks of its region during its window.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GenSubTaskKind {
    /// Be in the region at some step of the window (aim for the scheduled time).
    Reach,
    /// Be in the region at every step of the window.
    Stay,
    /// Keep out of the region at every step of the window.
    Avoid,
    /// Keep inside the region (a corridor) at every step of the window.
    Until,
}

impl GenSubTaskKind {
    /// Every kind, in the order of the one-hot features.
    pub const ALL: [GenSubTaskKind; 4] = [
        GenSubTaskKind::Reach,
        GenSubTaskKind::Stay,
        GenSubTaskKind::Avoid,
        GenSubTaskKind::Until,
    ];

    /// Position in [`GenSubTaskKind::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether the sub-task has a target to go to (reach and stay).
    pub fn has_target(self) -> bool {
        matches!(self, GenSubTaskKind::Reach | GenSubTaskKind::Stay)
    }
}

/// One timed sub-task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenSubTask {
    /// Its kind.
    pub kind: GenSubTaskKind,
    /// Its region, in cells.
    pub rect: CellRect,
    /// Where to go in the region (world coordinates; the rectangle's centre for avoid).
    pub target: [f64; 2],
    /// First and last step of the window, `start <= end`.
    pub window: (usize, usize),
    /// The scheduled step (inside the window).
    pub time: usize,
}

impl GenSubTask {
    /// A reach of `cell`'s centre at exactly step `time` (the tests' sub-task).
    #[cfg(test)]
    pub(crate) fn reach_cell(maze: &Maze, cell: Cell, time: usize) -> Self {
        GenSubTask {
            kind: GenSubTaskKind::Reach,
            rect: CellRect::single(cell),
            target: maze.centre_of(cell),
            window: (time, time),
            time,
        }
    }

    /// The step a leg is over: a stay's last step, a reach's scheduled step.
    pub(crate) fn over(&self) -> usize {
        match self.kind {
            GenSubTaskKind::Stay => self.window.1,
            _ => self.time,
        }
    }

    /// Whether `points` (one per step from step 0) meet this sub-task on `maze`.
    pub fn met_by(&self, maze: &Maze, points: &[[f64; 2]]) -> bool {
        let inside = |t: usize| {
            points
                .get(t)
                .and_then(|p| maze.cell_of(*p))
                .is_some_and(|c| self.rect.contains(c))
        };
        let (a, b) = self.window;
        match self.kind {
            GenSubTaskKind::Reach => (a..=b).any(inside),
            GenSubTaskKind::Stay | GenSubTaskKind::Until => (a..=b).all(inside),
            GenSubTaskKind::Avoid => (a..=b).all(|t| t >= points.len() || !inside(t)),
        }
    }
}

/// A generation task: start, sub-tasks in a fixed order, and how many steps to generate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenTask {
    /// Start position (world coordinates).
    pub start: [f64; 2],
    /// The sub-tasks, sorted by [`GenTask::sort`].
    pub subtasks: Vec<GenSubTask>,
    /// Steps to generate (the trajectory has `steps + 1` points).
    pub steps: usize,
}

impl GenTask {
    /// The legs: its reach and stay sub-tasks (those with a target), in order of their
    /// scheduled step (then window start).
    pub fn legs(&self) -> Vec<&GenSubTask> {
        let mut legs: Vec<&GenSubTask> = self
            .subtasks
            .iter()
            .filter(|s| s.kind.has_target())
            .collect();
        legs.sort_by_key(|s| (s.time, s.window.0));
        legs
    }

    /// Puts the sub-tasks in the order the model was trained on: by window start, then kind.
    pub fn sort(&mut self) {
        self.subtasks
            .sort_by_key(|s| (s.window.0, s.kind, s.window.1, s.time));
    }

    /// What is left of the task for a trajectory restarted at step `base` from `start`, its
    /// steps counted from there: the legs scheduled at or after step `now` (a reach) or still
    /// open then (a stay), the avoid windows and corridors that reach `base`, every window and
    /// scheduled step moved `base` earlier (clipped at 0). Used to generate one leg at a time
    /// from a fresh context, so that the model never runs past the horizons it trained on.
    ///
    /// ```
    /// use stl_learn::GenTask;
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_maze::{Cell, CellRect};
    /// let reach = |time: usize| GenSubTask {
    ///     kind: GenSubTaskKind::Reach, rect: CellRect::single(Cell::new(0, 0)),
    ///     target: [6.0, 6.0], window: (time - 2, time + 2), time,
    /// };
    /// let task = GenTask { start: [6.0, 6.0], subtasks: vec![reach(10), reach(30)], steps: 32 };
    /// let rest = task.rebased(12, 16, [18.0, 6.0]);
    /// assert_eq!(rest.subtasks.len(), 1);
    /// assert_eq!((rest.subtasks[0].time, rest.subtasks[0].window, rest.steps), (18, (16, 20), 20));
    /// assert_eq!(rest.start, [18.0, 6.0]);
    /// ```
    pub fn rebased(&self, base: usize, now: usize, start: [f64; 2]) -> GenTask {
        let subtasks = self
            .subtasks
            .iter()
            .filter(|s| match s.kind {
                GenSubTaskKind::Reach | GenSubTaskKind::Stay => s.over() >= now,
                GenSubTaskKind::Avoid | GenSubTaskKind::Until => s.window.1 >= base,
            })
            .map(|s| GenSubTask {
                window: (s.window.0.saturating_sub(base), s.window.1 - base),
                time: s.time.saturating_sub(base),
                ..s.clone()
            })
            .collect();
        let mut task = GenTask {
            start,
            subtasks,
            steps: self.steps.saturating_sub(base),
        };
        task.sort();
        task
    }

    /// Whether `points` meet every sub-task.
    pub fn met_by(&self, maze: &Maze, points: &[[f64; 2]]) -> bool {
        self.subtasks.iter().all(|s| s.met_by(maze, points))
    }

    /// The task cut to its first `n` legs (reach and stay, in [`GenTask::legs`] order) and the
    /// avoid windows and corridors that open before the last of them is over; unchanged when it
    /// has at most `n` legs (or `n` is 0). What a chained rollout shows the model of the rest
    /// of a long task: it trained on tasks of at most [`HindsightConfig::max_keypoints`] legs.
    ///
    /// ```
    /// use stl_learn::GenTask;
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_maze::{Cell, CellRect};
    /// let sub = |kind, time: usize| GenSubTask {
    ///     kind, rect: CellRect::single(Cell::new(0, 0)),
    ///     target: [6.0, 6.0], window: (time - 2, time + 2), time,
    /// };
    /// let reach = |time| sub(GenSubTaskKind::Reach, time);
    /// let task = GenTask {
    ///     start: [6.0, 6.0],
    ///     subtasks: vec![reach(10), sub(GenSubTaskKind::Avoid, 15), reach(20), sub(GenSubTaskKind::Avoid, 35), reach(40)],
    ///     steps: 42,
    /// };
    /// let cut = task.first_legs(2);
    /// let times: Vec<usize> = cut.subtasks.iter().map(|s| s.time).collect();
    /// assert_eq!(times, [10, 15, 20]); // the avoid window opening at 33 is after the second leg
    /// assert_eq!(task.first_legs(3), task);
    /// ```
    pub fn first_legs(&self, n: usize) -> GenTask {
        let legs = self.legs();
        if n == 0 || legs.len() <= n {
            return self.clone();
        }
        let kept: Vec<&GenSubTask> = legs[..n].to_vec();
        let over = kept[n - 1].over();
        let subtasks = self
            .subtasks
            .iter()
            .filter(|s| {
                if s.kind.has_target() {
                    kept.iter().any(|k| std::ptr::eq(*k, *s))
                } else {
                    s.window.0 <= over
                }
            })
            .cloned()
            .collect();
        GenTask {
            subtasks,
            ..self.clone()
        }
    }

    /// The task with every leg that is scheduled to take more than `max_steps` steps split
    /// into pieces of at most that many: a reach of one cell is added at each split, on a
    /// shortest path of cells from the previous leg's target (or the start) to this leg's,
    /// at the step and the cell its share of the leg's time and path gives it, with a window
    /// of [`WAYPOINT_SLACK`] steps either side. The model trained on segments of at most
    /// [`HindsightConfig::max_steps`] steps; on a large map one leg can be scheduled over
    /// several hundred, and the waypoints keep each piece within what it saw (with
    /// [`crate::GeneratorModel::generate_chained`], which starts each piece afresh, also its
    /// step counts). The path keeps out of the avoid regions whose windows overlap the leg
    /// where it can. A leg behind a corridor (until) is left whole, and so is one whose path
    /// is not found; `max_steps` 0 changes nothing.
    ///
    /// ```
    /// use stl_learn::GenTask;
    /// use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    /// use stl_maze::{Cell, CellRect, Maze};
    /// let maze = Maze::from_text("#######\n#.....#\n#####.#\n#.....#\n#######", 10.0).unwrap();
    /// let goal = Cell::new(3, 1);
    /// let task = GenTask {
    ///     start: maze.centre_of(Cell::new(1, 1)),
    ///     subtasks: vec![GenSubTask {
    ///         kind: GenSubTaskKind::Reach, rect: CellRect::single(goal), target: maze.centre_of(goal),
    ///         window: (90, 100), time: 100,
    ///     }],
    ///     steps: 100,
    /// };
    /// // 10 cells in 100 steps, split in two: the waypoint is the path's 5th cell, at step 50.
    /// let split = task.with_waypoints(&maze, 60);
    /// assert_eq!(split.subtasks.len(), 2);
    /// let w = &split.subtasks[0];
    /// assert_eq!((w.rect, w.time, w.window), (CellRect::single(Cell::new(2, 5)), 50, (42, 58)));
    /// assert_eq!(task.with_waypoints(&maze, 100), task);
    /// ```
    pub fn with_waypoints(&self, maze: &Maze, max_steps: usize) -> GenTask {
        if max_steps == 0 {
            return self.clone();
        }
        let mut added = Vec::new();
        let (mut from, mut departs) = (self.start, 0usize);
        for leg in self.legs() {
            let span = leg.time.saturating_sub(departs);
            let pieces = span.div_ceil(max_steps);
            let cornered = self.subtasks.iter().any(|s| {
                s.kind == GenSubTaskKind::Until && s.window.1 >= departs && s.window.0 <= leg.time
            });
            if pieces > 1
                && !cornered
                && let Some(path) = self.leg_path(maze, from, leg.target, (departs, leg.time))
            {
                let cells = path.len() - 1;
                for j in 1..pieces {
                    let c = path[cells * j / pieces];
                    if c == path[0] || c == path[cells] || leg.rect.contains(c) {
                        continue;
                    }
                    let t = departs + span * j / pieces;
                    added.push(GenSubTask {
                        kind: GenSubTaskKind::Reach,
                        rect: CellRect::single(c),
                        target: maze.centre_of(c),
                        window: (t.saturating_sub(WAYPOINT_SLACK), t + WAYPOINT_SLACK),
                        time: t,
                    });
                }
            }
            from = leg.target;
            departs = leg.over();
        }
        let mut task = self.clone();
        task.subtasks.extend(added);
        task.sort();
        task
    }

    /// A shortest path of cells from `from` to `to` that keeps out of the avoid regions open
    /// during `span` where it can (over the plain map where it cannot).
    fn leg_path(
        &self,
        maze: &Maze,
        from: [f64; 2],
        to: [f64; 2],
        span: (usize, usize),
    ) -> Option<Vec<Cell>> {
        let (a, b) = (maze.cell_of(from)?, maze.cell_of(to)?);
        let mut avoiding = maze.clone();
        for s in self.subtasks.iter().filter(|s| {
            s.kind == GenSubTaskKind::Avoid && s.window.1 >= span.0 && s.window.0 <= span.1
        }) {
            for c in s.rect.cells().filter(|c| *c != a && *c != b) {
                let _ = avoiding.set_obstacle(c, true);
            }
        }
        [&avoiding, maze]
            .into_iter()
            .find_map(|m| m.bfs(a).ok()?.path_to(m, b))
    }

    /// Checks the task against `maze`: the start in a free cell, every box inside the map, every
    /// window ordered with its scheduled step inside it, every target finite.
    pub fn validate(&self, maze: &Maze) -> Result<(), LearnError> {
        let bad = |what: String| Err(LearnError::Task(what));
        match maze.cell_of(self.start) {
            None => return bad(format!("start {:?} lies outside the map", self.start)),
            Some(c) if maze.is_obstacle(c) => {
                return bad(format!("start {:?} lies in an obstacle cell", self.start));
            }
            Some(_) => {}
        }
        for (i, s) in self.subtasks.iter().enumerate() {
            let max = s.rect.max();
            if max.row >= maze.rows() || max.col >= maze.cols() {
                return bad(format!("sub-task {i}: its box reaches outside the map"));
            }
            if s.window.0 > s.window.1 {
                return bad(format!("sub-task {i}: empty window {:?}", s.window));
            }
            if s.kind != GenSubTaskKind::Avoid && !(s.window.0..=s.window.1).contains(&s.time) {
                return bad(format!(
                    "sub-task {i}: scheduled step {} outside its window {:?}",
                    s.time, s.window
                ));
            }
            if !(s.target[0].is_finite() && s.target[1].is_finite()) {
                return bad(format!("sub-task {i}: target is not finite"));
            }
        }
        Ok(())
    }
}

/// How hindsight tasks are cut from offline trajectories.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HindsightConfig {
    /// Shortest segment, in steps.
    pub min_steps: usize,
    /// Longest segment before an inserted stay, in steps.
    pub max_steps: usize,
    /// Largest number of keypoints (reach or stay sub-tasks) per segment.
    pub max_keypoints: usize,
    /// Reach windows extend up to this many steps either side of the visit.
    pub reach_slack: usize,
    /// Probability that one keypoint becomes a stay (the trajectory waits there).
    pub stay_probability: f64,
    /// Longest inserted stay, in steps.
    pub max_stay: usize,
    /// Probability of each of up to two avoid regions.
    pub avoid_probability: f64,
    /// Probability of a corridor (until) sub-task up to the first keypoint.
    pub until_probability: f64,
    /// Probability that the segment ends where the trajectory stands still (one of its goals),
    /// so that the model learns to arrive and stop, as the planner's last visit needs.
    #[serde(default)]
    pub stop_end_probability: f64,
    /// Range of the pace factor a segment is re-timed by before its sub-tasks are cut (the same
    /// path `pace` times as fast: 2 covers it in half the steps), drawn uniformly, so that one
    /// path appears at several paces and the scheduled times, not the map, say how fast to go.
    /// The default `(1, 1)` (no re-timing) is what the committed model was trained with, so that
    /// its command reproduces it; records from before re-timing read the same.
    #[serde(default = "no_pace")]
    pub pace: (f64, f64),
    /// Fastest step a re-timed segment may take, metres per step (a faster pace is cut back to
    /// it): the offline data's top cruise, so that re-timed paths stay within what both vehicles
    /// were observed to track.
    #[serde(default = "default_pace_speed_cap")]
    pub pace_speed_cap: f64,
}

fn no_pace() -> (f64, f64) {
    (1.0, 1.0)
}

fn default_pace_speed_cap() -> f64 {
    stl_dynamics::DatasetConfig::default().speed.1
}

impl Default for HindsightConfig {
    fn default() -> Self {
        HindsightConfig {
            min_steps: 24,
            max_steps: 160,
            max_keypoints: 3,
            reach_slack: 8,
            stay_probability: 0.35,
            max_stay: 40,
            avoid_probability: 0.5,
            until_probability: 0.15,
            stop_end_probability: 0.5,
            pace: no_pace(),
            pace_speed_cap: default_pace_speed_cap(),
        }
    }
}

fn cell(maze: &Maze, p: [f64; 2]) -> Option<Cell> {
    maze.cell_of(p)
}

/// A hindsight task and the trajectory that meets it: a random segment of `positions`, its
/// keypoints as reach regions (windows around the visit), possibly a stay inserted at one
/// keypoint (the trajectory waits there), avoid regions among nearby cells the segment never
/// entered, and possibly a corridor around its first part. `None` when the trajectory is too
/// short.
pub fn hindsight_task(
    maze: &Maze,
    positions: &[[f32; 2]],
    cfg: &HindsightConfig,
    rng: &mut impl Rng,
) -> Option<(GenTask, Vec<[f64; 2]>)> {
    let n = positions.len();
    if n < cfg.min_steps + 1 || cfg.min_steps < 4 {
        return None;
    }
    let mut seg = draw_segment(positions, cfg, rng);
    let len = seg.len() - 1;
    let mut keys = draw_keypoints(len, cfg, rng);
    let mut stay_at = None;
    if rng.random_bool(cfg.stay_probability) && cfg.max_stay >= 4 {
        let i = rng.random_range(0..keys.len());
        let h = rng.random_range(4..=cfg.max_stay);
        let p = seg[keys[i]];
        let at = keys[i];
        seg.splice(at + 1..at + 1, std::iter::repeat_n(p, h));
        for k in keys.iter_mut().skip(i + 1) {
            *k += h;
        }
        stay_at = Some((i, h));
    }
    let steps = seg.len() - 1;
    let mut subtasks = Vec::new();
    for (i, &t) in keys.iter().enumerate() {
        let c = cell(maze, seg[t])?;
        let target = maze.centre_of(c);
        let rect = CellRect::single(c);
        match stay_at {
            Some((j, h)) if j == i => subtasks.push(GenSubTask {
                kind: GenSubTaskKind::Stay,
                rect,
                target,
                window: (t, t + h),
                time: t,
            }),
            _ => {
                let a = t
                    .saturating_sub(rng.random_range(0..=cfg.reach_slack))
                    .max(1);
                let b = (t + rng.random_range(0..=cfg.reach_slack)).min(steps);
                subtasks.push(GenSubTask {
                    kind: GenSubTaskKind::Reach,
                    rect,
                    target,
                    window: (a, b),
                    time: t,
                });
            }
        }
    }
    let visited: Vec<Option<Cell>> = seg.iter().map(|p| cell(maze, *p)).collect();
    for _ in 0..2 {
        if !rng.random_bool(cfg.avoid_probability) {
            continue;
        }
        if let Some(s) = avoid_region(maze, &visited, steps, rng) {
            subtasks.push(s);
        }
    }
    if rng.random_bool(cfg.until_probability) {
        let end = keys[0];
        let cells: Vec<Cell> = visited[..=end].iter().flatten().copied().collect();
        let (r0, r1) = (
            cells.iter().map(|c| c.row).min()?,
            cells.iter().map(|c| c.row).max()?,
        );
        let (c0, c1) = (
            cells.iter().map(|c| c.col).min()?,
            cells.iter().map(|c| c.col).max()?,
        );
        let area = (r1 - r0 + 1) * (c1 - c0 + 1);
        if area * 2 <= maze.rows() * maze.cols() {
            let rect = CellRect::new(Cell::new(r0, c0), Cell::new(r1, c1))?;
            subtasks.push(GenSubTask {
                kind: GenSubTaskKind::Until,
                rect,
                target: rect_centre(maze, &rect),
                window: (0, end),
                time: end,
            });
        }
    }
    let mut task = GenTask {
        start: seg[0],
        subtasks,
        steps,
    };
    task.sort();
    Some((task, seg))
}

/// A segment of `positions` (at least `cfg.min_steps` long, more than 4), re-timed to a pace
/// drawn from `cfg.pace` (never stretched past `cfg.max_steps`); with
/// `cfg.stop_end_probability`, one that ends where the trajectory stands (almost) still.
fn draw_segment(
    positions: &[[f32; 2]],
    cfg: &HindsightConfig,
    rng: &mut impl Rng,
) -> Vec<[f64; 2]> {
    let n = positions.len();
    let len = rng.random_range(cfg.min_steps..=cfg.max_steps.max(cfg.min_steps).min(n - 1));
    let mut s0 = rng.random_range(0..=n - 1 - len);
    if rng.random_bool(cfg.stop_end_probability.clamp(0.0, 1.0)) {
        // End at a step where the trajectory stands (almost) still, at least `len` in.
        let still = |i: usize| {
            let (a, b) = (positions[i - 1], positions[i]);
            (a[0] - b[0]).hypot(a[1] - b[1]) < 0.25
        };
        let ends: Vec<usize> = (len..n).filter(|&i| still(i)).collect();
        if !ends.is_empty() {
            s0 = ends[rng.random_range(0..ends.len())] - len;
        }
    }
    let seg: Vec<[f64; 2]> = positions[s0..=s0 + len]
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let (lo, hi) = cfg.pace;
    let pace = if lo < hi {
        rng.random_range(lo..=hi)
    } else {
        lo
    };
    // A slower pace may not stretch the segment past the longest one.
    let pace = pace.max(len as f64 / cfg.max_steps.max(1) as f64);
    repace(&seg, pace, cfg.pace_speed_cap, cfg.min_steps)
}

/// The keypoint steps of a segment of `len` steps, in order: the end, plus up to
/// `cfg.max_keypoints - 1` earlier ones at least 4 steps from either end and from each other.
fn draw_keypoints(len: usize, cfg: &HindsightConfig, rng: &mut impl Rng) -> Vec<usize> {
    let mut keys = vec![len];
    for _ in 1..cfg.max_keypoints.max(1) {
        if len >= 12 && rng.random_bool(0.6) {
            let t = rng.random_range(4..=len - 4);
            if keys.iter().all(|k| k.abs_diff(t) >= 4) {
                keys.push(t);
            }
        }
    }
    keys.sort_unstable();
    keys
}

/// `path` (one point per step) covered `pace` times as fast, by linear interpolation along its
/// steps: point `t` of the result is the path at step `t * pace`. The pace is cut back so that
/// no step is longer than `max_step` (when the path already has a longer step, no faster than
/// it is) and so that at least `min_steps` steps remain; a pace that is not positive and finite
/// leaves the path as it is. The last point is always the path's last point.
pub fn repace(path: &[[f64; 2]], pace: f64, max_step: f64, min_steps: usize) -> Vec<[f64; 2]> {
    let n = path.len();
    if n < 2 || !(pace.is_finite() && pace > 0.0) {
        return path.to_vec();
    }
    let longest = stl_dynamics::longest_step(path);
    let mut pace = pace;
    if longest > 0.0 && pace > 1.0 && longest * pace > max_step {
        pace = (max_step / longest).max(1.0);
    }
    let len = (n - 1) as f64;
    if min_steps > 0 && len / pace < min_steps as f64 {
        pace = pace.min(len / min_steps as f64);
    }
    if (pace - 1.0).abs() < 1e-9 {
        return path.to_vec();
    }
    let steps = (len / pace).round().max(1.0) as usize;
    (0..=steps)
        .map(|t| stl_dynamics::point_at_step(path, (t as f64 * len / steps as f64).min(len)))
        .collect()
}

/// The world centre of a rectangle of cells.
pub fn rect_centre(maze: &Maze, r: &CellRect) -> [f64; 2] {
    let (a, b) = (maze.centre_of(r.min()), maze.centre_of(r.max()));
    [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]
}

/// A free 1x1 or 2x2 box near the segment that it never entered during a random window.
fn avoid_region(
    maze: &Maze,
    visited: &[Option<Cell>],
    steps: usize,
    rng: &mut impl Rng,
) -> Option<GenSubTask> {
    for _ in 0..12 {
        let near = visited[rng.random_range(0..visited.len())]?;
        let r = (near.row as i64 + rng.random_range(-2..=2)).clamp(0, maze.rows() as i64 - 1);
        let c = (near.col as i64 + rng.random_range(-2..=2)).clamp(0, maze.cols() as i64 - 1);
        let min = Cell::new(r as usize, c as usize);
        let big = rng.random_bool(0.3) && min.row + 1 < maze.rows() && min.col + 1 < maze.cols();
        let max = if big {
            Cell::new(min.row + 1, min.col + 1)
        } else {
            min
        };
        let rect = CellRect::new(min, max)?;
        if rect.cells().any(|c| maze.is_obstacle(c)) {
            continue;
        }
        let (a, b) = if rng.random_bool(0.5) {
            (0, steps)
        } else {
            let a = rng.random_range(0..steps / 2);
            (a, rng.random_range(a + steps / 4..=steps))
        };
        if visited[a..=b].iter().flatten().any(|c| rect.contains(*c)) {
            continue;
        }
        return Some(GenSubTask {
            kind: GenSubTaskKind::Avoid,
            rect,
            target: rect_centre(maze, &rect),
            window: (a, b),
            time: a,
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn open() -> Maze {
        Maze::from_text("#######\n#.....#\n#.....#\n#.....#\n#######", 12.0).unwrap()
    }

    /// Back and forth along the middle row of [`open`], 1 m per step.
    fn back_and_forth() -> Vec<[f32; 2]> {
        (0..200)
            .map(|t| {
                let u = (t % 96) as f32;
                let x = if u < 48.0 { 18.0 + u } else { 114.0 - u };
                [x, 30.0]
            })
            .collect()
    }

    #[test]
    fn hindsight_tasks_are_met_by_their_own_trajectory() {
        let maze = open();
        let path = back_and_forth();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut kinds = std::collections::BTreeSet::new();
        for _ in 0..200 {
            let (task, seg) =
                hindsight_task(&maze, &path, &HindsightConfig::default(), &mut rng).unwrap();
            assert_eq!(seg.len(), task.steps + 1);
            assert_eq!(task.start, seg[0]);
            assert!(task.met_by(&maze, &seg), "{task:?}");
            kinds.extend(task.subtasks.iter().map(|s| s.kind));
            let starts: Vec<usize> = task.subtasks.iter().map(|s| s.window.0).collect();
            assert!(starts.windows(2).all(|w| w[0] <= w[1]));
        }
        assert_eq!(kinds.len(), 4, "every kind appears: {kinds:?}");
    }

    #[test]
    fn retiming_keeps_the_path_and_scales_the_steps() {
        // 0, 1, ..., 12 m along x: 12 steps of 1 m.
        let path: Vec<[f64; 2]> = (0..=12).map(|i| [f64::from(i), 5.0]).collect();
        // Twice as fast: 6 steps of 2 m, the same end.
        let fast = repace(&path, 2.0, 3.0, 4);
        assert_eq!(fast.len(), 7);
        assert!(
            fast.iter()
                .enumerate()
                .all(|(t, p)| (p[0] - 2.0 * t as f64).abs() < 1e-12)
        );
        // Half as fast: 24 steps of 0.5 m.
        let slow = repace(&path, 0.5, 3.0, 4);
        assert_eq!(slow.len(), 25);
        assert!((slow[3][0] - 1.5).abs() < 1e-12 && slow[24] == [12.0, 5.0]);
        // The speed cap (3 m per step) cuts a pace of 4 back to 3.
        let capped = repace(&path, 4.0, 3.0, 2);
        assert_eq!(capped.len(), 5);
        // At least min_steps remain: a pace of 4 with 6 steps asked gives 6 of 2 m.
        assert_eq!(repace(&path, 4.0, 10.0, 6).len(), 7);
        // Bad paces leave the path alone; a still path stays still.
        assert_eq!(repace(&path, f64::NAN, 3.0, 4), path);
        assert_eq!(repace(&path, -1.0, 3.0, 4), path);
        let still = vec![[1.0, 1.0]; 9];
        assert!(repace(&still, 2.0, 3.0, 2).iter().all(|p| *p == [1.0, 1.0]));
    }

    #[test]
    fn re_timed_tasks_span_the_pace_range() {
        let maze = open();
        let path = back_and_forth();
        let cfg = HindsightConfig {
            stay_probability: 0.0,
            pace: (0.6, 1.8),
            ..HindsightConfig::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut speeds = Vec::new();
        for _ in 0..200 {
            let (task, seg) = hindsight_task(&maze, &path, &cfg, &mut rng).unwrap();
            assert!(task.met_by(&maze, &seg));
            let v = (seg[1][0] - seg[0][0]).abs();
            assert!(v <= cfg.pace_speed_cap + 1e-9, "{v}");
            speeds.push(v);
        }
        // The source moves 1 m per step; re-timed segments go at 0.6 to 1.8 m per step.
        let (lo, hi) = speeds
            .iter()
            .fold((f64::MAX, 0f64), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(lo < 0.8 && hi > 1.5, "{lo} .. {hi}");
    }

    fn reach(maze: &Maze, c: Cell, time: usize) -> GenSubTask {
        GenSubTask {
            kind: GenSubTaskKind::Reach,
            rect: CellRect::single(c),
            target: maze.centre_of(c),
            window: (time - 4, time + 4),
            time,
        }
    }

    #[test]
    fn long_legs_get_waypoints_on_a_shortest_path_around_open_avoid_regions() {
        // Two ways from the left end of the top row to the right end: along the top row
        // (6 cells) or down and back up (10 cells).
        let maze = Maze::from_text(
            "#########\n#.......#\n#.#####.#\n#.......#\n#########",
            10.0,
        )
        .unwrap();
        let (a, b) = (Cell::new(1, 1), Cell::new(1, 7));
        let task = GenTask {
            start: maze.centre_of(a),
            subtasks: vec![reach(&maze, b, 90)],
            steps: 90,
        };
        // Three pieces of 30 steps: the top row's 2nd and 4th cells, at steps 30 and 60.
        let split = task.with_waypoints(&maze, 30);
        let got: Vec<(Cell, usize, (usize, usize))> = split
            .subtasks
            .iter()
            .map(|s| (s.rect.min(), s.time, s.window))
            .collect();
        assert_eq!(
            got,
            [
                (Cell::new(1, 3), 30, (22, 38)),
                (Cell::new(1, 5), 60, (52, 68)),
                (b, 90, (86, 94))
            ]
        );
        // An avoid region on the top row, open during the leg: the waypoints go round it.
        let avoid = GenSubTask {
            kind: GenSubTaskKind::Avoid,
            rect: CellRect::single(Cell::new(1, 4)),
            target: maze.centre_of(Cell::new(1, 4)),
            window: (0, 90),
            time: 0,
        };
        let mut around = task.clone();
        around.subtasks.push(avoid.clone());
        let split = around.with_waypoints(&maze, 30);
        let cells: Vec<Cell> = split
            .subtasks
            .iter()
            .filter(|s| s.kind == GenSubTaskKind::Reach && s.rect.min() != b)
            .map(|s| s.rect.min())
            .collect();
        // 10 cells down and round: the 3rd and the 6th.
        assert_eq!(cells, [Cell::new(3, 2), Cell::new(3, 5)]);
        // Opening after the leg, it does not count.
        let mut closed = task.clone();
        closed.subtasks.push(GenSubTask {
            window: (91, 95),
            time: 91,
            ..avoid
        });
        let split = closed.with_waypoints(&maze, 30);
        assert!(
            split
                .subtasks
                .iter()
                .any(|s| s.rect.min() == Cell::new(1, 3))
        );
        // A leg behind a corridor stays whole; so does every leg with a long enough limit, or 0.
        let mut corridor = task.clone();
        corridor.subtasks.push(GenSubTask {
            kind: GenSubTaskKind::Until,
            rect: CellRect::new(Cell::new(1, 1), Cell::new(1, 7)).unwrap(),
            target: maze.centre_of(Cell::new(1, 4)),
            window: (0, 89),
            time: 89,
        });
        corridor.sort();
        assert_eq!(corridor.with_waypoints(&maze, 30), corridor);
        assert_eq!(task.with_waypoints(&maze, 90), task);
        assert_eq!(task.with_waypoints(&maze, 0), task);
    }

    #[test]
    fn waypoints_keep_every_sub_task_and_sit_inside_their_legs() {
        let maze = open();
        let path = back_and_forth();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut split_some = 0;
        for _ in 0..200 {
            let (task, seg) =
                hindsight_task(&maze, &path, &HindsightConfig::default(), &mut rng).unwrap();
            let split = task.with_waypoints(&maze, 20);
            for s in &task.subtasks {
                assert!(split.subtasks.contains(s), "{s:?} lost");
            }
            let added: Vec<&GenSubTask> = split
                .subtasks
                .iter()
                .filter(|s| !task.subtasks.contains(s))
                .collect();
            split_some += usize::from(!added.is_empty());
            let legs = task.legs();
            for w in added {
                assert_eq!(w.kind, GenSubTaskKind::Reach);
                assert_eq!(w.rect.min(), w.rect.max());
                assert!(maze.is_free(w.rect.min()));
                assert!(w.window.0 <= w.time && w.time <= w.window.1);
                // Strictly between the leg it splits and the one before.
                let next = legs
                    .iter()
                    .find(|l| l.time > w.time)
                    .expect("a leg after it");
                assert!(legs.iter().all(|l| l.time != w.time));
                assert!(w.time < next.time);
            }
            // The task's own trajectory still meets every original sub-task.
            assert!(task.met_by(&maze, &seg));
            let starts: Vec<usize> = split.subtasks.iter().map(|s| s.window.0).collect();
            assert!(starts.windows(2).all(|w| w[0] <= w[1]));
        }
        assert!(split_some > 20, "{split_some}");
    }

    #[test]
    fn the_first_legs_keep_the_constraints_that_open_before_they_end() {
        let maze = open();
        let (a, b, c) = (Cell::new(1, 1), Cell::new(3, 5), Cell::new(1, 5));
        let stay = GenSubTask {
            kind: GenSubTaskKind::Stay,
            window: (20, 30),
            ..reach(&maze, b, 20)
        };
        let avoid = |open: usize| GenSubTask {
            kind: GenSubTaskKind::Avoid,
            rect: CellRect::single(Cell::new(2, 3)),
            target: maze.centre_of(Cell::new(2, 3)),
            window: (open, open + 5),
            time: open,
        };
        let mut task = GenTask {
            start: maze.centre_of(Cell::new(2, 1)),
            subtasks: vec![
                reach(&maze, a, 10),
                stay,
                avoid(28),
                avoid(31),
                reach(&maze, c, 50),
            ],
            steps: 50,
        };
        task.sort();
        // Two legs end when the stay does (30): the avoid window opening at 28 is kept, not 31's.
        let cut = task.first_legs(2);
        let opens: Vec<(GenSubTaskKind, usize)> =
            cut.subtasks.iter().map(|s| (s.kind, s.window.0)).collect();
        assert_eq!(
            opens,
            [
                (GenSubTaskKind::Reach, 6),
                (GenSubTaskKind::Stay, 20),
                (GenSubTaskKind::Avoid, 28)
            ]
        );
        assert_eq!((cut.start, cut.steps), (task.start, task.steps));
        assert_eq!(task.first_legs(1).legs().len(), 1);
        assert_eq!(task.first_legs(3), task);
        assert_eq!(task.first_legs(0), task);
    }

    #[test]
    fn subtask_checks() {
        let maze = open();
        let c = Cell::new(1, 1);
        let s = |kind| GenSubTask {
            kind,
            rect: CellRect::single(c),
            target: maze.centre_of(c),
            window: (1, 2),
            time: 1,
        };
        let inside = maze.centre_of(c);
        let out = maze.centre_of(Cell::new(3, 5));
        let pts = [out, inside, out];
        assert!(s(GenSubTaskKind::Reach).met_by(&maze, &pts));
        assert!(!s(GenSubTaskKind::Stay).met_by(&maze, &pts));
        assert!(!s(GenSubTaskKind::Avoid).met_by(&maze, &pts));
        assert!(s(GenSubTaskKind::Avoid).met_by(&maze, &[out, out, out]));
        assert!(!s(GenSubTaskKind::Reach).met_by(&maze, &[out, out, out]));
    }

    #[test]
    fn bad_tasks_are_typed_errors() {
        let maze = open();
        let c = Cell::new(1, 1);
        let good = GenTask {
            start: maze.centre_of(Cell::new(2, 2)),
            subtasks: vec![GenSubTask {
                kind: GenSubTaskKind::Reach,
                rect: CellRect::single(c),
                target: maze.centre_of(c),
                window: (5, 9),
                time: 7,
            }],
            steps: 9,
        };
        assert!(good.validate(&maze).is_ok());
        let msg = |t: GenTask| t.validate(&maze).unwrap_err().to_string();
        let mut t = good.clone();
        t.start = [-1.0, 5.0];
        assert!(msg(t).contains("outside the map"));
        let mut t = good.clone();
        t.start = [f64::NAN, 5.0];
        assert!(msg(t).contains("outside the map"));
        let mut t = good.clone();
        t.start = maze.centre_of(Cell::new(0, 0));
        assert!(msg(t).contains("obstacle"));
        let mut t = good.clone();
        t.subtasks[0].window = (9, 5);
        assert!(msg(t).contains("empty window"));
        let mut t = good.clone();
        t.subtasks[0].time = 12;
        assert!(msg(t).contains("outside its window"));
        let mut t = good.clone();
        t.subtasks[0].rect = CellRect::single(Cell::new(9, 1));
        assert!(msg(t).contains("outside the map"));
    }
}
