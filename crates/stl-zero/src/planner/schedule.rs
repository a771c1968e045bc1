//! Scheduling sub-tasks in time: an order of the visits and a target time for each, as a
//! simple temporal network (difference constraints) solved by Floyd-Warshall.
//!
//! Each visit has three time points: its anchor `tau` (the witness time of its `F`), its
//! arrival `T` and its departure `E`. Reach: `tau` in the window, `T = E = tau`. Stay `[a,b]`:
//! `T <= a`, `E >= b`. Reach-then-stay `[a,b]`, `[c,d]`: `tau` in `[a,b]`, `T = tau + c`,
//! `E = tau + d`. A sequence step's window is relative to its parent's `tau`. Consecutive visits
//! in the chosen order satisfy `T_next - E_prev >= travel`. Feasible orders are tried from the
//! one sorted by window start; times are fixed visit by visit at the middle of what the
//! constraints leave (the middle of the slack).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use stl_branch::{Decomposition, TaskKind};
use stl_core::Interval;
use stl_maze::Maze;

use super::seams::{AvoidWindow, TravelTime, Visit, rect_contains};

/// The anchor and visit times chosen for one sub-task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduledTask {
    /// The sub-task's id in the decomposition.
    pub task: usize,
    /// The visit's number among the decomposition's visits (its key in [`TravelOverrides`]).
    pub visit: usize,
    /// Its region.
    pub region: String,
    /// Anchor (witness) time.
    pub anchor: usize,
    /// Latest arrival.
    pub arrive_by: usize,
    /// Departure.
    pub depart: usize,
}

/// A schedule: visits in order and the avoid windows that apply.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Visits in the order they happen.
    pub visits: Vec<Visit>,
    /// The sub-tasks' times, in visit order.
    pub tasks: Vec<ScheduledTask>,
    /// Regions to keep out of, with absolute windows.
    pub avoid: Vec<AvoidWindow>,
}

#[derive(Clone, Debug)]
enum Kind {
    Reach(Interval),
    Stay(Interval),
    ReachStay(Interval, Interval),
}

#[derive(Clone, Debug)]
struct Spec {
    task: usize,
    region: String,
    target: [f64; 2],
    kind: Kind,
    /// Spec index of the parent (windows relative to its anchor).
    parent: Option<usize>,
    corridor: Option<String>,
    hold_out: Option<String>,
}

/// Travel-time overrides learned from generated legs: `(from spec or None for the start, to)`.
pub type TravelOverrides = HashMap<(Option<usize>, usize), f64>;

const INF: i64 = i64::MAX / 4;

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

fn region_target(maze: &Maze, name: &str) -> Result<[f64; 2], String> {
    let r = maze
        .region(name)
        .ok_or_else(|| format!("unknown region `{name}`"))?;
    let (lo, hi) = (r.rect.min(), r.rect.max());
    let mid = stl_maze::Cell::new((lo.row + hi.row) / 2, (lo.col + hi.col) / 2);
    Ok(maze.centre_of(mid))
}

fn point_in_region(maze: &Maze, name: &str, p: [f64; 2]) -> bool {
    maze.cell_of(p)
        .is_some_and(|c| rect_contains(maze, name, c))
}

/// Builds the schedule for a decomposition, or says why none exists.
pub fn schedule(
    d: &Decomposition,
    maze: &Maze,
    start: [f64; 2],
    travel: &dyn TravelTime,
    overrides: &TravelOverrides,
    max_horizon: usize,
) -> Result<Schedule, String> {
    // Visits from the reach-like sub-tasks.
    let mut specs: Vec<Spec> = Vec::new();
    let mut spec_of_task: HashMap<usize, usize> = HashMap::new();
    let mut avoid_tasks = Vec::new();
    for t in &d.tasks {
        let parent = match t.after {
            Some(a) => Some(*spec_of_task.get(&a.parent).ok_or_else(|| {
                format!(
                    "sub-task {} depends on a sub-task that is not a visit",
                    t.id
                )
            })?),
            None => None,
        };
        let window = t.local_interval();
        let (kind, corridor, hold_out) = match &t.kind {
            TaskKind::Reach => (Kind::Reach(window), None, None),
            TaskKind::Stay => (Kind::Stay(window), None, None),
            TaskKind::ReachStay { stay } => (Kind::ReachStay(window, *stay), None, None),
            TaskKind::Until { hold, inside } => {
                if *inside {
                    (Kind::Reach(window), Some(hold.clone()), None)
                } else {
                    (Kind::Reach(window), None, Some(hold.clone()))
                }
            }
            TaskKind::Avoid => {
                avoid_tasks.push((t.region.clone(), window, parent));
                continue;
            }
        };
        spec_of_task.insert(t.id, specs.len());
        specs.push(Spec {
            task: t.id,
            region: t.region.clone(),
            target: region_target(maze, &t.region)?,
            kind,
            parent,
            corridor,
            hold_out,
        });
    }
    let n = specs.len();
    // Travel estimates, batched: start -> k, then j -> k.
    let mut pairs = Vec::with_capacity(n * (n + 1));
    for s in &specs {
        pairs.push((start, s.target));
    }
    for a in &specs {
        for b in &specs {
            pairs.push((a.target, b.target));
        }
    }
    let est = travel.estimate(maze, &pairs);
    let travel_steps = |from: Option<usize>, to: usize| -> Option<i64> {
        let p = from.map_or(start, |j| specs[j].target);
        if point_in_region(maze, &specs[to].region, p) {
            return Some(0);
        }
        if let Some(v) = overrides.get(&(from, to)) {
            return Some(v.ceil() as i64);
        }
        let e = match from {
            None => est[to],
            Some(j) => est[n + j * n + to],
        };
        e.map(|v| v.ceil() as i64)
    };

    let mut order: Vec<usize> = (0..n).collect();
    let start_of = |k: usize| -> usize {
        let mut s = 0;
        let mut cur = Some(k);
        while let Some(c) = cur {
            s += match specs[c].kind {
                Kind::Reach(i) | Kind::Stay(i) | Kind::ReachStay(i, _) => i.start(),
            };
            cur = specs[c].parent;
        }
        s
    };
    order.sort_by_key(|k| (specs[*k].corridor.is_none(), start_of(*k), *k));
    const MAX_ORDERS: usize = 5040;
    let mut tried = 0;
    // The reason the natural (sorted) order failed is the one worth reporting.
    let mut first_reason: Option<String> = None;
    loop {
        tried += 1;
        match try_order(&specs, &order, &travel_steps, max_horizon) {
            Ok(times) => return Ok(build(&specs, &order, &times, &avoid_tasks)),
            Err(r) => {
                first_reason.get_or_insert(r);
            }
        }
        if tried >= MAX_ORDERS || !next_permutation(&mut order) {
            break;
        }
    }
    if n == 0 {
        return Ok(build(&specs, &order, &[], &avoid_tasks));
    }
    Err(first_reason.unwrap_or_else(|| "no order of the visits fits the windows".into()))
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
    specs: &[Spec],
    order: &[usize],
    travel: &dyn Fn(Option<usize>, usize) -> Option<i64>,
    max_horizon: usize,
) -> Result<Times, String> {
    let n = specs.len();
    // Corridor visits must come first; parents before children.
    for (pos, &k) in order.iter().enumerate() {
        if specs[k].corridor.is_some() && pos > 0 {
            return Err("an in(R) until must be the first visit".into());
        }
        if let Some(p) = specs[k].parent
            && !order[..pos].contains(&p)
        {
            return Err("a sequence step before its parent".into());
        }
    }
    let (tau, arr, dep) = (
        |k: usize| 1 + 3 * k,
        |k: usize| 2 + 3 * k,
        |k: usize| 3 + 3 * k,
    );
    let mut stn = Stn::new(1 + 3 * n);
    let h = max_horizon as i64;
    for (k, s) in specs.iter().enumerate() {
        let base = s.parent.map_or(0, tau);
        stn.le(0, arr(k), 0);
        stn.le(arr(k), dep(k), 0);
        stn.le(dep(k), 0, h);
        match s.kind {
            Kind::Reach(i) => {
                stn.le(tau(k), base, i.end() as i64);
                stn.le(base, tau(k), -(i.start() as i64));
                stn.eq(arr(k), tau(k), 0);
                stn.eq(dep(k), tau(k), 0);
            }
            Kind::Stay(i) => {
                stn.le(arr(k), base, i.start() as i64);
                stn.le(base, dep(k), -(i.end() as i64));
                stn.eq(tau(k), arr(k), 0);
            }
            Kind::ReachStay(i, stay) => {
                stn.le(tau(k), base, i.end() as i64);
                stn.le(base, tau(k), -(i.start() as i64));
                stn.eq(arr(k), tau(k), stay.start() as i64);
                stn.eq(dep(k), tau(k), stay.end() as i64);
            }
        }
    }
    let mut prev: Option<usize> = None;
    for &k in order {
        let t = travel(prev, k).ok_or_else(|| format!("{} is unreachable", specs[k].region))?;
        match prev {
            None => stn.le(0, arr(k), -t),
            Some(p) => stn.le(dep(p), arr(k), -t),
        }
        prev = Some(k);
    }
    if !stn.solve() {
        return Err("the windows leave too little time for the travel between visits".into());
    }
    let mut times = vec![(0, 0, 0); n];
    for &k in order {
        let (lo, hi) = stn.range(tau(k));
        let v = lo + (hi - lo) / 2;
        if !stn.fix(tau(k), v) {
            return Err("inconsistent schedule".into());
        }
        let (_, a_hi) = stn.range(arr(k));
        if !stn.fix(arr(k), a_hi) {
            return Err("inconsistent schedule".into());
        }
        let (d_lo, _) = stn.range(dep(k));
        if !stn.fix(dep(k), d_lo) {
            return Err("inconsistent schedule".into());
        }
        times[k] = (v, a_hi, d_lo);
    }
    Ok(times)
}

fn build(
    specs: &[Spec],
    order: &[usize],
    times: &[(i64, i64, i64)],
    avoid_tasks: &[(String, Interval, Option<usize>)],
) -> Schedule {
    let mut visits = Vec::with_capacity(order.len());
    let mut tasks = Vec::with_capacity(order.len());
    let mut avoid = Vec::new();
    for &k in order {
        let s = &specs[k];
        let (tau, arr, dep) = times[k];
        visits.push(Visit {
            region: s.region.clone(),
            target: s.target,
            arrive_by: arr as usize,
            depart: dep as usize,
            corridor: s.corridor.clone(),
        });
        tasks.push(ScheduledTask {
            task: s.task,
            visit: k,
            region: s.region.clone(),
            anchor: tau as usize,
            arrive_by: arr as usize,
            depart: dep as usize,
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
        tasks,
        avoid,
    }
}
