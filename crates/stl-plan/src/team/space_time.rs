//! A generator that plans in space and time around reserved robots: A* over safe intervals (a
//! cell and a run of steps in which standing at its centre is clear), where a robot moves to an
//! edge neighbour in a fixed number of steps after waiting as long as its interval allows, and
//! every position it passes keeps the reserved distance from the robots planned before it.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::sync::{Arc, Mutex};

use stl_core::Interval;
use stl_dynamics::SpeedProfile;
use stl_maze::{Cell, CellRect, Maze};

use super::blocked::BlockedSteps;
use super::reservations::Reservations;
use crate::error::GenerationError;
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator};

/// Steps either side that the trajectory is averaged over once found: corners are rounded and
/// starts and stops eased, which trackers follow more closely than a stop-and-go polyline.
const SMOOTHING_STEPS: usize = 2;

/// Metres the smoothed trajectory may stray from the searched one (a corner is cut by about
/// 1.7 m at the nominal cruise and this smoothing): the search keeps this much more distance.
const SMOOTHING_ALLOWANCE: f64 = 2.0;

/// The most states (cell and clear run) one leg's search expands before it gives up.
const MAX_EXPANSIONS: usize = 40_000;

/// Cell-by-cell trajectories through space and time: for each scheduled visit, the earliest
/// arrival at the target's cell by edge moves (one cell in `cell size / cruise` steps, faster
/// but below the speed bound when the nominal pace arrives late) and waits, such that every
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
    /// The searched reservations as blocked steps per cell, built for the first map asked
    /// about and kept while maps of its shape follow (the blocked steps depend on where the
    /// cells' centres lie, not on which cells are free).
    blocked: BlockedCache,
    /// The costs to each goal of legs with no corridor, by map, goal and move times: a robot's
    /// planning searches the same legs again at other speeds, with and without parking.
    costs: CostCache,
    profile: SpeedProfile,
    /// Steps the robot stands at its start before it sets off.
    depart: usize,
}

/// Rows, columns and the cell size's bits: where a map's cell centres lie.
type MapShape = (usize, usize, u64);

/// The blocked steps of the last map shape asked about, shared by a generator's clones.
type BlockedCache = Arc<Mutex<Option<(MapShape, Arc<BlockedSteps>)>>>;

/// A map's free cells (a fingerprint), a goal cell's index and the steps of a straight and a
/// turning move.
type CostKey = (u64, usize, usize, usize);

/// Costs to goals ([`Leg::costs_to_goal`]), shared by a generator's clones.
pub(crate) type CostCache = Arc<Mutex<HashMap<CostKey, Arc<Vec<usize>>>>>;

/// How many goals' costs a generator keeps at most.
const COST_CACHE_LIMIT: usize = 256;

/// A fingerprint of which cells of `maze` are free (FNV-1a over its shape and cells).
fn free_cells_fingerprint(maze: &Maze) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut mix = |x: u64| {
        h ^= x;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    };
    mix(maze.rows() as u64);
    mix(maze.cols() as u64);
    for c in maze.cells() {
        mix(maze.is_free(c) as u64);
    }
    h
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
            blocked: Arc::default(),
            costs: Arc::default(),
            profile: SpeedProfile::default(),
            depart: 0,
        }
    }

    /// The same generator, sharing `costs` (a team's cache of costs to goals: its robots
    /// plan on one map, often to the same regions).
    pub(crate) fn sharing_costs(mut self, costs: CostCache) -> Self {
        self.costs = costs;
        self
    }

    /// The same generator, its robot standing at the start until step `step` before it sets
    /// off: a robot that lets another pass first.
    pub fn departing_at(mut self, step: usize) -> Self {
        self.depart = step;
        self
    }

    /// The blocked steps of `maze`'s cells under the searched reservations.
    fn blocked(&self, maze: &Maze) -> Arc<BlockedSteps> {
        let shape = (maze.rows(), maze.cols(), maze.cell_size().to_bits());
        // A poisoned lock only means another search panicked; the table is still whole.
        let mut cache = self.blocked.lock().unwrap_or_else(|e| e.into_inner());
        match cache.as_ref() {
            Some((s, b)) if *s == shape => b.clone(),
            _ => {
                let b = Arc::new(BlockedSteps::new(maze, &self.searched));
                *cache = Some((shape, b.clone()));
                b
            }
        }
    }

    /// The robots it keeps clear of.
    pub fn reservations(&self) -> &Reservations {
        &self.reservations
    }

    /// The same, shared.
    pub(crate) fn shared_reservations(&self) -> Arc<Reservations> {
        self.reservations.clone()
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

impl SpaceTimeGenerator {
    /// The speeds tried, in turn, for a leg that is late at the cruise: halfway and three
    /// quarters of the way from the cruise to `bound`. Never the bound itself (the vehicles'
    /// own top speed by default): a tracker that falls behind there has no speed left to catch
    /// up, and on a long straight drifts into the wall.
    fn hurry(&self, bound: f64) -> [f64; 2] {
        let gap = (bound - self.profile.cruise).max(0.0);
        [
            self.profile.cruise + 0.5 * gap,
            self.profile.cruise + 0.75 * gap,
        ]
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

/// One state of the search: a cell entered at a step, reached from `parent` (`usize::MAX`:
/// the root), which left its own position at `depart`.
#[derive(Clone, Copy, Debug)]
struct Node {
    cell: Cell,
    step: usize,
    depart: usize,
    parent: usize,
    /// The direction of the move that reached it (0: at rest, 1 to 4: the four edge
    /// directions): a move on in the same direction at once keeps the cruise, any other (or
    /// one after a wait) starts or turns at the corner speed.
    heading: u8,
    /// The root, off its cell's centre: its only move is to the centre.
    off_centre: bool,
    /// At the goal, standing there from `step` for the hold: the search's end.
    arrived: bool,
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
    /// The same reservations, as blocked steps of each cell's centre.
    blocked: Arc<BlockedSteps>,
    /// [`Leg::costs_to_goal`], computed once.
    costs: Arc<Vec<usize>>,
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
        !self.exempt(c)
            && self
                .avoid
                .iter()
                .any(|(r, w)| r.contains(c) && w.start() <= step && step <= w.end())
    }

    /// The leg's own ends, which no avoid region closes.
    fn exempt(&self, c: Cell) -> bool {
        c == self.goal || c == self.from
    }

    /// The fewest steps from each (cell, heading) to the goal over the cells the leg may enter,
    /// with no waits and no other robot: a move on in the heading costs `step_time`, a start or
    /// a turn `turn_time` (Dijkstra backwards from the goal). Indexed `cell * 5 + heading`;
    /// `usize::MAX` where the goal is out of reach. A tight, admissible estimate: in a maze
    /// most of a route's time goes to its turns, which a distance in cells leaves out.
    fn costs_to_goal(&self) -> Vec<usize> {
        let mut cost = vec![usize::MAX; self.maze.rows() * self.maze.cols() * 5];
        let g = self.index(self.goal) * 5;
        cost[g..g + 5].fill(0);
        // (cost, cell, heading of the move that entered the cell)
        let mut open: BinaryHeap<Reverse<(usize, usize, usize, u8)>> = (0..5u8)
            .map(|h| Reverse((0, self.goal.row, self.goal.col, h)))
            .collect();
        while let Some(Reverse((c, row, col, h))) = open.pop() {
            let here = Cell::new(row, col);
            if c > cost[self.index(here) * 5 + h as usize] || h == 0 {
                // A state reached at rest has no move into it to relax from.
                continue;
            }
            // The cell a move in heading `h` came from.
            let Some(prev) = self.maze.neighbours(here).find(|&n| heading(n, here) == h) else {
                continue;
            };
            if !self.may_enter(here) && here != self.goal {
                continue;
            }
            for ph in 0..5u8 {
                let w = if ph == h {
                    self.step_time
                } else {
                    self.turn_time
                };
                let k = self.index(prev) * 5 + ph as usize;
                if c + w < cost[k] {
                    cost[k] = c + w;
                    open.push(Reverse((c + w, prev.row, prev.col, ph)));
                }
            }
        }
        cost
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

    /// The last step of the run from `step` on in which the robot may stand at node `k`'s
    /// position (clear of every reserved robot and of every open avoid region), capped at
    /// `cap`; `None` when it may not stand there at `step`.
    fn safe_until(&self, nodes: &[Node], k: usize, start: [f64; 2], cap: usize) -> Option<usize> {
        let node = nodes[k];
        let end = if k == 0 && node.off_centre {
            // The root off its cell's centre: a look at the reservations step by step.
            let clear = |s: usize| self.reservations.clear_at(start, s);
            if !clear(node.step) {
                return None;
            }
            (node.step..=cap)
                .take_while(|&s| clear(s))
                .last()
                .unwrap_or(node.step)
        } else {
            self.blocked.clear_until(self.index(node.cell), node.step)?
        };
        let mut end = end.min(cap);
        if self.avoided(node.cell, node.step) {
            return None;
        }
        for (r, w) in &self.avoid {
            if r.contains(node.cell) && w.start() > node.step && !self.exempt(node.cell) {
                end = end.min(w.start() - 1);
            }
        }
        Some(end)
    }

    /// The first step in `[t, end]` from which the robot may stand at the goal's centre
    /// through `hold.0` and for `hold.1` steps after it arrives.
    fn goal_within(&self, t: usize, end: usize, hold: (usize, usize)) -> Option<usize> {
        let (hold_until, dwell) = hold;
        let goal = self.index(self.goal);
        let mut s = t;
        while s <= end {
            let until = hold_until.max(s + dwell);
            if self
                .blocked
                .clear_until(goal, s)
                .is_some_and(|clear| clear >= until)
            {
                return Some(s);
            }
            // Blocked within the hold: the next try is after the blocked run.
            s = self.blocked.after_block(goal, s)?.max(s + 1);
        }
        None
    }

    /// The states node `k` leads to: for each cell it may move to, the earliest departure
    /// within its clear run (`until`) whose move is clear, and one more for each later clear
    /// run of the cell it reaches; the root off its cell's centre moves to the centre in
    /// `settle` steps.
    fn successors(
        &self,
        nodes: &[Node],
        k: usize,
        start: [f64; 2],
        until: usize,
        cap: usize,
        settle: usize,
    ) -> Vec<Node> {
        let node = nodes[k];
        let p = self.position(nodes, k, start);
        let reachable =
            |n: Cell, dir: u8| self.costs[self.index(n) * 5 + dir as usize] != usize::MAX;
        let moves: Vec<(Cell, u8)> = if node.off_centre {
            vec![(node.cell, 0)]
        } else {
            self.maze
                .neighbours(node.cell)
                .filter(|&n| self.may_enter(n))
                .map(|n| (n, heading(node.cell, n)))
                .filter(|&(n, dir)| reachable(n, dir))
                .collect()
        };
        let mut out = Vec::new();
        for (cell, dir) in moves {
            let duration = |depart: usize| match (node.off_centre, depart == node.step) {
                (true, _) => settle,
                (false, true) if dir == node.heading && dir != 0 => self.step_time,
                _ => self.turn_time,
            };
            let index = self.index(cell);
            let mut depart = node.step;
            while depart <= until {
                let steps = duration(depart);
                let arrive = depart + steps;
                if arrive > cap {
                    break;
                }
                // Blocked on arrival: the next try arrives when the cell clears.
                if !self.blocked.clear(index, arrive) {
                    match self.blocked.next_clear(index, arrive) {
                        Some(c) => {
                            depart = c.saturating_sub(self.turn_time.max(steps)).max(depart + 1)
                        }
                        None => break,
                    }
                    continue;
                }
                if !self.move_clear(p, self.maze.centre_of(cell), depart, steps, cell) {
                    depart += 1;
                    continue;
                }
                out.push(Node {
                    cell,
                    step: arrive,
                    depart,
                    parent: k,
                    heading: if node.off_centre { 0 } else { dir },
                    off_centre: false,
                    arrived: false,
                });
                // A later departure matters only if it arrives in a later clear run.
                match self.blocked.clear_until(index, arrive) {
                    Some(end) if end < cap => {
                        depart = (end + 1).saturating_sub(self.turn_time).max(depart + 1);
                    }
                    _ => break,
                }
            }
        }
        out
    }

    /// The earliest arrival at the goal's centre from `start` at step `t0` after which the
    /// robot can stand there until `hold.0` and for at least `hold.1` steps: the positions from
    /// `t0` to the arrival, one per step. `None` when no such path exists within `cap` steps or
    /// the expansion limit.
    ///
    /// A* over safe intervals: a state is a cell and the run of steps in which standing at its
    /// centre is clear, entered at the earliest step found; waiting is implicit (a move may
    /// leave at any step of the run), so a search that must let another robot pass costs one
    /// state per cell and run rather than one per cell and step.
    fn search(
        &self,
        start: [f64; 2],
        t0: usize,
        hold: (usize, usize),
        cap: usize,
    ) -> Option<Vec<[f64; 2]>> {
        let to_goal = |c: Cell, heading: u8| self.costs[self.index(c) * 5 + heading as usize];
        if to_goal(self.from, 0) == usize::MAX {
            return None;
        }
        let from_centre = {
            let c = self.maze.centre_of(self.from);
            (c[0] - start[0]).hypot(c[1] - start[1])
        };
        let off_centre = from_centre > 1e-9;
        let settle =
            (from_centre / (self.maze.cell_size() / self.turn_time as f64)).ceil() as usize;
        // The earliest arrival the goal's own reservations allow, whatever the way there: no
        // state's estimate is earlier (admissible).
        let earliest = self.goal_within(t0 + to_goal(self.from, 0), cap, hold)?;
        let f = |c: Cell, heading: u8, t: usize| (t + to_goal(c, heading)).max(earliest);
        let mut nodes = vec![Node {
            cell: self.from,
            step: t0,
            depart: t0,
            parent: usize::MAX,
            heading: 0,
            off_centre,
            arrived: false,
        }];
        let mut seen: HashSet<(usize, usize), BuildStateHasher> = HashSet::default();
        let mut open = BinaryHeap::from([Reverse((f(self.from, 0, t0), Reverse(t0), 0usize))]);
        let mut expanded = 0;
        while let Some(Reverse((_, _, k))) = open.pop() {
            let node = nodes[k];
            if node.arrived {
                return Some(self.trace(&nodes, k, start));
            }
            expanded += 1;
            if expanded > MAX_EXPANSIONS {
                return None;
            }
            // The root may leave at once even where standing is not clear: where the robot
            // stands now is not the search's to choose (a replan beside another robot).
            let until = match (self.safe_until(&nodes, k, start, cap), k) {
                (Some(until), _) => until,
                (None, 0) => node.step,
                (None, _) => continue,
            };
            if (k != 0 || !off_centre) && !seen.insert((self.index(node.cell), until)) {
                continue;
            }
            if !node.off_centre
                && node.cell == self.goal
                && let Some(t) = self.goal_within(node.step, until, hold)
            {
                nodes.push(Node {
                    step: t,
                    depart: t,
                    parent: k,
                    arrived: true,
                    ..node
                });
                open.push(Reverse((t.max(earliest), Reverse(t), nodes.len() - 1)));
                continue;
            }
            for next in self.successors(&nodes, k, start, until, cap, settle) {
                open.push(Reverse((
                    f(next.cell, next.heading, next.step),
                    Reverse(next.step),
                    nodes.len(),
                )));
                nodes.push(next);
            }
        }
        None
    }

    /// Where node `k` stands: `start` for the root off its cell's centre, its cell's centre
    /// for every other.
    fn position(&self, nodes: &[Node], k: usize, start: [f64; 2]) -> [f64; 2] {
        if k == 0 && nodes[0].off_centre {
            start
        } else {
            self.maze.centre_of(nodes[k].cell)
        }
    }

    /// The positions, one per step, from the root to node `k`: each node's position held until
    /// the next departs, then a straight move at constant speed.
    fn trace(&self, nodes: &[Node], k: usize, start: [f64; 2]) -> Vec<[f64; 2]> {
        let mut chain = vec![k];
        while let Some(&last) = chain.last() {
            match nodes[last].parent {
                usize::MAX => break,
                p => chain.push(p),
            }
        }
        chain.reverse();
        let mut points = vec![self.position(nodes, chain[0], start)];
        for w in chain.windows(2) {
            let (a, b) = (
                self.position(nodes, w[0], start),
                self.position(nodes, w[1], start),
            );
            let (from, next) = (nodes[w[0]], nodes[w[1]]);
            points.extend(std::iter::repeat_n(a, next.depart - from.step));
            let steps = next.step - next.depart;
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
        let mut leg = Leg {
            maze,
            reservations: &self.searched,
            blocked: self.blocked(maze),
            costs: Arc::default(),
            allowed,
            avoid,
            goal,
            from,
            step_time: cell_steps(maze, speed),
            turn_time: cell_steps(maze, speed * self.profile.corner / self.profile.cruise),
            top_speed: req.speed_bound.max(self.profile.cruise),
        };
        leg.costs = self.costs_of(&leg);
        leg
    }

    /// `leg`'s costs to its goal: from the cache for a leg without a corridor (whose costs
    /// depend on the map, the goal and the move times only).
    fn costs_of(&self, leg: &Leg<'_>) -> Arc<Vec<usize>> {
        if leg.allowed.is_some() {
            return Arc::new(leg.costs_to_goal());
        }
        let key = (
            free_cells_fingerprint(leg.maze),
            leg.index(leg.goal),
            leg.step_time,
            leg.turn_time,
        );
        // A poisoned lock only means another search panicked; the cache is still whole.
        let mut cache = self.costs.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = cache.get(&key) {
            return c.clone();
        }
        if cache.len() >= COST_CACHE_LIMIT {
            cache.clear();
        }
        let costs = Arc::new(leg.costs_to_goal());
        cache.insert(key, costs.clone());
        costs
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

/// The nearest parking cells checked for cutting the free space, at most.
const PARKING_CANDIDATES: usize = 24;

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
        // Cells where robots already stand for ever: a parking cell must not cut the free
        // space that is left (in a warehouse's one-cell aisles most cells would).
        let parked: Vec<Cell> = self
            .searched
            .tracks()
            .filter(|(_, until)| until.is_none())
            .filter_map(|(points, _)| maze.cell_of(*points.last()?))
            .collect();
        let keeps_open = |c: Cell| {
            let mut closed = parked.clone();
            closed.push(c);
            maze.free_space_connected_without(&closed)
        };
        let here = if maze.region_at(target).is_some() {
            None
        } else {
            cost(target).filter(|_| keeps_open(target))
        };
        let mut ranked: Vec<(u32, Cell)> = maze
            .free_cells()
            .filter_map(|c| Some((cost(c)?, c)))
            .collect();
        ranked.sort_unstable();
        let best = ranked
            .iter()
            .take(PARKING_CANDIDATES)
            .copied()
            .find(|&(_, c)| keeps_open(c))
            .or_else(|| ranked.first().copied())?;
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
        let mut points = vec![req.start; self.depart + 1];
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
            // Late at the cruise: faster, in two steps that both leave the tracker headroom.
            let mut path = search(self.profile.cruise);
            let late = |p: &Option<Vec<[f64; 2]>>| {
                leg.visit.is_some() && p.as_ref().is_none_or(|l| t0 + l.len() - 1 > leg.arrive_by)
            };
            for speed in self.hurry(req.speed_bound) {
                if !late(&path) || speed <= self.profile.cruise {
                    break;
                }
                if let Some(fast) = search(speed)
                    && path.as_ref().is_none_or(|l| fast.len() < l.len())
                {
                    path = Some(fast);
                }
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
