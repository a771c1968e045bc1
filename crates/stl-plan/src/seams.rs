//! The planner's seams for travel-time estimates and trajectory generation, with the plain
//! implementations (BFS over a nominal speed, and a geometric generator). The learned ones of
//! `stl-learn` plug in here.

use serde::{Deserialize, Serialize};
use stl_core::Interval;

use crate::error::GenerationError;
use stl_dynamics::{SpeedProfile, follow_polyline_from};
use stl_maze::{Cell, Maze};

/// A leg's duration in steps as a range: `fast`, the least a schedule may give it (what the
/// vehicle does at the speed bound), and `typical`, what it takes when nothing hurries it.
/// Never empty: `fast <= typical`, both non-negative.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegTime {
    fast: f64,
    typical: f64,
}

impl LegTime {
    /// The range between two durations, in either order (negative or NaN values count as 0).
    ///
    /// ```
    /// use stl_plan::LegTime;
    /// let t = LegTime::new(12.0, 8.0);
    /// assert_eq!((t.fast(), t.typical()), (8.0, 12.0));
    /// ```
    pub fn new(a: f64, b: f64) -> Self {
        let (a, b) = (a.max(0.0), b.max(0.0));
        LegTime {
            fast: a.min(b),
            typical: a.max(b),
        }
    }

    /// One duration, fast and typical alike.
    pub fn exact(steps: f64) -> Self {
        Self::new(steps, steps)
    }

    /// The least duration.
    pub fn fast(&self) -> f64 {
        self.fast
    }

    /// The unhurried duration.
    pub fn typical(&self) -> f64 {
        self.typical
    }
}

/// Estimates travel times in steps, for scheduling.
pub trait TravelTime: Send + Sync {
    /// A short name for logs and tables.
    fn name(&self) -> &'static str;

    /// Estimated (typical) steps for each `(from, to)` pair on `maze`; `None` when unreachable.
    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>>;

    /// Each pair's duration as a range `[fast, typical]`, where `fast` may assume legs at up to
    /// `speed_bound` metres per step. The default knows one duration: [`TravelTime::estimate`]
    /// as both ends.
    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        speed_bound: f64,
    ) -> Vec<Option<LegTime>> {
        let _ = speed_bound;
        self.estimate(maze, pairs)
            .into_iter()
            .map(|e| e.map(LegTime::exact))
            .collect()
    }
}

/// A shared estimator (one model serving many planners, e.g. across benchmark threads).
impl<T: TravelTime + ?Sized> TravelTime for std::sync::Arc<T> {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        (**self).estimate(maze, pairs)
    }

    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        speed_bound: f64,
    ) -> Vec<Option<LegTime>> {
        (**self).estimate_range(maze, pairs, speed_bound)
    }
}

/// BFS path length over a nominal speed, plus the time to speed up and slow down. Its fast
/// time is the same path at the speed bound: a trapezoidal profile (accelerate, cruise at the
/// bound, brake), or a triangular one on legs too short to reach the bound.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BfsTravelTime {
    /// The nominal motion (cruise speed, acceleration), in metres per step.
    pub profile: SpeedProfile,
}

/// The BFS cell path's length in metres from `from` to `to` through cell centres.
pub fn bfs_path_length(maze: &Maze, from: [f64; 2], to: [f64; 2]) -> Option<f64> {
    bfs_path_lengths(maze, &[(from, to)])[0]
}

/// [`bfs_path_length`] of every pair, with one BFS per distinct start cell.
pub fn bfs_path_lengths(maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
    per_pair_bfs(maze, pairs, |reach, (from, a), (to, b)| {
        let d = reach.distance(b)? as f64;
        let (ca, cb) = (maze.centre_of(a), maze.centre_of(b));
        let off = |p: [f64; 2], c: [f64; 2]| (p[0] - c[0]).hypot(p[1] - c[1]);
        if a == b {
            return Some(off(from, to));
        }
        Some(d * maze.cell_size() + off(from, ca) + off(to, cb))
    })
}

/// `f` of every pair whose points lie in the map, given the BFS from the first point's cell and
/// both points with their cells; one BFS per distinct start cell, `None` where a point lies
/// outside the map or its cell is blocked.
fn per_pair_bfs<T>(
    maze: &Maze,
    pairs: &[([f64; 2], [f64; 2])],
    mut f: impl FnMut(&stl_maze::Reachability, ([f64; 2], Cell), ([f64; 2], Cell)) -> Option<T>,
) -> Vec<Option<T>> {
    let mut searches: std::collections::HashMap<Cell, Option<stl_maze::Reachability>> =
        std::collections::HashMap::new();
    pairs
        .iter()
        .map(|&(from, to)| {
            let (a, b) = (maze.cell_of(from)?, maze.cell_of(to)?);
            let reach = searches.entry(a).or_insert_with(|| maze.bfs(a).ok());
            f(reach.as_ref()?, (from, a), (to, b))
        })
        .collect()
}

impl TravelTime for BfsTravelTime {
    fn name(&self) -> &'static str {
        "bfs"
    }

    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        let p = &self.profile;
        bfs_path_lengths(maze, pairs)
            .into_iter()
            .map(|len| {
                let len = len?;
                if len < 1e-9 {
                    return Some(0.0);
                }
                // Cruise time plus the ramps (speeding up and braking cost cruise/accel steps).
                Some(len / p.cruise + p.cruise / p.accel)
            })
            .collect()
    }

    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        speed_bound: f64,
    ) -> Vec<Option<LegTime>> {
        let accel = self.profile.accel.max(1e-6);
        let top = if speed_bound.is_finite() {
            speed_bound.max(self.profile.cruise)
        } else {
            self.profile.cruise
        };
        bfs_path_lengths(maze, pairs)
            .into_iter()
            .zip(self.estimate(maze, pairs))
            .map(|(len, typical)| {
                let (len, typical) = (len?, typical?);
                let fast = if len < top * top / accel {
                    2.0 * (len / accel).sqrt()
                } else {
                    len / top + top / accel
                };
                Some(LegTime::new(fast.min(typical), typical))
            })
            .collect()
    }
}

/// The steps the [`GeometricGenerator`] takes for each pair on the open map (its BFS cell path,
/// shortcut, sampled with its speed profile): the planner's own legs, so that a schedule made
/// with these estimates is one the generator can keep. Avoid regions and corridors, which the
/// generator also routes around, are not known to a travel estimate and can make real legs
/// longer; the repair rounds then use the real durations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GeometricTravelTime {
    /// The generator whose legs are estimated.
    pub generator: GeometricGenerator,
}

impl TravelTime for GeometricTravelTime {
    fn name(&self) -> &'static str {
        "geometric"
    }

    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        per_pair_bfs(maze, pairs, |reach, (from, _), (to, b)| {
            let path = reach.path_to(maze, b)?;
            let leg = self
                .generator
                .leg(maze, from, &path, to, &self.generator.profile, 0.0);
            Some(leg.len().saturating_sub(1) as f64)
        })
    }

    fn estimate_range(
        &self,
        maze: &Maze,
        pairs: &[([f64; 2], [f64; 2])],
        speed_bound: f64,
    ) -> Vec<Option<LegTime>> {
        let g = &self.generator;
        let fast = if speed_bound.is_finite() {
            g.profile_at(g.profile.cruise.max(speed_bound))
        } else {
            g.profile
        };
        per_pair_bfs(maze, pairs, |reach, (from, _), (to, b)| {
            let path = reach.path_to(maze, b)?;
            let steps =
                |p: &SpeedProfile| g.leg(maze, from, &path, to, p, 0.0).len().saturating_sub(1);
            Some(LegTime::new(steps(&fast) as f64, steps(&g.profile) as f64))
        })
    }
}

/// One scheduled sub-task that the trajectory must visit, in the order of the schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Visit {
    /// The sub-task's id in the decomposition.
    pub task: usize,
    /// The visit's number among the decomposition's visits (its key in
    /// [`crate::TravelOverrides`]; the schedule's order may differ).
    pub key: usize,
    /// The region.
    pub region: String,
    /// Where to go in it (a cell centre).
    pub target: [f64; 2],
    /// Anchor (witness) time of the sub-task's `F`.
    pub anchor: usize,
    /// The latest arrival the schedule allows.
    pub arrive_by: usize,
    /// When to leave.
    pub depart: usize,
    /// For `in(R) U ...`: the leg must stay inside this region (and the target's).
    pub corridor: Option<String>,
}

/// A region to keep out of during a window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvoidWindow {
    /// The region.
    pub region: String,
    /// Absolute steps.
    pub window: Interval,
}

/// What a generator is asked for.
#[derive(Clone, Debug)]
pub struct GenerationRequest<'a> {
    /// The map.
    pub maze: &'a Maze,
    /// Start position.
    pub start: [f64; 2],
    /// The robot's velocity at the start, metres per step (zero: at rest).
    pub start_velocity: [f64; 2],
    /// Visits in order.
    pub visits: &'a [Visit],
    /// Regions to keep out of.
    pub avoid: &'a [AvoidWindow],
    /// The trajectory must have at least `horizon + 1` points.
    pub horizon: usize,
    /// The fastest cruise a leg may use to keep its schedule, metres per step
    /// ([`crate::PlannerConfig::speed_bound`]).
    pub speed_bound: f64,
    /// How many times the planner has asked before for this same request (0 the first; a
    /// request repaired with real leg durations starts again at 0): a generator that samples
    /// ([`TrajectoryGenerator::resamples`]) draws other candidates for another draw, so
    /// that asking again is not asking for the same.
    pub draw: usize,
    /// When the planner stops waiting for this generator ([`crate::PlannerConfig::time_budget`]):
    /// a generator that takes long should give up by then
    /// ([`crate::GenerationError::TimeBudgetSpent`]); `None`, no limit.
    pub deadline: Option<std::time::Instant>,
}

impl GenerationRequest<'_> {
    /// The robot's speed along `path`'s first heading (towards its first point a metre or more
    /// from the start), metres per step: its velocity's component there, 0 where it points
    /// away (the geometric generator enters its first leg at it). A path that turns back from the
    /// way the robot moves sets off from rest, not at the robot's speed (a replan from a
    /// moving robot that turns back).
    ///
    /// ```
    /// # let maze = stl_maze::Maze::from_text("...", 10.0).unwrap();
    /// let req = stl_plan::GenerationRequest {
    ///     maze: &maze, start: [5.0, 5.0], start_velocity: [2.0, 0.0], visits: &[], avoid: &[],
    ///     horizon: 10, speed_bound: 3.0, draw: 0, deadline: None,
    /// };
    /// let ahead = [[5.0, 5.0], [6.5, 5.0], [8.0, 5.0]];
    /// let back = [[5.0, 5.0], [4.0, 5.0], [3.0, 5.0]];
    /// assert_eq!(req.start_speed_along(&ahead), 2.0);
    /// assert_eq!(req.start_speed_along(&back), 0.0);
    /// ```
    pub fn start_speed_along(&self, path: &[[f64; 2]]) -> f64 {
        speed_along(self.start_velocity, path)
    }
}

/// The part of `velocity` (metres per step) along `path`'s first heading (towards its first
/// point a metre or more from the start, else its last), never below 0.
pub(crate) fn speed_along([vx, vy]: [f64; 2], path: &[[f64; 2]]) -> f64 {
    let Some(&from) = path.first() else {
        return 0.0;
    };
    let heading = path
        .iter()
        .map(|p| [p[0] - from[0], p[1] - from[1]])
        .find(|d| d[0].hypot(d[1]) >= 1.0)
        .or_else(|| path.last().map(|p| [p[0] - from[0], p[1] - from[1]]));
    match heading {
        Some([dx, dy]) if dx.hypot(dy) > 1e-9 && vx.is_finite() && vy.is_finite() => {
            ((vx * dx + vy * dy) / dx.hypot(dy)).max(0.0)
        }
        _ => 0.0,
    }
}

/// A generated nominal trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Generated {
    /// One position per step.
    pub points: Vec<[f64; 2]>,
    /// For each visit, in order, the step the trajectory arrives for it (the geometric
    /// generator: at its target; the learned one: entering its region after the visit
    /// before), or the trajectory's length when it never does. The planner learns a late
    /// leg's real duration from it and schedules again.
    pub arrivals: Vec<usize>,
}

/// Produces the nominal trajectory for a schedule.
pub trait TrajectoryGenerator: Send + Sync {
    /// A short name for logs and tables.
    fn name(&self) -> &'static str;

    /// The trajectory, or why none could be made.
    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError>;

    /// Several candidate trajectories for the planner to check, best guess first (one by
    /// default: [`TrajectoryGenerator::generate`]'s).
    fn candidates(
        &self,
        request: &GenerationRequest<'_>,
    ) -> Result<Vec<Generated>, GenerationError> {
        Ok(vec![self.generate(request)?])
    }

    /// Whether another [`GenerationRequest::draw`] at the same request can give other
    /// candidates (a sampling generator); the planner then spends
    /// [`crate::PlannerConfig::resample_rounds`] on it when none passes. False by default.
    fn resamples(&self) -> bool {
        false
    }
}

/// A shared generator (one model serving many planners).
impl<T: TrajectoryGenerator + ?Sized> TrajectoryGenerator for std::sync::Arc<T> {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        (**self).generate(request)
    }

    fn candidates(
        &self,
        request: &GenerationRequest<'_>,
    ) -> Result<Vec<Generated>, GenerationError> {
        (**self).candidates(request)
    }

    fn resamples(&self) -> bool {
        (**self).resamples()
    }
}

/// BFS cell paths between the scheduled targets, shortcut where the straight line keeps a
/// margin from the walls, sampled with a speed profile, holding at each target until its departure time;
/// avoid regions block the legs that overlap their windows, and an until's corridor confines
/// its leg. A leg runs at the nominal profile when that arrives by the scheduled step, and
/// otherwise at the slowest cruise up to the request's speed bound that does (the corner speed
/// scaled alike), so the schedule sets the pace, not one fixed cruise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeometricGenerator {
    /// Nominal motion.
    pub profile: SpeedProfile,
    /// How far a shortcut keeps from the walls, as a fraction of the cell size.
    pub shortcut_margin_cells: f64,
}

impl Default for GeometricGenerator {
    fn default() -> Self {
        GeometricGenerator {
            profile: SpeedProfile::default(),
            shortcut_margin_cells: 0.3,
        }
    }
}

/// The longest straight shortcut the geometric generator looks for, in cells.
const MAX_SHORTCUT_CELLS: f64 = 24.0;

/// How a leg is timed: the steps the schedule gives it, the fastest cruise it may use and the
/// speed it starts at.
#[derive(Clone, Copy, Debug)]
struct LegTiming {
    budget: usize,
    speed_bound: f64,
    entry_speed: f64,
}

/// Whether cell `c` belongs to the region called `region` (false for an unknown name).
pub(crate) fn rect_contains(maze: &Maze, region: &str, c: Cell) -> bool {
    maze.region(region).is_some_and(|r| r.rect.contains(c))
}

impl GeometricGenerator {
    /// The map as this leg sees it: obstacles, plus active avoid regions, or everything outside
    /// the corridor.
    fn leg_map(
        &self,
        maze: &Maze,
        visit: &Visit,
        avoid: &[AvoidWindow],
        span: (usize, usize),
        from: Cell,
    ) -> Maze {
        let mut m = maze.clone();
        m.clear_regions();
        let active: Vec<&AvoidWindow> = avoid
            .iter()
            .filter(|a| a.window.start() <= span.1 && a.window.end() >= span.0)
            .collect();
        // Nothing to block: the map itself (no scan over its cells).
        if active.is_empty() && visit.corridor.is_none() {
            return m;
        }
        let goal = maze.cell_of(visit.target);
        for c in maze.cells() {
            if maze.is_obstacle(c) || Some(c) == goal || c == from {
                continue;
            }
            let blocked_by_avoid = active.iter().any(|a| rect_contains(maze, &a.region, c));
            let outside_corridor = visit.corridor.as_ref().is_some_and(|r| {
                !rect_contains(maze, r, c) && !rect_contains(maze, &visit.region, c)
            });
            if blocked_by_avoid || outside_corridor {
                let _ = m.set_obstacle(c, true);
            }
        }
        m
    }

    /// The leg from `from` along the cell `path` (its first cell `from`'s) to `to` on the map
    /// `m` as the leg sees it: through the cell centres, ending at `to`, shortcut, sampled with
    /// the speed profile (one point per step, `from` first),
    /// entered at `speed` along its first segment (0: from rest).
    fn leg(
        &self,
        m: &Maze,
        from: [f64; 2],
        path: &[Cell],
        to: [f64; 2],
        profile: &SpeedProfile,
        speed: f64,
    ) -> Vec<[f64; 2]> {
        follow_polyline_from(&self.waypoints(m, from, path, to), profile, speed)
    }

    /// The leg's polyline: `from`, the centres of `path` after its first cell, `to`, shortcut.
    fn waypoints(&self, m: &Maze, from: [f64; 2], path: &[Cell], to: [f64; 2]) -> Vec<[f64; 2]> {
        let mut pts = vec![from];
        pts.extend(path[1..].iter().map(|c| m.centre_of(*c)));
        if pts.len() == 1 {
            pts.push(to);
        } else {
            *pts.last_mut().expect("non-empty") = to;
        }
        self.shortcut(m, pts)
    }

    /// The nominal profile at cruise `cruise`, its corner speed scaled in proportion.
    fn profile_at(&self, cruise: f64) -> SpeedProfile {
        let p = self.profile;
        SpeedProfile {
            cruise,
            corner: p.corner * cruise / p.cruise.max(1e-9),
            ..p
        }
    }

    /// The leg at the nominal profile if it takes at most `budget` steps; otherwise at the
    /// slowest cruise in `(nominal, speed_bound]` that does (bisection on the cruise), or at
    /// the bound when none does (the leg is then late, and the planner's repair rounds learn
    /// its real duration).
    fn timed_leg(
        &self,
        m: &Maze,
        from: [f64; 2],
        path: &[Cell],
        to: [f64; 2],
        timing: LegTiming,
    ) -> Vec<[f64; 2]> {
        let LegTiming {
            budget,
            speed_bound,
            entry_speed,
        } = timing;
        // The polyline once; only its sampling depends on the pace.
        let points = self.waypoints(m, from, path, to);
        let leg = |p: &SpeedProfile| follow_polyline_from(&points, p, entry_speed);
        let nominal = leg(&self.profile);
        let top = speed_bound;
        // A bound that is not a number (or not above the cruise) leaves the nominal pace.
        if nominal.len() - 1 <= budget || !top.is_finite() || top <= self.profile.cruise {
            return nominal;
        }
        let fastest = leg(&self.profile_at(top));
        if fastest.len() - 1 > budget {
            return fastest;
        }
        let (mut lo, mut hi, mut best) = (self.profile.cruise, top, fastest);
        for _ in 0..8 {
            let mid = 0.5 * (lo + hi);
            let candidate = leg(&self.profile_at(mid));
            if candidate.len() - 1 <= budget {
                hi = mid;
                best = candidate;
            } else {
                lo = mid;
            }
        }
        best
    }

    fn shortcut(&self, m: &Maze, pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
        let margin = self.shortcut_margin_cells * m.cell_size();
        let clear = |a: [f64; 2], b: [f64; 2]| {
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len / (0.25 * m.cell_size())).ceil().max(1.0) as usize;
            m.segment_free(a, b)
                && (0..=n).all(|k| {
                    let t = k as f64 / n as f64;
                    let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                    m.obstacle_distance(p) >= margin
                })
        };
        // Shortcuts longer than this are not looked for: on a large map the farthest visible
        // point of a long path would cost a segment check per later point (quadratic in the
        // path). A straight corridor longer than this still comes out straight (its cut points
        // are collinear); only long diagonals across open space get a vertex.
        let reach = MAX_SHORTCUT_CELLS * m.cell_size();
        let near = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]) <= reach;
        let mut out = vec![pts[0]];
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = pts.len() - 1;
            while j > i + 1 && !(near(pts[i], pts[j]) && clear(pts[i], pts[j])) {
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        out
    }
}

impl TrajectoryGenerator for GeometricGenerator {
    fn name(&self) -> &'static str {
        "geometric"
    }

    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        let maze = req.maze;
        let mut points = vec![req.start];
        let mut arrivals = Vec::with_capacity(req.visits.len());
        for (k, v) in req.visits.iter().enumerate() {
            let now = points.len() - 1;
            let here = *points.last().expect("non-empty");
            let outside = GenerationError::OutsideMap { visit: k };
            let from = maze.cell_of(here).ok_or_else(|| outside.clone())?;
            let goal = maze.cell_of(v.target).ok_or(outside)?;
            let m = self.leg_map(maze, v, req.avoid, (now, v.arrive_by.max(now)), from);
            let no_route = || GenerationError::NoRoute {
                region: v.region.clone(),
                visit: k,
            };
            // The leg's map keeps `from` free, so a BFS error cannot arise; say so as no route.
            let path = m
                .bfs(from)
                .map_err(|_| no_route())?
                .path_to(&m, goal)
                .ok_or_else(no_route)?;
            // The first leg starts at the robot's speed along its first segment.
            let entry_speed = if k == 0 {
                let next = path.get(1).map_or(v.target, |c| m.centre_of(*c));
                req.start_speed_along(&[here, next])
                    .min(req.speed_bound.max(0.0))
            } else {
                0.0
            };
            let timing = LegTiming {
                budget: v.arrive_by.saturating_sub(now),
                speed_bound: req.speed_bound,
                entry_speed,
            };
            let leg = self.timed_leg(&m, here, &path, v.target, timing);
            points.extend_from_slice(&leg[1..]);
            arrivals.push(points.len() - 1);
            let hold = v.depart.saturating_sub(points.len() - 1);
            points.extend(std::iter::repeat_n(v.target, hold));
        }
        let last = *points.last().expect("non-empty");
        let pad = (req.horizon + 1).saturating_sub(points.len());
        points.extend(std::iter::repeat_n(last, pad));
        Ok(Generated { points, arrivals })
    }
}
