//! Scheduling sub-tasks in time: an order of the visits and a target time for each, as a
//! simple temporal network (difference constraints) solved by Floyd-Warshall.
//!
//! Each visit has three time points: its anchor `tau` (the witness time of its `F`), its
//! arrival `T` and its departure `E`. Reach: `tau` in the window, `T = E = tau`. Stay `[a,b]`:
//! `T <= a`, `E >= b`. Reach-then-stay `[a,b]`, `[c,d]`: `tau` in `[a,b]`, `T = tau + c`,
//! `E = tau + d`. A sequence step's window is relative to its parent's `tau`. Consecutive visits
//! in the chosen order satisfy `T_next - E_prev >= travel`. The visits of a recurrence keep their
//! order with anchors at most its gap apart. Feasible orders are tried from the
//! one sorted by window start; times are fixed visit by visit at the middle of what the
//! constraints leave (the middle of the slack).
//!
//! A leg's travel is a range `[fast, typical]` ([`crate::LegTime`]). Every order is first tried
//! with the typical durations; only when none fits are the orders tried again with each leg
//! at `fast + alpha (typical - fast)`, `alpha` the largest in `[0, 1]` that fits (bisection), so
//! legs are hurried only as much as the windows need and never below their fast time. When
//! even the fast times leave no schedule, the error names the first visit of the natural order
//! that they make late, its window and the steps missing.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use stl_branch::{Decomposition, SubTaskKind};
use stl_core::Interval;
use stl_maze::Maze;

use crate::error::{ScheduleError, Shortfall};
use crate::seams::{AvoidWindow, TravelTime, Visit, rect_contains};

/// A schedule: visits in order and the avoid windows that apply.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Visits in the order they happen, with their times.
    pub visits: Vec<Visit>,
    /// Regions to keep out of, with absolute windows.
    pub avoid: Vec<AvoidWindow>,
    /// How hurried its legs are.
    #[serde(default)]
    pub hurry: Hurry,
}

/// How much a schedule hurries its legs: the pass of the scheduler that found it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hurry {
    /// Every leg at its typical time.
    #[default]
    Typical,
    /// Legs hurried toward their fast times (to the targets).
    Hurried,
    /// Legs hurried toward the fast times to the regions' edges: a visit is entered in time,
    /// its target reached after (the tightest windows).
    ToTheEdge,
}

/// A visit's timing constraint, relative to its parent's anchor (or to 0).
#[derive(Clone, Debug)]
enum VisitWindow {
    Reach(Interval),
    Stay(Interval),
    ReachStay(Interval, Interval),
}

#[derive(Clone, Debug)]
struct VisitSpec {
    task: usize,
    region: String,
    target: [f64; 2],
    window: VisitWindow,
    /// Spec index of the parent (windows relative to its anchor).
    parent: Option<usize>,
    corridor: Option<String>,
    hold_out: Option<String>,
    /// A recurring visit: the spec of the visit before it and the most steps between their
    /// anchors.
    follows: Option<(usize, i64)>,
    /// A response's trigger: its time is fixed at the earliest the constraints allow, so that
    /// the robot does not wait in the trigger region (every step there asks for the response).
    prompt: bool,
}

/// Travel-time overrides learned from generated legs: `(from spec or None for the start, to)`.
pub type TravelOverrides = HashMap<(Option<usize>, usize), f64>;

const INF: i64 = i64::MAX / 4;

#[derive(Clone)]
struct Stn {
    n: usize,
    d: Vec<i64>,
}

impl Stn {
    fn new(n: usize) -> Self {
        let mut d = vec![INF; n * n];
        for i in 0..n {
            d[i * n + i] = 0;
        }
        Stn { n, d }
    }

    /// `x - y <= w`.
    fn le(&mut self, x: usize, y: usize, w: i64) {
        let k = y * self.n + x;
        self.d[k] = self.d[k].min(w);
    }

    fn eq(&mut self, x: usize, y: usize, w: i64) {
        self.le(x, y, w);
        self.le(y, x, -w);
    }

    /// All-pairs shortest paths; `false` on a negative cycle (infeasible).
    fn solve(&mut self) -> bool {
        let n = self.n;
        for k in 0..n {
            for i in 0..n {
                let dik = self.d[i * n + k];
                if dik >= INF {
                    continue;
                }
                for j in 0..n {
                    let dkj = self.d[k * n + j];
                    if dkj < INF && dik + dkj < self.d[i * n + j] {
                        self.d[i * n + j] = dik + dkj;
                    }
                }
            }
        }
        (0..n).all(|i| self.d[i * n + i] >= 0)
    }

    /// Feasible range of node `x` (origin is node 0).
    fn range(&self, x: usize) -> (i64, i64) {
        let n = self.n;
        (-self.d[x * n], self.d[x])
    }

    /// Fixes `x = v` and re-propagates (incrementally: two new edges through `x`).
    fn fix(&mut self, x: usize, v: i64) -> bool {
        self.le(x, 0, v);
        self.le(0, x, -v);
        let n = self.n;
        for (a, b) in [(0, x), (x, 0)] {
            let w = self.d[a * n + b];
            for i in 0..n {
                let dia = self.d[i * n + a];
                if dia >= INF {
                    continue;
                }
                for j in 0..n {
                    let dbj = self.d[b * n + j];
                    if dbj < INF && dia + w + dbj < self.d[i * n + j] {
                        self.d[i * n + j] = dia + w + dbj;
                    }
                }
            }
        }
        (0..n).all(|i| self.d[i * n + i] >= 0)
    }
}

fn region_target(maze: &Maze, name: &str) -> Result<[f64; 2], ScheduleError> {
    let r = maze
        .region(name)
        .ok_or_else(|| ScheduleError::UnknownRegion {
            region: name.to_string(),
        })?;
    let (lo, hi) = (r.rect.min(), r.rect.max());
    let mid = stl_maze::Cell::new((lo.row + hi.row) / 2, (lo.col + hi.col) / 2);
    Ok(maze.centre_of(mid))
}

/// Steps a robot braking to a stop at `target` (the region's target) spends inside the region
/// after crossing its edge, at the least: the shallowest depth of the target inside the box,
/// covered while braking from `speed_bound` at the nominal deceleration. A visit counts from
/// the step the region is entered, so a leg's fast time is taken to the edge, not the target.
fn entry_steps(maze: &Maze, name: &str, target: [f64; 2], speed_bound: f64) -> f64 {
    let Some(r) = maze.region(name) else {
        return 0.0;
    };
    let s = maze.cell_size();
    let (lo, hi) = (r.rect.min(), r.rect.max());
    // The box in world coordinates: columns along x, rows along y.
    let (x0, x1) = (lo.col as f64 * s, (hi.col + 1) as f64 * s);
    let (y0, y1) = (lo.row as f64 * s, (hi.row + 1) as f64 * s);
    let depth = (target[0] - x0)
        .min(x1 - target[0])
        .min(target[1] - y0)
        .min(y1 - target[1])
        .max(0.0);
    let a = crate::tuning::NOMINAL_ACCEL;
    let v = speed_bound.max(0.0);
    let braking = v * v / (2.0 * a);
    if depth <= braking {
        (2.0 * depth / a).sqrt()
    } else {
        v / a + (depth - braking) / v.max(f64::MIN_POSITIVE)
    }
}

fn point_in_region(maze: &Maze, name: &str, p: [f64; 2]) -> bool {
    maze.cell_of(p)
        .is_some_and(|c| rect_contains(maze, name, c))
}

/// The limits a schedule keeps and what it may assume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScheduleOptions {
    /// No visit ends after this step.
    pub max_horizon: usize,
    /// The fastest cruise a leg's fast time may assume, metres per step.
    pub speed_bound: f64,
    /// Steps taken off both ends of the first leg's range (a robot already moving), at least 0.
    pub head_start: f64,
}

impl Default for ScheduleOptions {
    fn default() -> Self {
        ScheduleOptions {
            max_horizon: crate::DEFAULT_MAX_HORIZON,
            speed_bound: crate::DEFAULT_SPEED_BOUND,
            head_start: 0.0,
        }
    }
}

/// Builds the schedule for a decomposition, or says why none exists.
pub fn schedule(
    d: &Decomposition,
    maze: &Maze,
    start: [f64; 2],
    travel: &dyn TravelTime,
    overrides: &TravelOverrides,
    options: &ScheduleOptions,
) -> Result<Schedule, ScheduleError> {
    let (max_horizon, speed_bound) = (options.max_horizon, options.speed_bound);
    let (specs, avoid_tasks) = visit_specs(d, maze, speed_bound)?;
    let n = specs.len();
    let legs = LegTimes::new(maze, start, &specs, travel, overrides, options);
    let travel_steps = |from: Option<usize>, to: usize| legs.steps(from, to, false);
    let edge_steps = |from: Option<usize>, to: usize| legs.steps(from, to, true);

    let natural = natural_order(&specs);
    if n == 0 {
        return Ok(build(&specs, &natural, &[], &avoid_tasks, Hurry::Typical));
    }
    // Typical times, then legs hurried toward their fast times, then toward the fast times at
    // the regions' edges: each pass only when the ones before found no schedule, so that a
    // schedule that fits with less hurry keeps it. Without a leg that can be hurried a pass
    // would repeat the one before.
    type Legs<'a> = &'a dyn Fn(Option<usize>, usize) -> Option<LegSteps>;
    let can_hurry = |legs: Legs<'_>| {
        (0..n).any(|to| {
            std::iter::once(None)
                .chain((0..n).map(Some))
                .any(|from| legs(from, to).is_some_and(|l| l.fast < l.typical))
        })
    };
    let hurried = can_hurry(&travel_steps);
    let to_the_edge = can_hurry(&edge_steps);
    let mut passes: Vec<(Legs<'_>, Hurry)> = vec![(&travel_steps, Hurry::Typical)];
    if hurried {
        passes.push((&travel_steps, Hurry::Hurried));
    }
    if to_the_edge {
        passes.push((&edge_steps, Hurry::ToTheEdge));
    }
    let last = passes.len() - 1;
    // The reason the natural (sorted) order failed with the fast times is the one worth
    // reporting: it says how much time is missing however much the legs are hurried.
    let mut first_reason: Option<ScheduleError> = None;
    for (k, &(legs, hurry)) in passes.iter().enumerate() {
        let mut order = natural.clone();
        let mut tried = 0;
        loop {
            tried += 1;
            match try_order(&specs, &order, legs, max_horizon, hurry) {
                Ok(times) => return Ok(build(&specs, &order, &times, &avoid_tasks, hurry)),
                Err(r) if k == last => {
                    first_reason.get_or_insert(r);
                }
                Err(_) => {}
            }
            if tried >= MAX_ORDERS || !next_permutation(&mut order) {
                break;
            }
        }
    }
    Err(first_reason.unwrap_or(ScheduleError::TooLittleTime { shortfall: None }))
}

/// Visit orders a schedule tries at most per pass (7!).
const MAX_ORDERS: usize = 5040;

/// The visits in the order tried first: those inside an until's corridor first, then by the
/// start of their window (their parents' starts added), then by index.
fn natural_order(specs: &[VisitSpec]) -> Vec<usize> {
    let start_of = |k: usize| -> usize {
        let mut s = 0;
        let mut cur = Some(k);
        while let Some(c) = cur {
            s += match specs[c].window {
                VisitWindow::Reach(i) | VisitWindow::Stay(i) | VisitWindow::ReachStay(i, _) => {
                    i.start()
                }
            };
            cur = specs[c].parent;
        }
        s
    };
    let mut order: Vec<usize> = (0..specs.len()).collect();
    order.sort_by_key(|k| (specs[*k].corridor.is_none(), start_of(*k), *k));
    order
}

/// An avoid sub-task: its region, its window (relative to its parent's anchor) and the spec
/// of that parent.
type AvoidTask = (String, Interval, Option<usize>);

/// The visits of the reach-like sub-tasks of `d` (their windows, parents, corridors, the
/// gaps of a recurrence, a response counted from its trigger's entry) and its avoid sub-tasks.
fn visit_specs(
    d: &Decomposition,
    maze: &Maze,
    speed_bound: f64,
) -> Result<(Vec<VisitSpec>, Vec<AvoidTask>), ScheduleError> {
    let mut specs: Vec<VisitSpec> = Vec::new();
    let mut spec_of_task: HashMap<usize, usize> = HashMap::new();
    let mut avoid_tasks = Vec::new();
    let responses: Vec<usize> = d
        .patterns
        .iter()
        .filter(|p| p.kind == stl_branch::PatternKind::Response)
        .flat_map(|p| p.tasks.iter().copied())
        .collect();
    for t in &d.tasks {
        let parent = match t.after {
            Some(a) => Some(
                *spec_of_task
                    .get(&a.parent)
                    .ok_or(ScheduleError::DetachedStep { task: t.id })?,
            ),
            None => None,
        };
        let mut window = t.local_interval();
        if let (Some(p), true) = (parent, responses.contains(&t.id)) {
            // The response counts from the step the robot enters the trigger, before it
            // reaches the trigger's target (the parent's anchor).
            let trigger = &specs[p];
            let entry =
                entry_steps(maze, &trigger.region, trigger.target, speed_bound).ceil() as usize;
            window = Interval::new(
                window.start(),
                window.end().saturating_sub(entry).max(window.start()),
            )
            .expect("start <= max(start, end)");
            specs[p].prompt = true;
        }
        let (window, corridor, hold_out) = match &t.kind {
            SubTaskKind::Reach => (VisitWindow::Reach(window), None, None),
            SubTaskKind::Stay => (VisitWindow::Stay(window), None, None),
            SubTaskKind::ReachStay { stay } => (VisitWindow::ReachStay(window, *stay), None, None),
            SubTaskKind::Until { hold, inside } => {
                if *inside {
                    (VisitWindow::Reach(window), Some(hold.clone()), None)
                } else {
                    (VisitWindow::Reach(window), None, Some(hold.clone()))
                }
            }
            SubTaskKind::Avoid => {
                avoid_tasks.push((t.region.clone(), window, parent));
                continue;
            }
        };
        let follows = d
            .recurs_after(t.id)
            .and_then(|(prev, gap)| Some((*spec_of_task.get(&prev)?, gap as i64)));
        spec_of_task.insert(t.id, specs.len());
        specs.push(VisitSpec {
            task: t.id,
            region: t.region.clone(),
            target: region_target(maze, &t.region)?,
            window,
            parent,
            corridor,
            hold_out,
            follows,
            prompt: false,
        });
    }
    Ok((specs, avoid_tasks))
}

/// The travel of every leg a schedule may take (from the start or a visit's target to a
/// visit), estimated in one batch, with the head start of a moving robot and the durations
/// that generated legs were seen to take.
struct LegTimes<'a> {
    maze: &'a Maze,
    start: [f64; 2],
    specs: &'a [VisitSpec],
    /// Start -> k at `k`, then j -> k at `n + j n + k`.
    estimates: Vec<Option<crate::LegTime>>,
    head_start: f64,
    speed_bound: f64,
    overrides: &'a TravelOverrides,
}

impl<'a> LegTimes<'a> {
    fn new(
        maze: &'a Maze,
        start: [f64; 2],
        specs: &'a [VisitSpec],
        travel: &dyn TravelTime,
        overrides: &'a TravelOverrides,
        options: &ScheduleOptions,
    ) -> Self {
        let n = specs.len();
        let mut pairs = Vec::with_capacity(n * (n + 1));
        for s in specs {
            pairs.push((start, s.target));
        }
        for a in specs {
            for b in specs {
                pairs.push((a.target, b.target));
            }
        }
        let estimates = travel.estimate_range(maze, &pairs, options.speed_bound);
        let head_start = if options.head_start.is_finite() {
            options.head_start.max(0.0)
        } else {
            0.0
        };
        LegTimes {
            maze,
            start,
            specs,
            estimates,
            head_start,
            speed_bound: options.speed_bound,
            overrides,
        }
    }

    /// The leg from visit `from` (the start when `None`) to visit `to`; `None` when it has no
    /// estimate. With `edge`, the fast time ends where the region is entered (a visit counts
    /// from there), not at its target: tried last, when the windows leave no room otherwise.
    fn steps(&self, from: Option<usize>, to: usize, edge: bool) -> Option<LegSteps> {
        let (maze, specs) = (self.maze, self.specs);
        let p = from.map_or(self.start, |j| specs[j].target);
        if point_in_region(maze, &specs[to].region, p) {
            return Some(LegSteps {
                fast: 0,
                typical: 0,
            });
        }
        let n = specs.len();
        let e = match from {
            None => self.estimates[to],
            Some(j) => self.estimates[n + j * n + to],
        }?;
        // A robot already moving saves the head start on its first leg.
        let credit = if from.is_none() { self.head_start } else { 0.0 };
        let entry = if edge {
            entry_steps(maze, &specs[to].region, specs[to].target, self.speed_bound)
        } else {
            0.0
        };
        let (mut fast, mut typical) = (
            (e.fast() - credit - entry).max(0.0).ceil() as i64,
            (e.typical() - credit).max(0.0).ceil() as i64,
        );
        fast = fast.min(typical);
        // A generated leg that arrived late took at least this long: neither end goes below.
        if let Some(v) = self.overrides.get(&(from, to)) {
            let v = v.ceil() as i64;
            fast = fast.max(v);
            typical = typical.max(v);
        }
        Some(LegSteps { fast, typical })
    }
}

/// A leg's travel in whole steps.
#[derive(Clone, Copy, Debug)]
struct LegSteps {
    fast: i64,
    typical: i64,
}

impl LegSteps {
    /// `fast + alpha (typical - fast)`, rounded up.
    fn at(self, alpha: f64) -> i64 {
        self.fast + ((self.typical - self.fast) as f64 * alpha).ceil() as i64
    }
}

fn next_permutation(v: &mut [usize]) -> bool {
    if v.len() < 2 {
        return false;
    }
    let mut i = v.len() - 1;
    while i > 0 && v[i - 1] >= v[i] {
        i -= 1;
    }
    if i == 0 {
        return false;
    }
    let mut j = v.len() - 1;
    while v[j] <= v[i - 1] {
        j -= 1;
    }
    v.swap(i - 1, j);
    v[i..].reverse();
    true
}

/// Anchor, arrival and departure per spec.
type Times = Vec<(i64, i64, i64)>;

fn try_order(
    specs: &[VisitSpec],
    order: &[usize],
    travel: &dyn Fn(Option<usize>, usize) -> Option<LegSteps>,
    max_horizon: usize,
    hurry: Hurry,
) -> Result<Times, ScheduleError> {
    check_order(specs, order)?;
    let stn = window_network(specs, max_horizon);
    let mut prev: Option<usize> = None;
    let mut legs = Vec::with_capacity(specs.len());
    for &k in order {
        let t = travel(prev, k).ok_or_else(|| ScheduleError::Unreachable {
            region: specs[k].region.clone(),
        })?;
        legs.push(t);
        prev = Some(k);
    }
    // The network with every leg at `alpha` of its range (1: typical), solved; `None` when
    // infeasible.
    let with_legs = |alpha: f64| -> Option<Stn> {
        let mut stn = stn.clone();
        let mut prev: Option<usize> = None;
        for (&k, leg) in order.iter().zip(&legs) {
            let t = leg.at(alpha);
            match prev {
                None => stn.le(0, arr(k), -t),
                Some(p) => stn.le(dep(p), arr(k), -t),
            }
            prev = Some(k);
        }
        stn.solve().then_some(stn)
    };
    // Typical: every leg its typical time. Hurried (to the targets or the edges): every leg
    // the same share `alpha` of the way from its typical time down to its fast time, the
    // largest share that fits.
    let solved = match hurry {
        Hurry::Typical => with_legs(1.0),
        Hurry::Hurried | Hurry::ToTheEdge => with_legs(0.0).map(|fastest| {
            let (mut lo, mut hi, mut best) = (0.0, 1.0, fastest);
            for _ in 0..7 {
                let mid = 0.5 * (lo + hi);
                match with_legs(mid) {
                    Some(s) => {
                        lo = mid;
                        best = s;
                    }
                    None => hi = mid,
                }
            }
            best
        }),
    };
    let Some(stn) = solved else {
        let alpha = if hurry == Hurry::Typical { 1.0 } else { 0.0 };
        let steps: Vec<i64> = legs.iter().map(|l| l.at(alpha)).collect();
        return Err(ScheduleError::TooLittleTime {
            shortfall: shortfall(specs, order, &steps),
        });
    };
    fixed_times(stn, specs, order)
}

/// The network's time point of visit `k`'s anchor (its reach step).
fn tau(k: usize) -> usize {
    1 + 3 * k
}

/// The network's time point of visit `k`'s arrival.
fn arr(k: usize) -> usize {
    2 + 3 * k
}

/// The network's time point of visit `k`'s departure.
fn dep(k: usize) -> usize {
    3 + 3 * k
}

/// Whether `order` may be scheduled at all: a corridor visit only first, parents (and the
/// visits a step follows) before their children.
fn check_order(specs: &[VisitSpec], order: &[usize]) -> Result<(), ScheduleError> {
    for (pos, &k) in order.iter().enumerate() {
        if specs[k].corridor.is_some() && pos > 0 {
            return Err(ScheduleError::CorridorNotFirst);
        }
        if let Some(p) = specs[k].parent.or(specs[k].follows.map(|(p, _)| p))
            && !order[..pos].contains(&p)
        {
            return Err(ScheduleError::StepBeforeParent);
        }
    }
    Ok(())
}

/// The simple temporal network of the visits' windows, without the legs: each visit's anchor
/// within its window (relative to its parent's anchor), its arrival and departure around it,
/// everything within `max_horizon`.
fn window_network(specs: &[VisitSpec], max_horizon: usize) -> Stn {
    let mut stn = Stn::new(1 + 3 * specs.len());
    let h = max_horizon as i64;
    for (k, s) in specs.iter().enumerate() {
        let base = s.parent.map_or(0, tau);
        if let Some((prev, gap)) = s.follows {
            stn.le(tau(k), tau(prev), gap);
            stn.le(tau(prev), tau(k), 0);
        }
        stn.le(0, arr(k), 0);
        stn.le(arr(k), dep(k), 0);
        stn.le(dep(k), 0, h);
        match s.window {
            VisitWindow::Reach(i) => {
                stn.le(tau(k), base, i.end() as i64);
                stn.le(base, tau(k), -(i.start() as i64));
                stn.eq(arr(k), tau(k), 0);
                stn.eq(dep(k), tau(k), 0);
            }
            VisitWindow::Stay(i) => {
                stn.le(arr(k), base, i.start() as i64);
                stn.le(base, dep(k), -(i.end() as i64));
                stn.eq(tau(k), arr(k), 0);
            }
            VisitWindow::ReachStay(i, stay) => {
                stn.le(tau(k), base, i.end() as i64);
                stn.le(base, tau(k), -(i.start() as i64));
                stn.eq(arr(k), tau(k), stay.start() as i64);
                stn.eq(dep(k), tau(k), stay.end() as i64);
            }
        }
    }
    stn
}

/// Each visit's (anchor, arrival, departure) steps from the solved network `stn`, in `order`:
/// a prompt visit's anchor at its earliest, another's in the middle of its range, then the
/// latest arrival and earliest departure that leave it.
fn fixed_times(mut stn: Stn, specs: &[VisitSpec], order: &[usize]) -> Result<Times, ScheduleError> {
    let mut times = vec![(0, 0, 0); specs.len()];
    for &k in order {
        let (lo, hi) = stn.range(tau(k));
        let v = if specs[k].prompt {
            lo
        } else {
            lo + (hi - lo) / 2
        };
        if !stn.fix(tau(k), v) {
            return Err(ScheduleError::Inconsistent);
        }
        let (_, a_hi) = stn.range(arr(k));
        if !stn.fix(arr(k), a_hi) {
            return Err(ScheduleError::Inconsistent);
        }
        let (d_lo, _) = stn.range(dep(k));
        if !stn.fix(dep(k), d_lo) {
            return Err(ScheduleError::Inconsistent);
        }
        times[k] = (v, a_hi, d_lo);
    }
    Ok(times)
}

/// The first visit of `order` that the travel times `legs` (one per visit, in order) make
/// late, by a forward pass of soonest times: each visit arrives as soon as the leg allows (not
/// before its window opens) and leaves as soon as its stay allows. A sequence step's window is
/// placed at its parent's latest anchor, so a reported shortfall holds whatever times the
/// schedule picks; `None` when the order fails through constraints the pass does not see (a
/// later visit's window reaching back, the horizon).
fn shortfall(specs: &[VisitSpec], order: &[usize], legs: &[i64]) -> Option<Shortfall> {
    let n = specs.len();
    let (mut soonest, mut latest) = (vec![0i64; n], vec![0i64; n]);
    let mut ready = 0i64;
    for (pos, (&k, &leg)) in order.iter().zip(legs).enumerate() {
        let s = &specs[k];
        let (lo_base, hi_base) = s.parent.map_or((0, 0), |p| (soonest[p], latest[p]));
        let arrive = ready + leg;
        let at = |base: i64, x: usize| base + x as i64;
        // The arrival's window (at the latest placement), the soonest anchor and arrival, and
        // the soonest departure and the latest anchor.
        let (window, tau, arrival, depart, tau_hi) = match s.window {
            VisitWindow::Reach(i) => {
                let tau = arrive.max(at(lo_base, i.start()));
                let w = (at(hi_base, i.start()), at(hi_base, i.end()));
                (w, tau, tau, tau, w.1)
            }
            VisitWindow::Stay(i) => {
                let w = (0, at(hi_base, i.start()));
                (w, arrive, arrive, arrive.max(at(lo_base, i.end())), w.1)
            }
            VisitWindow::ReachStay(i, stay) => {
                let (c, d) = (stay.start() as i64, stay.end() as i64);
                let tau = (arrive - c).max(at(lo_base, i.start()));
                let w = (at(hi_base, i.start()) + c, at(hi_base, i.end()) + c);
                (w, tau, tau + c, tau + d, at(hi_base, i.end()))
            }
        };
        if arrival > window.1 {
            let interval = Interval::new(window.0.max(0) as usize, window.1.max(0) as usize)
                .expect("a window's start is at most its end");
            return Some(Shortfall {
                visit: pos,
                region: s.region.clone(),
                window: interval,
                earliest: arrival.max(0) as usize,
            });
        }
        soonest[k] = tau;
        latest[k] = tau_hi;
        ready = depart;
    }
    None
}

fn build(
    specs: &[VisitSpec],
    order: &[usize],
    times: &[(i64, i64, i64)],
    avoid_tasks: &[AvoidTask],
    hurry: Hurry,
) -> Schedule {
    let mut visits = Vec::with_capacity(order.len());
    let mut avoid = Vec::new();
    for &k in order {
        let s = &specs[k];
        let (tau, arr, dep) = times[k];
        visits.push(Visit {
            task: s.task,
            key: k,
            region: s.region.clone(),
            target: s.target,
            anchor: tau as usize,
            arrive_by: arr as usize,
            depart: dep as usize,
            corridor: s.corridor.clone(),
        });
        if let Some(h) = &s.hold_out {
            avoid.push(AvoidWindow {
                region: h.clone(),
                window: Interval::new(0, tau as usize).expect("0 <= tau"),
            });
        }
    }
    for (region, window, parent) in avoid_tasks {
        let offset = parent.map_or(0, |p| times[p].0 as usize);
        avoid.push(AvoidWindow {
            region: region.clone(),
            window: window.shift(offset),
        });
    }
    Schedule {
        visits,
        avoid,
        hurry,
    }
}
