//! A generator that plans in space and time around reserved robots: A* over (cell, step)
//! states, where a robot moves to an edge neighbour in a fixed number of steps or waits one
//! step, and every position it passes keeps the reserved distance from the robots planned
//! before it.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet, VecDeque};
use std::sync::Arc;

use stl_core::Interval;
use stl_dynamics::SpeedProfile;
use stl_maze::{Cell, CellRect, Maze};

use super::reservations::Reservations;
use crate::error::GenerationError;
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator};

/// Steps either side that the trajectory is averaged over once found: corners are rounded and
/// starts and stops eased, which trackers follow more closely than a stop-and-go polyline.
const SMOOTHING_STEPS: usize = 2;

/// Metres the smoothed trajectory may stray from the searched one (a corner is cut by about
/// 1.7 m at the nominal cruise and this smoothing): the search keeps this much more distance.
const SMOOTHING_ALLOWANCE: f64 = 2.0;

/// The most states one leg's search expands before it gives up.
const MAX_EXPANSIONS: usize = 40_000;

/// Cell-by-cell trajectories through space and time: for each scheduled visit, the earliest
/// arrival at the target's cell by edge moves (one cell in `cell size / cruise` steps, or at
/// the speed bound when the nominal pace arrives late) and one-step waits, such that every
/// position keeps [`Reservations::keep`] from every reserved robot, avoid regions are left
/// alone while their windows are open and an until's corridor confines its leg; the robot then
/// holds at the target until its departure (after the last visit, until every reserved robot
/// has stopped, so that where it stays is clear for ever). The path is smoothed over a few steps
/// and checked again against the reservations.
///
/// ```
/// use std::sync::Arc;
/// use stl_maze::Maze;
/// use stl_plan::{Planner, Reservations, SpaceTimeGenerator};
/// let maze = Maze::from_text("A....B", 12.0).unwrap();
/// // Another robot stands in the fourth cell for ever: the only way to B is blocked.
/// let mut others = Reservations::new(9.0, 1);
/// others.reserve(0, vec![[42.0, 6.0]]);
/// let planner = Planner::builder()
///     .generator(SpaceTimeGenerator::new(Arc::new(others)))
///     .build();
/// assert!(planner.plan_text(&maze, [6.0, 6.0], "F[0,40] in(B)").is_err());
/// assert!(planner.plan_text(&maze, [6.0, 6.0], "F[0,40] in(A)").is_ok());
/// ```
#[derive(Clone, Debug)]
pub struct SpaceTimeGenerator {
    /// What the result is checked against.
    reservations: Arc<Reservations>,
    /// What the search keeps: the same robots, [`SMOOTHING_ALLOWANCE`] farther.
    searched: Reservations,
    profile: SpeedProfile,
}

impl SpaceTimeGenerator {
    /// A generator that keeps clear of `reservations`, at the nominal speed profile.
    pub fn new(reservations: Arc<Reservations>) -> Self {
        let searched = (*reservations)
            .clone()
            .with_keep(reservations.keep() + SMOOTHING_ALLOWANCE);
        SpaceTimeGenerator {
            reservations,
            searched,
            profile: SpeedProfile::default(),
        }
    }

    /// The robots it keeps clear of.
    pub fn reservations(&self) -> &Reservations {
        &self.reservations
    }

    /// The step after which nothing moves: the request's horizon, or when every reserved robot
    /// has stopped (slack included), whichever is later. A trajectory stands still from then on.
    fn settled(&self, req: &GenerationRequest<'_>) -> usize {
        req.horizon.max(self.searched.end() + self.searched.slack())
    }

    /// The last step a leg's search looks at: `from` plus four times the map's rows and
    /// columns in cells at the cruise.
    fn search_cap(&self, maze: &Maze, from: usize) -> usize {
        from + 4 * (maze.rows() + maze.cols()) * cell_steps(maze, self.profile.cruise)
    }
}

/// Steps for one cell of `maze` at `speed` metres per step (at least one).
pub(crate) fn cell_steps(maze: &Maze, speed: f64) -> usize {
    (maze.cell_size() / speed.max(1e-6)).ceil().max(1.0) as usize
}

/// A hasher for (cell, step) keys: one multiply per word, far cheaper than the default
/// SipHash for a search that tests millions of small keys (no adversary chooses them).
#[derive(Clone, Copy, Debug, Default)]
struct StateHasher(u64);

impl std::hash::Hasher for StateHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }

    fn write_usize(&mut self, n: usize) {
        self.write_u64(n as u64);
    }

    fn write_u64(&mut self, n: u64) {
        self.0 = (self.0.rotate_left(23) ^ n).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type BuildStateHasher = std::hash::BuildHasherDefault<StateHasher>;

/// One state of the search: a cell at a step, reached from `parent` (`usize::MAX`: the root).
#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    step: usize,
    parent: usize,
    /// The direction of the move that reached it (0: at rest, 1 to 4: the four edge
    /// directions): a move on in the same direction keeps the cruise, any other starts or
    /// turns at the corner speed.
    heading: u8,
}

/// The direction of the edge move from `a` to `b` (1 to 4), 0 for none.
fn heading(a: Cell, b: Cell) -> u8 {
    match (b.row.cmp(&a.row), b.col.cmp(&a.col)) {
        (std::cmp::Ordering::Greater, _) => 1,
        (std::cmp::Ordering::Less, _) => 2,
        (_, std::cmp::Ordering::Greater) => 3,
        (_, std::cmp::Ordering::Less) => 4,
        _ => 0,
    }
}

/// One leg's search problem.
struct Leg<'a> {
    maze: &'a Maze,
    reservations: &'a Reservations,
    /// Cells the leg may enter (an until's corridor and the target's region), `None`: all.
    allowed: Option<Vec<bool>>,
    /// Avoid regions with their windows, absolute steps.
    avoid: Vec<(CellRect, Interval)>,
    goal: Cell,
    from: Cell,
    /// Steps per cell straight on, and starting or turning.
    step_time: usize,
    turn_time: usize,
    /// The fastest a reserved robot moves, metres per step (for the cheap filter).
    top_speed: f64,
}

impl Leg<'_> {
    fn index(&self, c: Cell) -> usize {
        c.row * self.maze.cols() + c.col
    }

    fn may_enter(&self, c: Cell) -> bool {
        self.maze.is_free(c)
            && self
                .allowed
                .as_ref()
                .is_none_or(|a| a[self.index(c)] || c == self.from)
    }

    /// Whether cell `c` lies in an avoid region open at `step` (the leg's own ends never do).
    fn avoided(&self, c: Cell, step: usize) -> bool {
        c != self.goal
            && c != self.from
            && self
                .avoid
                .iter()
                .any(|(r, w)| r.contains(c) && w.start() <= step && step <= w.end())
    }

    /// BFS distances in cells to the goal over the cells the leg may enter.
    fn distances(&self) -> Vec<u32> {
        let mut dist = vec![u32::MAX; self.maze.rows() * self.maze.cols()];
        let mut queue = VecDeque::from([self.goal]);
        dist[self.index(self.goal)] = 0;
        while let Some(c) = queue.pop_front() {
            let d = dist[self.index(c)];
            for n in self.maze.neighbours(c) {
                if self.may_enter(n) && dist[self.index(n)] == u32::MAX {
                    dist[self.index(n)] = d + 1;
                    queue.push_back(n);
                }
            }
        }
        dist
    }

    /// Whether the straight move from `a` at `step` to `b` over `steps` steps keeps clear,
    /// ending in cell `to`.
    fn move_clear(&self, a: [f64; 2], b: [f64; 2], step: usize, steps: usize, to: Cell) -> bool {
        let near =
            self.reservations
                .near(a, step, self.maze.cell_size() * 1.5, steps, self.top_speed);
        (1..=steps).all(|s| {
            let u = s as f64 / steps as f64;
            let p = [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
            !self.avoided(to, step + s) && self.reservations.clear_among(p, step + s, &near)
        })
    }

    /// The first step from which standing at the goal's centre stays clear until `until`.
    fn goal_free_from(&self, from: usize, until: usize) -> usize {
        let centre = self.maze.centre_of(self.goal);
        (from..=until)
            .rev()
            .find(|&s| !self.reservations.clear_at(centre, s))
            .map_or(from, |s| s + 1)
    }

    /// The earliest arrival at the goal's centre from `start` at step `t0` after which the
    /// robot can stand there until `hold.0` and for at least `hold.1` steps: the positions from
    /// `t0` to the arrival, one per step. `None` when no such path exists within `cap` steps or
    /// the expansion limit.
    fn search(
        &self,
        start: [f64; 2],
        t0: usize,
        hold: (usize, usize),
        cap: usize,
    ) -> Option<Vec<[f64; 2]>> {
        let (hold_until, dwell) = hold;
        let centre = |c: Cell| self.maze.centre_of(c);
        let dist = self.distances();
        let h = |c: Cell, t: usize, earliest: usize| {
            (t + dist[self.index(c)].saturating_mul(self.step_time as u32) as usize).max(earliest)
        };
        if dist[self.index(self.from)] == u32::MAX {
            return None;
        }
        // A goal taken for ever (a robot parked on it) is no goal.
        let still = self.reservations.end() + self.reservations.slack();
        if hold_until >= still && !self.reservations.clear_at(centre(self.goal), hold_until) {
            return None;
        }
        // Nor is one after the step from which it is taken for ever.
        let cap = match self.reservations.clear_at(centre(self.goal), still) {
            true => cap,
            false => (t0..still)
                .rev()
                .find(|&s| self.reservations.clear_at(centre(self.goal), s))
                .map_or(t0, |s| s.min(cap)),
        };
        let free_from = self.goal_free_from(t0, hold_until);
        let settle = {
            let c = centre(self.from);
            let d = (c[0] - start[0]).hypot(c[1] - start[1]);
            (d > 1e-9).then(|| (d / (self.maze.cell_size() / self.turn_time as f64)).ceil())
        };
        let mut nodes = vec![Node {
            cell: self.from,
            step: t0,
            parent: usize::MAX,
            heading: 0,
        }];
        let root = match settle {
            Some(_) => usize::MAX,
            None => self.index(self.from),
        };
        let mut seen: HashSet<(usize, usize), BuildStateHasher> = HashSet::default();
        seen.insert((root, t0));
        let goal_centre = centre(self.goal);
        // Standing at the goal from step `t` on: clear at `t`, through the hold and the dwell.
        let goal_ok = |t: usize| {
            (t >= free_from || t > hold_until)
                && (t.max(hold_until + 1)..=t + dwell)
                    .all(|s| self.reservations.clear_at(goal_centre, s))
                && self.reservations.clear_at(goal_centre, t)
        };
        // The earliest arrival the goal's own reservations allow, whatever the way there: no
        // state's estimate is earlier (admissible), which turns a wait for a goal that is free
        // only later into one deep search instead of a sweep of every state meanwhile.
        let direct = t0 + dist[self.index(self.from)] as usize * self.step_time;
        let earliest = (direct..=cap).find(|&t| goal_ok(t))?;
        let mut open =
            BinaryHeap::from([Reverse((h(self.from, t0, earliest), Reverse(t0), 0usize))]);
        let mut expanded = 0;
        while let Some(Reverse((_, _, k))) = open.pop() {
            let node = nodes[k];
            let at_centre = k != 0 || settle.is_none();
            if at_centre && node.cell == self.goal && goal_ok(node.step) {
                return Some(self.trace(&nodes, k, start));
            }
            expanded += 1;
            if expanded > MAX_EXPANSIONS {
                return None;
            }
            let p = self.position(&nodes, k, start);
            let mut next: Vec<(Cell, usize, u8)> = Vec::with_capacity(6);
            match (k, settle) {
                (0, Some(steps)) => next.push((node.cell, steps as usize, 0)),
                _ => {
                    next.push((node.cell, 1, 0));
                    next.extend(
                        self.maze
                            .neighbours(node.cell)
                            .filter(|&n| self.may_enter(n))
                            .map(|n| {
                                let dir = heading(node.cell, n);
                                let steps = if dir == node.heading {
                                    self.step_time
                                } else {
                                    self.turn_time
                                };
                                (n, steps, dir)
                            }),
                    );
                }
            }
            for (cell, steps, dir) in next {
                let step = node.step + steps;
                // One state per cell and step, whatever the heading: the heading only changes
                // what the next move costs, and keeping one per heading quintuples the search.
                let key = (self.index(cell), step);
                if step > cap || seen.contains(&key) {
                    continue;
                }
                if !self.move_clear(p, centre(cell), node.step, steps, cell) {
                    continue;
                }
                seen.insert(key);
                nodes.push(Node {
                    cell,
                    step,
                    parent: k,
                    heading: dir,
                });
                open.push(Reverse((
                    h(cell, step, earliest),
                    Reverse(step),
                    nodes.len() - 1,
                )));
            }
        }
        None
    }

    /// Where node `k` stands: `start` for the root, its cell's centre for every other.
    fn position(&self, nodes: &[Node], k: usize, start: [f64; 2]) -> [f64; 2] {
        if k == 0 {
            start
        } else {
            self.maze.centre_of(nodes[k].cell)
        }
    }

    /// The positions, one per step, from the root to node `k`.
    fn trace(&self, nodes: &[Node], k: usize, start: [f64; 2]) -> Vec<[f64; 2]> {
        let mut chain = vec![k];
        while let Some(&last) = chain.last() {
            match nodes[last].parent {
                usize::MAX => break,
                p => chain.push(p),
            }
        }
        chain.reverse();
        let mut points = vec![start];
        for w in chain.windows(2) {
            let (a, b) = (
                self.position(nodes, w[0], start),
                self.position(nodes, w[1], start),
            );
            let steps = nodes[w[1]].step - nodes[w[0]].step;
            points.extend((1..=steps).map(|s| {
                let u = s as f64 / steps as f64;
                [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
            }));
        }
        points
    }
}

/// `points` averaged over `half` steps either side, the window narrowed at both ends so that
/// the first and last points stay where they are.
fn smoothed(points: &[[f64; 2]], half: usize) -> Vec<[f64; 2]> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let w = half.min(i).min(n - 1 - i);
            let window = &points[i - w..=i + w];
            let k = window.len() as f64;
            let sum = window
                .iter()
                .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
            [sum[0] / k, sum[1] / k]
        })
        .collect()
}

impl SpaceTimeGenerator {
    /// The leg's search problem for visit `visit` (its region and corridor) from cell `from`.
    fn leg<'a>(
        &'a self,
        req: &'a GenerationRequest<'_>,
        region: Option<&str>,
        corridor: Option<&str>,
        goal: Cell,
        from: Cell,
        speed: f64,
    ) -> Leg<'a> {
        let maze = req.maze;
        let rect = |name: &str| maze.region(name).map(|r| r.rect);
        let allowed = corridor.map(|c| {
            let rects: Vec<CellRect> = [rect(c), region.and_then(rect)]
                .into_iter()
                .flatten()
                .collect();
            let mut a = vec![false; maze.rows() * maze.cols()];
            for c in maze.cells() {
                a[c.row * maze.cols() + c.col] = rects.iter().any(|r| r.contains(c));
            }
            a
        });
        let avoid = req
            .avoid
            .iter()
            .filter_map(|a| Some((rect(&a.region)?, a.window)))
            .collect();
        Leg {
            maze,
            reservations: &self.searched,
            allowed,
            avoid,
            goal,
            from,
            step_time: cell_steps(maze, speed),
            turn_time: cell_steps(maze, speed * self.profile.corner / self.profile.cruise),
            top_speed: req.speed_bound.max(self.profile.cruise),
        }
    }
}

/// One leg of a space-time trajectory: where to, by when, how long to stand there.
#[derive(Clone, Copy, Debug)]
struct LegGoal<'a> {
    /// The target point (a cell centre).
    target: [f64; 2],
    /// The latest arrival the schedule allows.
    arrive_by: usize,
    /// Stand at the target until this step.
    hold_until: usize,
    /// And at least this many steps after arriving.
    dwell: usize,
    /// The visit's region and corridor (none for parking).
    region: Option<&'a str>,
    corridor: Option<&'a str>,
    /// The visit this leg makes, if it is one.
    visit: Option<usize>,
}

impl LegGoal<'_> {
    /// A leg to `target` that is no visit, standing there until `settled`.
    fn parking(target: [f64; 2], settled: usize) -> Self {
        LegGoal {
            target,
            arrive_by: 0,
            hold_until: settled,
            dwell: 0,
            region: None,
            corridor: None,
            visit: None,
        }
    }
}

/// Steps a robot stands at a target before it leaves for a parking cell, so that the smoothed
/// trajectory still passes the target's centre.
const MIN_DWELL: usize = 2 * SMOOTHING_STEPS + 1;

/// How far a robot looks for a parking cell after its last visit, in cells.
const PARKING_RADIUS: u32 = 12;

impl SpaceTimeGenerator {
    /// Where a robot that has made its last visit at `target` waits for the end, out of the
    /// way of robots still to plan: the nearest free cell within [`PARKING_RADIUS`] that lies in
    /// no region nor beside one and is clear once every reserved robot has stopped, dead ends
    /// first, then
    /// corridor cells, then junctions and open floor (a cost of one cell per step away, plus 4
    /// for a corridor and 8 for more than two free neighbours). `None` when the target itself
    /// is best.
    fn parking(&self, maze: &Maze, target: Cell, settled: usize) -> Option<Cell> {
        let reach = maze.bfs(target).ok()?;
        let cost = |c: Cell| {
            let d = reach.distance(c)?;
            // Not in a region, nor beside one: a robot parked there would close it to others.
            let by_region = maze.neighbours(c).any(|n| maze.region_at(n).is_some());
            if d > PARKING_RADIUS || maze.region_at(c).is_some() || by_region {
                return None;
            }
            if !self.searched.clear_at(maze.centre_of(c), settled) {
                return None;
            }
            let penalty = match maze.neighbours(c).count() {
                0 | 1 => 0,
                2 => 4,
                _ => 8,
            };
            Some(d + penalty)
        };
        let here = if maze.region_at(target).is_some() {
            None
        } else {
            cost(target)
        };
        let best = maze
            .free_cells()
            .filter_map(|c| Some((cost(c)?, c)))
            .min_by_key(|&(k, c)| (k, c))?;
        match here {
            Some(k) if k <= best.0 => None,
            _ => Some(best.1),
        }
    }

    /// The legs of `req`: one per visit, each held to its departure (and at least
    /// [`MIN_DWELL`] steps), the last to `settled`; with `park`, a parking leg follows the last
    /// visit where a parking cell is near.
    fn legs<'a>(
        &self,
        req: &'a GenerationRequest<'_>,
        settled: usize,
        park: bool,
    ) -> Result<Vec<LegGoal<'a>>, GenerationError> {
        let maze = req.maze;
        let start = maze
            .cell_of(req.start)
            .ok_or(GenerationError::OutsideMap { visit: 0 })?;
        let mut legs: Vec<LegGoal<'a>> = req
            .visits
            .iter()
            .enumerate()
            .map(|(k, v)| LegGoal {
                target: v.target,
                arrive_by: v.arrive_by,
                hold_until: v.depart,
                dwell: MIN_DWELL,
                region: Some(v.region.as_str()),
                corridor: v.corridor.as_deref(),
                visit: Some(k),
            })
            .collect();
        let last_cell = match legs.last() {
            Some(l) => maze.cell_of(l.target).ok_or(GenerationError::OutsideMap {
                visit: legs.len() - 1,
            })?,
            None => start,
        };
        let parking = if park {
            self.parking(maze, last_cell, settled)
        } else {
            None
        };
        match (parking, legs.last_mut()) {
            (Some(cell), _) => legs.push(LegGoal::parking(maze.centre_of(cell), settled)),
            (None, Some(l)) => l.hold_until = l.hold_until.max(settled),
            (None, None) => legs.push(LegGoal::parking(maze.centre_of(start), settled)),
        }
        Ok(legs)
    }

    /// The trajectory through `legs`, unsmoothed, with the arrival step of each visit.
    fn through(
        &self,
        req: &GenerationRequest<'_>,
        legs: &[LegGoal<'_>],
    ) -> Result<(Vec<[f64; 2]>, Vec<usize>), GenerationError> {
        let maze = req.maze;
        let mut points = vec![req.start];
        let mut arrivals = Vec::with_capacity(req.visits.len());
        for (k, leg) in legs.iter().enumerate() {
            let t0 = points.len() - 1;
            let here = *points.last().expect("non-empty");
            let outside = GenerationError::OutsideMap { visit: k };
            let from = maze.cell_of(here).ok_or_else(|| outside.clone())?;
            let goal = maze.cell_of(leg.target).ok_or(outside)?;
            let hold_until = leg.hold_until;
            let cap = self.search_cap(maze, hold_until.max(leg.arrive_by).max(t0));
            let search = |speed: f64| {
                self.leg(req, leg.region, leg.corridor, goal, from, speed)
                    .search(here, t0, (hold_until, leg.dwell), cap)
            };
            let mut path = search(self.profile.cruise);
            let late = leg.visit.is_some()
                && path
                    .as_ref()
                    .is_none_or(|l| t0 + l.len() - 1 > leg.arrive_by);
            if late
                && req.speed_bound > self.profile.cruise
                && let Some(fast) = search(req.speed_bound)
                && path.as_ref().is_none_or(|l| fast.len() < l.len())
            {
                path = Some(fast);
            }
            let path = path.ok_or_else(|| GenerationError::NoRoute {
                region: leg.region.unwrap_or("a parking cell").to_string(),
                visit: leg.visit.unwrap_or(k),
            })?;
            points.extend_from_slice(&path[1..]);
            let arrived = points.len() - 1;
            if leg.visit.is_some() {
                arrivals.push(arrived);
            }
            let hold = (hold_until.max(arrived + leg.dwell) + 1).saturating_sub(points.len());
            points.extend(std::iter::repeat_n(leg.target, hold));
        }
        // The last leg stands until `settled`, which is at least the horizon: no padding.
        Ok((points, arrivals))
    }
}

impl SpaceTimeGenerator {
    /// `points` (a trajectory of another generator for `req`, its last visit reached at
    /// `last_arrival`) with its end replaced: after the last visit's departure (and at least
    /// [`MIN_DWELL`] steps at the target) the robot drives to a parking cell and stands there,
    /// instead of standing on the target for ever. `None` when the trajectory ends outside any
    /// region already, or no parking cell is near or reachable.
    pub(crate) fn parked(
        &self,
        req: &GenerationRequest<'_>,
        points: &[[f64; 2]],
        last_arrival: usize,
    ) -> Option<Vec<[f64; 2]>> {
        let maze = req.maze;
        let last = *points.last()?;
        let end_cell = maze.cell_of(last)?;
        maze.region_at(end_cell)?;
        let settled = self.settled(req);
        let depart = req.visits.last().map_or(0, |v| v.depart);
        let leave = depart.max(last_arrival + MIN_DWELL).min(points.len() - 1);
        let cell = self.parking(maze, end_cell, settled)?;
        let target = maze.centre_of(cell);
        let here = points[leave];
        let from = maze.cell_of(here)?;
        let path = self
            .leg(req, None, None, cell, from, self.profile.cruise)
            .search(here, leave, (settled, 0), self.search_cap(maze, settled))?;
        let mut out = points[..leave].to_vec();
        out.extend_from_slice(&path);
        // Standing until `settled` also covers the horizon (`settled` is at least it).
        let hold = (settled + 1).saturating_sub(out.len());
        out.extend(std::iter::repeat_n(target, hold));
        Some(smoothed(&out, SMOOTHING_STEPS))
    }
}

impl TrajectoryGenerator for SpaceTimeGenerator {
    fn name(&self) -> &'static str {
        "space-time"
    }

    fn generate(&self, req: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        // The end of everything: after its last visit the robot stands clear until every
        // reserved robot has stopped, in a parking cell when one is near, else at the target.
        let settled = self.settled(req);
        let parked = self.legs(req, settled, true)?;
        let (points, arrivals) = match self.through(req, &parked) {
            Ok(done) => done,
            Err(_) => self.through(req, &self.legs(req, settled, false)?)?,
        };
        let smooth = smoothed(&points, SMOOTHING_STEPS);
        let points = match self.reservations.conflict(&smooth) {
            None => smooth,
            Some(_) => match self.reservations.conflict(&points) {
                None => points,
                Some(c) => {
                    return Err(GenerationError::TooClose {
                        robot: c.robot,
                        step: c.step,
                        distance: c.distance,
                    });
                }
            },
        };
        Ok(Generated { points, arrivals })
    }
}
