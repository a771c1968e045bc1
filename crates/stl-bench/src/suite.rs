//! The benchmark suite: seeded tasks on generated maps, with time windows calibrated from a
//! demonstration so that every task is feasible by construction.
//!
//! For each task a map of the preset's size is generated, five single-cell regions are placed,
//! and a template picks the demonstration's targets. The demonstration is a geometric plan
//! (BFS legs through cell centres, around the regions it must avoid, sampled with the nominal
//! speed profile, dwelling where a stay is needed) executed by the double integrator; the times
//! at which the executed trajectory enters each target give the windows, widened by a margin of
//! `3 + t/6` steps. The demonstration's robustness on the final formula is recorded, and a task
//! whose demonstration does not satisfy it is drawn again.
//!
//! The splits ([`Split`]) differ in the demonstration: the standard one cruises at the nominal
//! 2 m/step; the tight one at the speed bound (3 m/step, corners at 1.5), so its windows ask for
//! more than the nominal cruise and are still feasible by construction; the dynamic one meets 1
//! to 3 map events while it drives (a cell ahead of it closes, or a remaining target moves) and
//! re-routes, so its tasks carry those events and stay feasible after each of them (and, without
//! them, on the initial map). Each event also names the cell the demonstration stood in at its
//! step as its trigger ([`MapEvent::trigger`]): a robot that drives the same way faster meets it
//! where the demonstration did instead of closer to the closed cell or past it.

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_core::{Monitor, MonitorOptions, parse, pnf};
use stl_dynamics::{DynamicsKind, SpeedProfile, Vehicle, follow_polyline};
use stl_maze::{
    Cell, CellRect, MapChange, MapEvent, MapEvents, MapPreset, Maze, perfect_maze, place_regions,
    rooms_with_doors, warehouse,
};

use stl_plan::trajectory_signal;

/// Version of the suite format and generator; bump it when either changes.
pub const SUITE_VERSION: u32 = 1;

/// The task templates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Template {
    /// `F[w] (in(X) | in(Y)) & G[0,H] !in(Z)`.
    ReachAvoid,
    /// `F[w] in(X) | F[w] in(Y)` (the paper's Fig. 3).
    EitherOr2,
    /// `F[w] in(X) | F[w] in(Y) | F[w] in(W)`.
    EitherOr3,
    /// `F[w1] in(X1) & F[w2] (in(X2) | in(Y))`.
    Sequence2,
    /// Three targets in window order, the last an either-or.
    Sequence3,
    /// Four targets in window order, the last an either-or.
    Sequence4,
    /// `F[w] G[0,s] in(X) | F[w] G[0,s] in(Y)`.
    ReachStay,
    /// Door and key: `!in(D) U[w] (in(K1) | in(K2)) & F[w2] in(D)`.
    Until,
    /// A random and/or tree of depth up to 3 over reach and stay tasks.
    RandomTree,
    /// Reach, then at least every `k` steps be at X or Y (X and Y within `k/6` cells):
    /// `F[0,T] in(X) & G[T,T2] F[0,k] (in(X) | in(Y))` (the pattern splits only).
    Recurrence,
    /// Patrol: reach X, then at least every `k` steps visit X and at least every `k` steps visit
    /// Y (neither can be held: the visits alternate), windows from a demonstration that
    /// patrols: `F[0,T] in(X) & G[T,T2] F[0,k] in(X) & G[T,T2] F[0,k] in(Y)` (the pattern
    /// splits only).
    Patrol,
    /// Reach X, and whenever in X reach Y within `k`:
    /// `F[w] in(X) & G[0,H] (in(X) -> F[0,k] in(Y))` (the pattern splits only).
    Response,
}

impl Template {
    /// Every template, in the order tasks cycle through them.
    pub const ALL: [Template; 9] = [
        Template::ReachAvoid,
        Template::EitherOr2,
        Template::EitherOr3,
        Template::Sequence2,
        Template::Sequence3,
        Template::Sequence4,
        Template::ReachStay,
        Template::Until,
        Template::RandomTree,
    ];

    /// The templates of the pattern splits ([`Split::Patterns`], [`Split::PatternsLarge`]).
    pub const PATTERNS: [Template; 3] =
        [Template::Recurrence, Template::Patrol, Template::Response];
}

/// Which demonstration calibrates the windows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// The nominal cruise ([`SpeedProfile::default`]).
    #[default]
    Standard,
    /// The speed bound ([`stl_plan::DEFAULT_SPEED_BOUND`]), corners scaled alike.
    Tight,
    /// The nominal cruise, with 1 to 3 map events (cells blocked on the demonstration's path
    /// ahead of it) that the demonstration re-routes around, each triggered by the cell the
    /// demonstration stood in at its step.
    Dynamic,
    /// The nominal cruise on a map family the learned models never trained on: rooms of 3 x 3
    /// cells joined by one-cell doors ([`rooms_with_doors`]), 9x9 (U), 13x13 (M), 17x17 (L).
    Rooms,
    /// The nominal cruise on braided mazes larger than any in training: 21x21 (U), 31x31 (M),
    /// 41x41 (L).
    Large,
    /// Recurrence and response tasks ([`Template::PATTERNS`]) on the standard split's maps.
    Patterns,
    /// Recurrence and response tasks on the large split's maps (21x21 to 41x41).
    PatternsLarge,
    /// The nominal cruise on building floors larger than any map in training: a warehouse of
    /// 60 x 120 cells (U: racks two cells deep and 10 long between one-cell aisles,
    /// [`warehouse`]), an office floor of 61 x 121 (M: 10 x 20 rooms of 5 x 5 cells joined by
    /// doors, [`rooms_with_doors`]) and a warehouse of 170 x 450 (L: racks 14 long).
    Buildings,
}

impl Split {
    /// Every split.
    pub const ALL: [Split; 8] = [
        Split::Standard,
        Split::Tight,
        Split::Dynamic,
        Split::Rooms,
        Split::Large,
        Split::Patterns,
        Split::PatternsLarge,
        Split::Buildings,
    ];

    /// The templates this split's tasks cycle through.
    pub fn templates(self) -> &'static [Template] {
        match self {
            Split::Patterns | Split::PatternsLarge => &Template::PATTERNS,
            _ => &Template::ALL,
        }
    }

    /// The rows and columns of this split's maps at `preset`'s scale.
    pub fn map_shape(self, preset: MapPreset) -> (usize, usize) {
        let k = match preset {
            MapPreset::U5 => 0,
            MapPreset::M7 => 1,
            MapPreset::L9 => 2,
        };
        let side = match self {
            Split::Standard | Split::Tight | Split::Dynamic | Split::Patterns => preset.size(),
            Split::Rooms => 9 + 4 * k,
            Split::Large | Split::PatternsLarge => 21 + 10 * k,
            Split::Buildings => {
                return [(60, 120), (61, 121), (170, 450)][k];
            }
        };
        (side, side)
    }

    /// A map of this split at `preset`'s scale (cell size 12 m).
    pub fn generate_map(self, preset: MapPreset, seed: u64) -> Result<Maze, stl_maze::MazeError> {
        let (rows, cols) = self.map_shape(preset);
        match self {
            Split::Standard | Split::Tight | Split::Dynamic | Split::Patterns => {
                preset.generate(seed)
            }
            Split::Rooms => {
                let rooms = (rows - 1) / 4;
                rooms_with_doors(rooms, rooms, 3, 12.0, 0.15, seed)
            }
            Split::Large | Split::PatternsLarge => perfect_maze(rows, cols, 12.0, 0.25, seed),
            Split::Buildings => match preset {
                MapPreset::M7 => {
                    rooms_with_doors((rows - 1) / 6, (cols - 1) / 6, 5, 12.0, 0.1, seed)
                }
                MapPreset::U5 => warehouse(rows, cols, 10, 12.0),
                MapPreset::L9 => warehouse(rows, cols, 14, 12.0),
            },
        }
    }

    /// The demonstration's speed profile.
    pub fn demo_profile(self) -> SpeedProfile {
        let nominal = SpeedProfile::default();
        match self {
            Split::Standard
            | Split::Dynamic
            | Split::Rooms
            | Split::Large
            | Split::Patterns
            | Split::PatternsLarge
            | Split::Buildings => nominal,
            Split::Tight => {
                let cruise = stl_plan::DEFAULT_SPEED_BOUND;
                SpeedProfile {
                    cruise,
                    corner: nominal.corner * cruise / nominal.cruise,
                    ..nominal
                }
            }
        }
    }

    /// The name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Split::Standard => "standard",
            Split::Tight => "tight",
            Split::Dynamic => "dynamic",
            Split::Rooms => "rooms",
            Split::Large => "large",
            Split::Patterns => "patterns",
            Split::PatternsLarge => "patterns-large",
            Split::Buildings => "buildings",
        }
    }

    /// The split called `name`.
    pub fn by_name(name: &str) -> Option<Split> {
        Split::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The prefix of its task ids (none for the standard split).
    fn id_prefix(self) -> &'static str {
        match self {
            Split::Standard => "",
            Split::Tight => "T",
            Split::Dynamic => "D",
            Split::Rooms => "R",
            Split::Large => "X",
            Split::Patterns => "P",
            Split::PatternsLarge => "PX",
            Split::Buildings => "B",
        }
    }
}

/// One benchmark task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchTask {
    /// Unique id, `U5-0042` style.
    pub id: String,
    /// The template.
    pub template: Template,
    /// The map, with its regions.
    pub maze: Maze,
    /// Start position.
    pub start: [f64; 2],
    /// The formula.
    pub formula: String,
    /// Robustness of the demonstration (DI execution of the calibrating plan).
    pub demo_robustness: f64,
    /// Map events during execution (the dynamic split; none in the others).
    #[serde(default, skip_serializing_if = "MapEvents::is_empty")]
    pub events: MapEvents,
}

/// A suite for one map size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Suite {
    /// [`SUITE_VERSION`] of the generator that made it.
    pub version: u32,
    /// The paper's scale letter.
    pub scale: String,
    /// Map preset.
    pub preset: MapPreset,
    /// Seed.
    pub seed: u64,
    /// The split (files written before splits existed are standard).
    #[serde(default)]
    pub split: Split,
    /// The tasks.
    pub tasks: Vec<BenchTask>,
}

const STAY: usize = 6;

fn margin(t: usize) -> usize {
    3 + t / 6
}

fn window(t: usize) -> String {
    let m = margin(t);
    format!("[{},{}]", t.saturating_sub(m), t + m)
}

/// One step of a demonstration: go to `region` around the `avoid` regions, dwell `dwell` steps.
struct DemoVisit {
    region: String,
    dwell: usize,
    avoid: Vec<String>,
}

/// The demonstration's reference from `start` through `visits` on `maze`: BFS cell paths
/// around each visit's avoid regions, through cell centres, sampled with `profile`, dwelling
/// `dwell + 2` steps at each target; `None` when a target cannot be reached.
fn demo_reference(
    maze: &Maze,
    start: [f64; 2],
    visits: &[&DemoVisit],
    profile: &SpeedProfile,
) -> Option<Vec<[f64; 2]>> {
    let mut reference = vec![start];
    for v in visits {
        let mut blocked = maze.clone();
        blocked.clear_regions();
        for name in &v.avoid {
            for c in maze.region(name)?.rect.cells() {
                blocked.set_obstacle(c, true).ok()?;
            }
        }
        let here = *reference.last()?;
        let goal = maze.region(&v.region)?.rect.min();
        let path = blocked
            .bfs(blocked.cell_of(here)?)
            .ok()?
            .path_to(&blocked, goal)?;
        let mut pts = vec![here];
        pts.extend(path[1..].iter().map(|c| maze.centre_of(*c)));
        if pts.len() > 1 {
            reference.extend_from_slice(&follow_polyline(&pts, profile)[1..]);
        }
        let last = *reference.last()?;
        reference.extend(std::iter::repeat_n(last, v.dwell + 2));
    }
    let last = *reference.last()?;
    reference.extend(std::iter::repeat_n(last, 10));
    Some(reference)
}

/// The step at which `executed` enters each visit's target (deep enough inside: the cell
/// centre's neighbourhood, so windows are robust), visits in order; `map_at(t)` is the map in
/// force at step `t` (regions may move).
fn entries<'m>(
    map_at: &dyn Fn(usize) -> &'m Maze,
    executed: &[[f64; 2]],
    visits: &[DemoVisit],
) -> Option<Vec<usize>> {
    let mut out = Vec::with_capacity(visits.len());
    let mut from = 0;
    for v in visits {
        let t = (from..executed.len()).find(|&t| {
            let m = map_at(t);
            let Some(r) = m.region(&v.region) else {
                return false;
            };
            let p = executed[t];
            let c = m.centre_of(r.rect.min());
            m.cell_of(p).is_some_and(|cell| r.rect.contains(cell))
                && (p[0] - c[0]).hypot(p[1] - c[1]) < 0.3 * m.cell_size()
        })?;
        out.push(t);
        from = t + v.dwell.max(1);
    }
    Some(out)
}

/// The maps of a run with `events` on `maze`: `(step, map)` from step 0, each in force until the
/// next one's step.
pub fn timeline(maze: &Maze, events: &MapEvents) -> Option<Vec<(usize, Maze)>> {
    let mut maps = vec![(0usize, maze.clone())];
    for e in events.events() {
        let mut m = maps.last()?.1.clone();
        m.apply(&e.change).ok()?;
        match maps.last_mut() {
            Some((s, last)) if *s == e.step => *last = m,
            _ => maps.push((e.step, m)),
        }
    }
    Some(maps)
}

fn map_in_force(maps: &[(usize, Maze)], t: usize) -> &Maze {
    &maps[maps.partition_point(|(s, _)| *s <= t).max(1) - 1].1
}

/// Map events a demonstration should meet: how many, and the seeded choice of their steps and
/// cells.
struct EventDraw {
    wanted: usize,
    rng: ChaCha8Rng,
}

/// Runs the demonstration (executed by the double integrator) and returns the executed
/// trajectory, the entry step of each visit and the map events it met. With events wanted,
/// each is a cell on the demonstration's path ahead of the robot, blocked at a step before the
/// robot gets there, chosen so that every remaining target stays reachable; the demonstration
/// then re-routes from where it is (as a replanning robot would) and the windows come from what
/// it executed, so the task stays feasible by construction after every event.
fn demonstrate(
    maze: &Maze,
    start: [f64; 2],
    visits: &[DemoVisit],
    profile: &SpeedProfile,
    draw: &mut EventDraw,
) -> Option<Demonstration> {
    let all: Vec<&DemoVisit> = visits.iter().collect();
    let mut reference = demo_reference(maze, start, &all, profile)?;
    let di = Vehicle::new(DynamicsKind::DoubleIntegrator);
    let mut executed = di.execute(&reference, None).ok()?.positions();
    let undisturbed = executed.clone();
    let mut maps = vec![(0usize, maze.clone())];
    let mut events = Vec::new();
    let mut earliest = 3;
    // The step of the event before (a trigger fires no earlier).
    let mut since = 0;
    for _ in 0..draw.wanted {
        let done = entries(&|t| map_in_force(&maps, t), &executed, visits)?;
        let last_entry = *done.last()?;
        if last_entry < earliest + 8 {
            break;
        }
        let k = draw
            .rng
            .random_range(earliest..=earliest + (last_entry - earliest) / 3);
        // The visits not entered by step k are re-routed.
        let rest: Vec<&DemoVisit> = visits
            .iter()
            .zip(&done)
            .filter(|(_, t)| **t >= k)
            .map(|(v, _)| v)
            .collect();
        let now = &maps.last()?.1;
        let here = executed[k];
        let changes = candidate_changes(now, &executed, (k, last_entry), &rest, &mut draw.rng);
        let chosen = changes.into_iter().find_map(|change| {
            let mut m = now.clone();
            m.apply(&change).ok()?;
            let tail = demo_reference(&m, here, &rest, profile)?;
            Some((change, m, tail))
        });
        let Some((change, m, tail)) = chosen else {
            break;
        };
        let trigger = trigger_cell(now, &executed, since, k);
        reference.truncate(k);
        reference.extend(tail);
        executed = di.execute(&reference, None).ok()?.positions();
        let event = MapEvent::new(k, change);
        events.push(match trigger {
            Some(cell) => event.with_trigger(cell),
            None => event,
        });
        since = k;
        maps.push((k, m));
        earliest = k + 5;
    }
    // Collision-free on the map in force at every step.
    if (1..executed.len())
        .any(|t| !map_in_force(&maps, t).segment_free(executed[t - 1], executed[t]))
    {
        return None;
    }
    let at = entries(&|t| map_in_force(&maps, t), &executed, visits)?;
    Some(Demonstration {
        executed,
        entries: at,
        events,
        undisturbed,
    })
}

/// The changes an event at step `k` of a demonstration (executed so far as `executed`, its
/// last visit entered at `last_entry`) may make on the map `now`, in the order to try them:
/// blocks of cells on the path ahead and moves of one of the visits `rest` to an open cell
/// elsewhere, six of each, shuffled, blocks first three times in five. Never a region's cell
/// nor one the robot reaches within two steps.
fn candidate_changes(
    now: &Maze,
    executed: &[[f64; 2]],
    (k, last_entry): (usize, usize),
    rest: &[&DemoVisit],
    rng: &mut ChaCha8Rng,
) -> Vec<MapChange> {
    let near: Vec<Cell> = executed[k..=k + 2]
        .iter()
        .filter_map(|p| now.cell_of(*p))
        .collect();
    let open = |c: &Cell| now.is_free(*c) && now.region_at(*c).is_none() && !near.contains(c);
    // A block: a cell on the path ahead. A move: a remaining target to another open cell.
    let mut ahead: Vec<Cell> = executed[k + 3..=last_entry]
        .iter()
        .filter_map(|p| now.cell_of(*p))
        .filter(open)
        .collect();
    ahead.dedup();
    ahead.shuffle(rng);
    let mut elsewhere: Vec<Cell> = now.free_cells().filter(open).collect();
    elsewhere.shuffle(rng);
    let target = rest[rng.random_range(0..rest.len())].region.clone();
    let blocks = ahead
        .into_iter()
        .take(6)
        .map(|c| MapChange::Block { cells: vec![c] });
    let moves = elsewhere
        .into_iter()
        .take(6)
        .map(|c| MapChange::MoveRegion {
            region: target.clone(),
            to: CellRect::single(c),
        });
    if rng.random_bool(0.6) {
        blocks.chain(moves).collect()
    } else {
        moves.chain(blocks).collect()
    }
}

/// The trigger of an event at step `k` of a demonstration that executed `executed` (the
/// previous event at step `since`): the cell it stands in at `k`, so that a robot driving the
/// same way meets the event where the demonstration did, however fast it drives. None when
/// the demonstration had stood in that cell ever since `since` (its start cell, say) or had
/// been in it and left it since then (a route that comes back): a robot would then meet the
/// trigger at another point of its progress.
fn trigger_cell(maze: &Maze, executed: &[[f64; 2]], since: usize, k: usize) -> Option<Cell> {
    let cell = maze.cell_of(executed[k])?;
    let inside = |t: usize| maze.cell_of(executed[t]) == Some(cell);
    // The step it entered the cell it holds at k.
    let entered = (since..=k).rev().take_while(|&t| inside(t)).last()?;
    let came_back = (since..entered).any(inside);
    (entered > since && !came_back).then_some(cell)
}

/// A demonstration's run.
struct Demonstration {
    /// What it executed, re-routing at the events.
    executed: Vec<[f64; 2]>,
    /// The entry step of each visit.
    entries: Vec<usize>,
    /// The map events it met.
    events: Vec<MapEvent>,
    /// What it would have executed with no event (the first plan's execution).
    undisturbed: Vec<[f64; 2]>,
}

#[derive(Clone, Debug)]
enum Tree {
    Leaf { stay: bool, region: String },
    And(Box<Tree>, Box<Tree>),
    Or(Box<Tree>, Box<Tree>),
}

fn random_tree(depth: usize, names: &[String], rng: &mut ChaCha8Rng) -> Tree {
    if depth == 0 || rng.random_bool(0.3) {
        return Tree::Leaf {
            stay: rng.random_bool(0.3),
            region: names.choose(rng).expect("regions").clone(),
        };
    }
    let (l, r) = (
        Box::new(random_tree(depth - 1, names, rng)),
        Box::new(random_tree(depth - 1, names, rng)),
    );
    if rng.random_bool(0.5) {
        Tree::And(l, r)
    } else {
        Tree::Or(l, r)
    }
}

/// The leaves of one satisfying choice (a random disjunct at every `|`).
fn choose_leaves<'a>(t: &'a Tree, rng: &mut ChaCha8Rng, out: &mut Vec<&'a Tree>) {
    match t {
        Tree::Leaf { .. } => out.push(t),
        Tree::And(l, r) => {
            choose_leaves(l, rng, out);
            choose_leaves(r, rng, out);
        }
        Tree::Or(l, r) => choose_leaves(if rng.random_bool(0.5) { l } else { r }, rng, out),
    }
}

fn tree_text(t: &Tree, windows: &dyn Fn(&Tree) -> String) -> String {
    match t {
        Tree::Leaf { stay, region } => {
            let op = if *stay { "G" } else { "F" };
            format!("{op}{} in({region})", windows(t))
        }
        Tree::And(l, r) => format!("({} & {})", tree_text(l, windows), tree_text(r, windows)),
        Tree::Or(l, r) => format!("({} | {})", tree_text(l, windows), tree_text(r, windows)),
    }
}

/// What a draw makes: the formula's text, the demonstration, the map events it met and the
/// demonstration without them.
type Drawn = (String, Vec<[f64; 2]>, Vec<MapEvent>, Vec<[f64; 2]>);

/// The demonstration as the templates call it: the executed trajectory and the entries.
type Demonstrate<'a> =
    dyn FnMut(&Maze, [f64; 2], &[DemoVisit]) -> Option<(Vec<[f64; 2]>, Vec<usize>)> + 'a;

/// Draws one task of `template`; `None` when this draw does not work out (the caller redraws).
fn draw_task(
    template: Template,
    maze: &Maze,
    start: [f64; 2],
    profile: &SpeedProfile,
    events: &mut EventDraw,
    rng: &mut ChaCha8Rng,
) -> Option<Drawn> {
    // Every template runs one demonstration; the events it met go with the task.
    let (mut met, mut undisturbed) = (Vec::new(), Vec::new());
    let mut demonstrate = |maze: &Maze, start: [f64; 2], visits: &[DemoVisit]| {
        let d = demonstrate(maze, start, visits, profile, events)?;
        met = d.events;
        undisturbed = d.undisturbed;
        Some((d.executed, d.entries))
    };
    let (text, demo) = draw_text(template, maze, start, &mut demonstrate, rng)?;
    Some((text, demo, met, undisturbed))
}

/// The formula's text of one draw of `template`, windows from the demonstration.
fn draw_text(
    template: Template,
    maze: &Maze,
    start: [f64; 2],
    demonstrate: &mut Demonstrate<'_>,
    rng: &mut ChaCha8Rng,
) -> Option<(String, Vec<[f64; 2]>)> {
    let mut names: Vec<String> = maze.regions().iter().map(|r| r.name.clone()).collect();
    names.shuffle(rng);
    let visit = demo_visit;
    let visit_avoiding = |r: &str, a: &str| DemoVisit {
        region: r.to_string(),
        dwell: 0,
        avoid: vec![a.to_string()],
    };
    let mut seq = |k: usize| -> Option<(String, Vec<[f64; 2]>)> {
        let visits: Vec<DemoVisit> = names[..k].iter().map(|n| visit(n, 0)).collect();
        let (demo, t) = demonstrate(maze, start, &visits)?;
        let mut parts: Vec<String> = (0..k - 1)
            .map(|i| format!("F{} in({})", window(t[i]), names[i]))
            .collect();
        parts.push(format!(
            "F{} (in({}) | in({}))",
            window(t[k - 1]),
            names[k - 1],
            names[k]
        ));
        Some((parts.join(" & "), demo))
    };
    match template {
        Template::ReachAvoid => {
            let (x, y, z) = (&names[0], &names[1], &names[2]);
            let (demo, t) = demonstrate(maze, start, &[visit_avoiding(x, z)])?;
            let h = t[0] + margin(t[0]) + 10;
            let text = format!("F{} (in({x}) | in({y})) & G[0,{h}] !in({z})", window(t[0]));
            Some((text, demo))
        }
        Template::EitherOr2 | Template::EitherOr3 => {
            let k = if template == Template::EitherOr2 {
                2
            } else {
                3
            };
            let (demo, t) = demonstrate(maze, start, &[visit(&names[0], 0)])?;
            let w = window(t[0]);
            let mut parts: Vec<String> =
                names[..k].iter().map(|n| format!("F{w} in({n})")).collect();
            parts.shuffle(rng);
            Some((parts.join(" | "), demo))
        }
        Template::Sequence2 => seq(2),
        Template::Sequence3 => seq(3),
        Template::Sequence4 => seq(4),
        Template::ReachStay => {
            let (demo, t) = demonstrate(maze, start, &[visit(&names[0], STAY)])?;
            let w = window(t[0]);
            let mut parts = [
                format!("F{w} G[0,{STAY}] in({})", names[0]),
                format!("F{w} G[0,{STAY}] in({})", names[1]),
            ];
            parts.shuffle(rng);
            Some((parts.join(" | "), demo))
        }
        Template::Until => {
            let (door, key, other) = (&names[0], &names[1], &names[2]);
            let (demo, t) = demonstrate(maze, start, &[visit_avoiding(key, door), visit(door, 0)])?;
            let text = format!(
                "!in({door}) U{} (in({key}) | in({other})) & F{} in({door})",
                window(t[0]),
                window(t[1])
            );
            Some((text, demo))
        }
        Template::Recurrence => recurrence_text(maze, start, &names, demonstrate),
        Template::Patrol => patrol_text(maze, start, &names, demonstrate),
        Template::Response => response_text(maze, start, &names, demonstrate),
        Template::RandomTree => random_tree_text(maze, start, &names, demonstrate, rng),
    }
}

/// [`Template::RandomTree`]: a random and/or tree of reach and stay leaves over `names`, its
/// windows from one demonstration that visits the regions of the leaves it chose, once each in
/// a random order (a leaf it did not choose takes a random visit's step).
fn random_tree_text(
    maze: &Maze,
    start: [f64; 2],
    names: &[String],
    demonstrate: &mut Demonstrate<'_>,
    rng: &mut ChaCha8Rng,
) -> Option<(String, Vec<[f64; 2]>)> {
    let tree = random_tree(3, names, rng);
    let mut leaves = Vec::new();
    choose_leaves(&tree, rng, &mut leaves);
    // Visit each chosen region once, in a random order; stays dwell.
    let mut order: Vec<(String, bool)> = Vec::new();
    for l in &leaves {
        if let Tree::Leaf { stay, region } = l {
            match order.iter_mut().find(|(r, _)| r == region) {
                Some(e) => e.1 |= *stay,
                None => order.push((region.clone(), *stay)),
            }
        }
    }
    order.shuffle(rng);
    let visits: Vec<DemoVisit> = order
        .iter()
        .map(|(r, s)| demo_visit(r, if *s { STAY } else { 0 }))
        .collect();
    let (demo, t) = demonstrate(maze, start, &visits)?;
    let entry = |r: &str| order.iter().position(|(n, _)| n == r).map(|k| t[k]);
    let fallback = t[rng.random_range(0..t.len())];
    let windows = |leaf: &Tree| -> String {
        let Tree::Leaf { stay, region } = leaf else {
            return String::new();
        };
        let at = entry(region).unwrap_or(fallback);
        if *stay {
            format!("[{},{}]", at + 1, at + STAY)
        } else {
            window(at)
        }
    };
    Some((tree_text(&tree, &windows), demo))
}

/// [`Template::Recurrence`]: reach X, then X or its nearest region Y at least every k steps.
fn recurrence_text(
    maze: &Maze,
    start: [f64; 2],
    names: &[String],
    demonstrate: &mut Demonstrate<'_>,
) -> Option<(String, Vec<[f64; 2]>)> {
    // Y: the region nearest X; k leaves a round trip between them and some.
    let (x, y, cells) = nearest_pair(maze, names)?;
    let k = 6 * cells + 18;
    let (demo, t) = demonstrate(maze, start, &[demo_visit(&x, 0)])?;
    let from = t[0] + margin(t[0]);
    let text = format!(
        "F[0,{from}] in({x}) & G[{from},{}] F[0,{k}] (in({x}) | in({y}))",
        from + 3 * k
    );
    Some((text, demo))
}

/// [`Template::Patrol`]: X and its nearest region Y each at least every k steps, from a
/// demonstration that drives X, Y, X, ... four times.
fn patrol_text(
    maze: &Maze,
    start: [f64; 2],
    names: &[String],
    demonstrate: &mut Demonstrate<'_>,
) -> Option<(String, Vec<[f64; 2]>)> {
    let (x, y, _) = nearest_pair(maze, names)?;
    let visits: Vec<DemoVisit> = (0..8)
        .map(|v| demo_visit(if v % 2 == 0 { &x } else { &y }, 0))
        .collect();
    let (demo, t) = demonstrate(maze, start, &visits)?;
    // From the first visit of Y to the last of X, each region is seen at most `gap`
    // steps after its previous visit.
    let gap = t.windows(3).map(|w| w[2] - w[0]).max()?;
    let k = gap + margin(gap);
    let text = format!(
        "F[0,{}] in({x}) & G[{},{}] F[0,{k}] in({x}) & G[{},{}] F[0,{k}] in({y})",
        t[1], t[1], t[6], t[1], t[6]
    );
    Some((text, demo))
}

/// [`Template::Response`]: reach X, and whenever in X reach Y within k.
fn response_text(
    maze: &Maze,
    start: [f64; 2],
    names: &[String],
    demonstrate: &mut Demonstrate<'_>,
) -> Option<(String, Vec<[f64; 2]>)> {
    let (x, y) = (&names[0], &names[1]);
    let (demo, t) = demonstrate(maze, start, &[demo_visit(x, 0), demo_visit(y, 0)])?;
    // Every step in X asks for Y within k: the first step in X binds.
    let first_in_x = demo.iter().position(|p| {
        maze.cell_of(*p)
            .zip(maze.region(x))
            .is_some_and(|(c, r)| r.rect.contains(c))
    })?;
    let gap = t[1].checked_sub(first_in_x)?;
    let k = gap + margin(gap);
    let text = format!(
        "F{} in({x}) & G[0,{}] (in({x}) -> F[0,{k}] in({y}))",
        window(t[0]),
        t[1] + margin(t[1])
    );
    Some((text, demo))
}

/// A demonstration's visit of `region`, dwelling `dwell` steps, avoiding nothing.
fn demo_visit(region: &str, dwell: usize) -> DemoVisit {
    DemoVisit {
        region: region.to_string(),
        dwell,
        avoid: Vec::new(),
    }
}

/// The first of `names` and the one nearest it (BFS cells between their first cells), with
/// that distance.
fn nearest_pair(maze: &Maze, names: &[String]) -> Option<(String, String, usize)> {
    let x = names.first()?;
    let reach = maze.bfs(maze.region(x)?.rect.min()).ok()?;
    names[1..]
        .iter()
        .filter_map(|n| {
            let d = reach.distance(maze.region(n)?.rect.min())?;
            Some((n.clone(), d as usize))
        })
        .min_by_key(|(n, d)| (*d, n.clone()))
        .map(|(y, d)| (x.clone(), y, d))
}

/// Generates `n` tasks of the standard split on maps of `preset`, seeded.
///
/// ```
/// let s = stl_bench::suite::generate_suite(stl_maze::MapPreset::U5, 9, 1);
/// assert_eq!(s.tasks.len(), 9);
/// assert!(s.tasks.iter().all(|t| t.demo_robustness > 0.0));
/// ```
pub fn generate_suite(preset: MapPreset, n: usize, seed: u64) -> Suite {
    generate_split(preset, Split::Standard, n, seed)
}

/// Generates `n` tasks of `split` on maps of `preset`, seeded. Both splits draw maps,
/// regions, starts and templates the same way from the seed; a draw whose demonstration fails
/// (a collision at speed, say) is drawn again, so they share most tasks' maps but not all.
///
/// ```
/// use stl_bench::suite::{Split, generate_split};
/// let s = generate_split(stl_maze::MapPreset::U5, Split::Tight, 9, 1);
/// assert!(s.tasks.iter().all(|t| t.id.starts_with("TU5-") && t.demo_robustness > 0.0));
/// ```
pub fn generate_split(preset: MapPreset, split: Split, n: usize, seed: u64) -> Suite {
    let profile = split.demo_profile();
    let mut tasks = Vec::with_capacity(n);
    let mut draw = 0u64;
    // Every template succeeds on most draws; the cap only guards against an endless loop.
    let max_draws = 1000 * (n as u64 + 1);
    while tasks.len() < n && draw < max_draws {
        let k = tasks.len();
        let templates = split.templates();
        let template = templates[k % templates.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(
            seed ^ (preset.size() as u64) << 40 ^ draw.wrapping_mul(0x9E37_79B9),
        );
        draw += 1;
        let Ok(mut maze) = split.generate_map(preset, rng.random()) else {
            continue;
        };
        let free: Vec<Cell> = maze.free_cells().collect();
        let Some(&start_cell) = free.choose(&mut rng) else {
            continue;
        };
        // The U-maze has only 7 or 8 free cells: regions there are only required to differ.
        let separation = if maze.rows() <= 5 { 1 } else { 2 };
        if place_regions(&mut maze, 5, separation, &[start_cell], rng.random()).is_err() {
            continue;
        }
        let start = maze.centre_of(start_cell);
        let mut events = event_draw(split, &mut rng);
        let Some((text, demo, met, undisturbed)) =
            draw_task(template, &maze, start, &profile, &mut events, &mut rng)
        else {
            continue;
        };
        if events.wanted > 0 && met.is_empty() {
            continue;
        }
        let met = MapEvents::new(met);
        // With regions that move, the demonstration must meet the formula with each step's map
        // (robustness is then taken on the final map, for the record only).
        let moved = met
            .events()
            .iter()
            .any(|e| matches!(e.change, MapChange::MoveRegion { .. }));
        let Some(maps) = timeline(&maze, &met) else {
            continue;
        };
        let met_on_changing_map = !moved || demo_satisfied(&text, &demo, &maps);
        // A first plan must exist on the initial map: the demonstration without the events
        // meets the formula there too.
        let first_plan_exists =
            met.is_empty() || demo_robustness(&maze, &text, undisturbed).is_some_and(|r| r > 0.0);
        if !first_plan_exists {
            continue;
        }
        let judged_on = if moved {
            &maps.last().expect("step 0").1
        } else {
            &maze
        };
        let Some(rho) = demo_robustness(judged_on, &text, demo) else {
            continue;
        };
        if met_on_changing_map && (moved || rho > 0.0) {
            tasks.push(BenchTask {
                id: format!(
                    "{}{}{}-{k:04}",
                    split.id_prefix(),
                    preset.scale(),
                    maze.rows()
                ),
                template,
                maze,
                start,
                formula: text,
                demo_robustness: rho,
                events: met,
            });
        }
    }
    Suite {
        version: SUITE_VERSION,
        scale: preset.scale().to_string(),
        preset,
        seed,
        split,
        tasks,
    }
}

/// The map events a task of `split` asks of its demonstration: 1 to 3 for the dynamic split,
/// none for the others. Only the dynamic split draws from `rng` here, so the others keep
/// their tasks.
fn event_draw(split: Split, rng: &mut ChaCha8Rng) -> EventDraw {
    match split {
        Split::Dynamic => {
            let seed: u64 = rng.random();
            EventDraw {
                wanted: 1 + (seed % 3) as usize,
                rng: ChaCha8Rng::seed_from_u64(seed),
            }
        }
        _ => EventDraw {
            wanted: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
        },
    }
}

/// Whether the formula holds on the demonstration with the map of each step.
fn demo_satisfied(text: &str, demo: &[[f64; 2]], maps: &[(usize, Maze)]) -> bool {
    let Ok(f) = parse(text) else { return false };
    let need = f.horizon() + 1;
    let demo = if demo.len() < need {
        let mut d = demo.to_vec();
        d.extend(std::iter::repeat_n(
            *demo.last().expect("non-empty"),
            need - demo.len(),
        ));
        d
    } else {
        demo.to_vec()
    };
    stl_plan::satisfied_on_changing_map(&f, &demo, maps, &MonitorOptions::default())
        .unwrap_or(false)
}

/// Robustness of the formula on the demonstration that calibrated it (held at its end when
/// the formula looks further).
fn demo_robustness(maze: &Maze, text: &str, mut demo: Vec<[f64; 2]>) -> Option<f64> {
    let f = parse(text).ok()?;
    let monitor = Monitor::new(&pnf(&f), maze, MonitorOptions::default()).ok()?;
    let last = *demo.last()?;
    let need = f.horizon() + 1;
    if demo.len() < need {
        demo.extend(std::iter::repeat_n(last, need - demo.len()));
    }
    monitor.robustness(&trajectory_signal(&demo).ok()?).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_template_draws_on_every_preset_and_is_feasible_by_construction() {
        for split in Split::ALL {
            for preset in MapPreset::ALL {
                let templates = split.templates();
                let s = generate_split(preset, split, 2 * templates.len(), 11);
                assert_eq!(
                    (s.tasks.len(), s.split),
                    (2 * templates.len(), split),
                    "{preset:?}"
                );
                for (k, t) in s.tasks.iter().enumerate() {
                    assert_eq!(t.template, templates[k % templates.len()]);
                    assert!(t.demo_robustness > 0.0, "{}: {}", t.id, t.formula);
                    assert!(t.maze.is_free_point(t.start));
                    assert_eq!(t.id.starts_with('T'), split == Split::Tight, "{}", t.id);
                    let (rows, cols) = split.map_shape(preset);
                    assert_eq!((t.maze.rows(), t.maze.cols()), (rows, cols), "{}", t.id);
                    assert!(
                        t.id.contains(&format!("{}{rows}-", preset.scale())),
                        "{}",
                        t.id
                    );
                }
                assert_eq!(
                    s,
                    generate_split(preset, split, 2 * templates.len(), 11),
                    "same seed, same suite"
                );
            }
        }
        assert_eq!(
            generate_suite(MapPreset::M7, 4, 3),
            generate_split(MapPreset::M7, Split::Standard, 4, 3)
        );
    }

    /// The end `b` of the first window `[a,b]` in a formula's text.
    fn first_window_end(text: &str) -> usize {
        let open = text.find('[').unwrap();
        let comma = open + text[open..].find(',').unwrap();
        let close = comma + text[comma..].find(']').unwrap();
        text[comma + 1..close].parse().unwrap()
    }

    #[test]
    fn tight_windows_close_sooner_where_the_draw_is_the_same() {
        // Where both splits drew the same map, start and template, the tight demonstration
        // (3 m/step) enters the first target no later than the nominal one (2 m/step), so its
        // first window closes no later, and strictly sooner on some tasks.
        let (std, tight) = (
            generate_split(MapPreset::L9, Split::Standard, 45, 5),
            generate_split(MapPreset::L9, Split::Tight, 45, 5),
        );
        let mut same = 0;
        let mut sooner = 0;
        for (a, b) in std.tasks.iter().zip(&tight.tasks) {
            if a.maze != b.maze || a.start != b.start || a.template != b.template {
                continue;
            }
            if a.template == Template::RandomTree {
                continue; // its first window may belong to any leaf
            }
            same += 1;
            let (ea, eb) = (first_window_end(&a.formula), first_window_end(&b.formula));
            assert!(eb <= ea, "{}: {} vs {}", a.id, a.formula, b.formula);
            sooner += usize::from(eb < ea);
        }
        assert!(
            same >= 3 && sooner >= 1,
            "same draws {same}, sooner {sooner}"
        );
    }

    #[test]
    fn dynamic_tasks_carry_one_to_three_events_that_apply_in_order() {
        let (mut triggered, mut total) = (0, 0);
        for preset in MapPreset::ALL {
            let s = generate_split(preset, Split::Dynamic, 18, 4);
            assert_eq!(s.tasks.len(), 18, "{preset:?}");
            for t in &s.tasks {
                let n = t.events.events().len();
                assert!((1..=3).contains(&n), "{}: {n} events", t.id);
                assert!(t.events.validate(&t.maze).is_ok(), "{}", t.id);
                // Never at the very start, and at least 5 steps apart.
                let steps: Vec<usize> = t.events.events().iter().map(|e| e.step).collect();
                assert!(steps[0] >= 3 && steps.windows(2).all(|w| w[1] >= w[0] + 5));
                // A trigger is a free cell of the map as it is by then, never one its event
                // closes (the robot stands in it when the event comes).
                let maps = timeline(&t.maze, &t.events).unwrap();
                for e in t.events.events() {
                    if let Some(c) = e.trigger {
                        assert!(map_in_force(&maps, e.step - 1).is_free(c), "{}", t.id);
                        assert!(!e.change.blocked_cells().contains(&c), "{}", t.id);
                    }
                }
                triggered += t
                    .events
                    .events()
                    .iter()
                    .filter(|e| e.trigger.is_some())
                    .count();
                total += n;
            }
        }
        // Most events have one (those the demonstration met in a cell it had stood in since
        // the event before, its start cell say, have none).
        assert!(2 * triggered > total, "{triggered} of {total}");
        // The other splits have none.
        assert!(
            generate_split(MapPreset::M7, Split::Standard, 9, 4)
                .tasks
                .iter()
                .all(|t| t.events.is_empty())
        );
    }

    #[test]
    fn a_trigger_is_the_cell_entered_last_and_none_where_the_run_stood_or_came_back() {
        let maze = Maze::from_text("#####\n#...#\n#####", 10.0).unwrap();
        let (a, b) = ([15.0, 15.0], [25.0, 15.0]);
        // In (1, 1) for steps 0-2, (1, 2) for 3-5, back in (1, 1) for 6-8, (1, 2) for 9-10.
        let run: Vec<[f64; 2]> = [a, a, a, b, b, b, a, a, a, b, b].to_vec();
        let at = |since, k| trigger_cell(&maze, &run, since, k);
        assert_eq!(at(0, 1), None, "the start cell");
        assert_eq!(at(0, 4), Some(Cell::new(1, 2)));
        assert_eq!(at(0, 7), None, "back in the start cell");
        assert_eq!(at(0, 10), None, "(1, 2) entered twice since step 0");
        assert_eq!(at(6, 10), Some(Cell::new(1, 2)), "once since step 6");
        assert_eq!(at(6, 7), None, "stood in (1, 1) since step 6");
    }

    #[test]
    fn replanning_beats_following_the_first_plan_on_the_dynamic_split() {
        use crate::harness::run_suite;
        use stl_plan::{PlannerBuilder, SelectorKind, SimulateOptions};
        let suite = generate_split(MapPreset::M7, Split::Dynamic, 27, 9);
        let run = |options: SimulateOptions| {
            run_suite(
                &suite,
                &PlannerBuilder::new(),
                "plain",
                SelectorKind::Heuristic,
                &[stl_dynamics::DynamicsKind::DoubleIntegrator],
                1,
                None,
                &options,
                &|| {},
            )
            .remove(0)
            .0
        };
        let replan = run(SimulateOptions::default());
        let blind = run(SimulateOptions {
            mode: stl_plan::ReplanMode::NoReplan,
            ..SimulateOptions::default()
        });
        assert!(
            replan.success_rate > blind.success_rate + 20.0,
            "{replan:?} vs {blind:?}"
        );
        assert!(replan.mean_replans > 0.0 && blind.mean_replans == 0.0);
        assert_eq!(replan.avoidable_blocked_steps, 0);
        assert!(blind.blocked_steps > 0);
        // A blind robot meets events far ahead of it too: steps it could have avoided.
        assert!(
            blind.avoidable_blocked_steps > 0
                && blind.avoidable_blocked_steps <= blind.blocked_steps,
            "{blind:?}"
        );
    }

    #[test]
    fn split_names_round_trip() {
        for s in Split::ALL {
            assert_eq!(Split::by_name(s.name()), Some(s));
        }
        assert_eq!(Split::by_name("loose"), None);
        assert_eq!(
            Split::Tight.demo_profile().cruise,
            stl_plan::DEFAULT_SPEED_BOUND
        );
        assert_eq!(Split::Standard.demo_profile(), SpeedProfile::default());
    }
}
