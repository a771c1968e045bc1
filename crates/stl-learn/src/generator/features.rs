//! Host-side features: the context tokens of a task (start, map patches, regions, times) and the
//! trajectory tokens of a prefix, padded into batches. Positions enter in cell units (so one
//! model serves every map size) and normalised by the map's size.

use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, PoisonError};

use burn::prelude::*;
use stl_maze::{Cell, Maze};

use super::model::GeneratorConfig;
use super::task::{GenSubTask, GenSubTaskKind, GenTask};

/// Guidance features per sub-task slot.
const GUIDANCE_WIDTH: usize = 9;

/// Scale of times in the features (steps).
const TIME_SCALE: f64 = 100.0;

/// Sinusoidal encoding of a scalar into `out` (pairs of sin, cos; frequencies
/// `1 / base^(i / pairs)`).
fn sinusoid(v: f64, base: f64, out: &mut [f32]) {
    let pairs = out.len() / 2;
    with_frequencies(base, pairs, |ws| {
        for (o, &w) in out.chunks_exact_mut(2).zip(ws) {
            o[0] = (v * w).sin() as f32;
            o[1] = (v * w).cos() as f32;
        }
    });
}

/// Calls `f` with the frequencies `base^(-i / pairs)` of [`sinusoid`], `i` < `pairs`, made
/// once per thread for each base and count: every generated token encodes its step and its
/// position, and the powers made afresh each time were 1.3% of a plan on a large map (`perf`).
fn with_frequencies<R>(base: f64, pairs: usize, f: impl FnOnce(&[f64]) -> R) -> R {
    thread_local! {
        static MADE: RefCell<Vec<(u64, usize, Vec<f64>)>> = const { RefCell::new(Vec::new()) };
    }
    MADE.with(|made| {
        let mut made = made.borrow_mut();
        let at = match made
            .iter()
            .position(|(b, p, _)| *b == base.to_bits() && *p == pairs)
        {
            Some(at) => at,
            None => {
                let ws = (0..pairs)
                    .map(|i| base.powf(-(i as f64) / pairs.max(1) as f64))
                    .collect();
                made.push((base.to_bits(), pairs, ws));
                made.len() - 1
            }
        };
        f(&made[at].2)
    })
}

/// 1-D encoding of a step index, `d` values.
pub fn time_encoding(t: f64, d: usize) -> Vec<f32> {
    let mut v = vec![0f32; d];
    sinusoid(t, 1000.0, &mut v);
    v
}

/// 2-D encoding of a position in cell units: the first half encodes x, the second y.
pub fn plane_encoding(cells: [f64; 2], d: usize) -> Vec<f32> {
    let mut v = vec![0f32; d];
    let h = d / 2;
    sinusoid(cells[0], 64.0, &mut v[..h]);
    sinusoid(cells[1], 64.0, &mut v[h..2 * h]);
    v
}

/// The longest side of a map the model sees whole: a larger map is seen through a window of
/// [`WINDOW_CELLS`] around the task ([`MapView::for_task`]), so that the context holds at most
/// `ceil(41 / patch)^2` map tokens whatever the map's size. It is the side of the largest
/// maps the committed model was checked on whole.
pub const MAX_VIEW_CELLS: usize = 41;

/// The side of the window a map larger than [`MAX_VIEW_CELLS`] is seen through (wider only
/// where the start and the first leg need it). Of windows of 21, 25, 31 and 41 cells, 21 and
/// 25 gave the most plans to the Transformer on building floors, at a fraction of the cost
/// of 41 (`docs/results.md`); 25 is inside the sizes of the training mazes.
pub const WINDOW_CELLS: usize = 25;

/// Whether the model sees a map of `rows` x `cols` cells whole: neither side longer than
/// [`MAX_VIEW_CELLS`] (otherwise through a window, [`MapView::for_task`]).
pub fn seen_whole(rows: usize, cols: usize) -> bool {
    rows <= MAX_VIEW_CELLS && cols <= MAX_VIEW_CELLS
}

/// The rows and columns the model sees of a map of `rows` x `cols` cells, but where a task's
/// first leg widens the window ([`MapView::for_task`]).
///
/// ```
/// use stl_learn::generator::features::view_shape;
/// assert_eq!(view_shape(41, 30), (41, 30)); // whole
/// assert_eq!(view_shape(60, 120), (25, 25));
/// assert_eq!(view_shape(9, 150), (9, 25));
/// ```
pub fn view_shape(rows: usize, cols: usize) -> (usize, usize) {
    if seen_whole(rows, cols) {
        (rows, cols)
    } else {
        (rows.min(WINDOW_CELLS), cols.min(WINDOW_CELLS))
    }
}

/// Cells a window keeps beyond the task's start and regions on every side, at least.
const VIEW_MARGIN_CELLS: usize = 6;

/// What the model sees of a map: a window of its cells (the whole map, or a window around the
/// task on a larger one), in cell units from the window's corner, occupancy with the outside
/// of the window as obstacle.
#[derive(Clone)]
pub struct MapView<'a> {
    maze: &'a Maze,
    /// The window's first row and column.
    origin: (usize, usize),
    /// Its rows and columns.
    size: (usize, usize),
}

impl<'a> MapView<'a> {
    /// A view of all of `maze`.
    pub fn new(maze: &'a Maze) -> Self {
        MapView {
            maze,
            origin: (0, 0),
            size: (maze.rows(), maze.cols()),
        }
    }

    /// The view of `maze` the model gets for `task`: the whole map when neither side is
    /// longer than [`MAX_VIEW_CELLS`]; otherwise a window of [`WINDOW_CELLS`] a side (along
    /// each side of the map longer than that) centred on the cells of the task's start and
    /// sub-task regions, with at least six cells around them, inside the map. Where those do
    /// not fit in it, the window holds the start, the first leg's region (wider than
    /// [`WINDOW_CELLS`] only where these two need it) and of the other regions, in order,
    /// those that still fit.
    pub fn for_task(maze: &'a Maze, task: &GenTask) -> Self {
        if seen_whole(maze.rows(), maze.cols()) {
            return Self::new(maze);
        }
        let s = maze.cell_size();
        let cell_at = |p: [f64; 2]| {
            let row = ((p[1] / s).floor().max(0.0) as usize).min(maze.rows() - 1);
            let col = ((p[0] / s).floor().max(0.0) as usize).min(maze.cols() - 1);
            (row, col)
        };
        let start = cell_at(task.start);
        let around = |subtasks: &[&GenSubTask]| {
            let (mut lo, mut hi) = (start, start);
            for sub in subtasks {
                for c in [sub.rect.min(), sub.rect.max()] {
                    lo = (lo.0.min(c.row), lo.1.min(c.col));
                    hi = (hi.0.max(c.row), hi.1.max(c.col));
                }
            }
            let (r0, rows) = window_span(lo.0, hi.0, maze.rows());
            let (c0, cols) = window_span(lo.1, hi.1, maze.cols());
            MapView {
                maze,
                origin: (r0, c0),
                size: (rows, cols),
            }
        };
        // The start and the first leg, then every other region (the later legs in order, then
        // the rest) that still fits: regions far apart (an avoid region across the floor, legs
        // ahead) would stretch the context past the size the model knows, and its cost grows
        // with the square of its length; the regions outside the window are still in the
        // context, and the guidance leads to them.
        let legs = task.legs();
        let mut kept: Vec<&GenSubTask> = legs.iter().copied().take(1).collect();
        let mut view = around(&kept);
        let rest = legs.iter().copied().skip(1).chain(
            task.subtasks
                .iter()
                .filter(|s| !legs.iter().any(|l| std::ptr::eq(*l, *s))),
        );
        for sub in rest {
            kept.push(sub);
            let wider = around(&kept);
            if wider.size.0.max(wider.size.1) <= WINDOW_CELLS {
                view = wider;
            } else {
                kept.pop();
            }
        }
        view
    }

    /// Rows and columns of the window.
    pub fn size(&self) -> (usize, usize) {
        self.size
    }

    /// Whether the cell at `(r, c)` from the window's corner is an obstacle or outside it.
    fn blocked(&self, r: i64, c: i64) -> bool {
        r < 0
            || c < 0
            || r >= self.size.0 as i64
            || c >= self.size.1 as i64
            || self.maze.is_obstacle(Cell::new(
                r as usize + self.origin.0,
                c as usize + self.origin.1,
            ))
    }

    /// World to cell units from the window's corner.
    pub fn cells(&self, p: [f64; 2]) -> [f64; 2] {
        let s = self.maze.cell_size();
        [
            p[0] / s - self.origin.1 as f64,
            p[1] / s - self.origin.0 as f64,
        ]
    }

    /// The corner of the map's cell at `(row, col)` in cell units from the window's corner.
    fn corner(&self, row: usize, col: usize) -> [f64; 2] {
        [
            col as f64 - self.origin.1 as f64,
            row as f64 - self.origin.0 as f64,
        ]
    }

    /// Cell units to `[-1, 1]` over the window.
    pub fn normalised(&self, c: [f64; 2]) -> [f32; 2] {
        [
            (2.0 * c[0] / self.size.1 as f64 - 1.0) as f32,
            (2.0 * c[1] / self.size.0 as f64 - 1.0) as f32,
        ]
    }

    /// Occupancy of the `(2r+1)^2` cells around `p`, row-major.
    fn local(&self, p: [f64; 2], r: usize, out: &mut Vec<f32>) {
        let c = self.cells(p);
        let (row, col) = (c[1].floor() as i64, c[0].floor() as i64);
        let r = r as i64;
        for dr in -r..=r {
            for dc in -r..=r {
                out.push(if self.blocked(row + dr, col + dc) {
                    1.0
                } else {
                    0.0
                });
            }
        }
    }

    /// Normalised position, position inside its cell, local occupancy.
    fn point_features(&self, p: [f64; 2], radius: usize, out: &mut Vec<f32>) {
        let c = self.cells(p);
        out.extend(self.normalised(c));
        out.extend([
            (c[0] - c[0].floor() - 0.5) as f32,
            (c[1] - c[1].floor() - 0.5) as f32,
        ]);
        self.local(p, radius, out);
    }
}

/// The first index and length of a window along a side of `n` cells that holds `lo..=hi` with
/// [`VIEW_MARGIN_CELLS`] either side where the side allows, at least [`WINDOW_CELLS`] long
/// (or the whole side), centred on them.
fn window_span(lo: usize, hi: usize, n: usize) -> (usize, usize) {
    let lo = lo.saturating_sub(VIEW_MARGIN_CELLS);
    let hi = (hi + VIEW_MARGIN_CELLS).min(n - 1);
    let len = (hi - lo + 1).max(WINDOW_CELLS.min(n));
    let centre = (lo + hi) / 2;
    let first = centre.saturating_sub(len / 2).min(n - len);
    (first, len)
}

/// Guidance toward one sub-task's region: a BFS field from its target cell over the map with
/// the task's avoid regions blocked.
#[derive(Clone)]
pub struct Guidance {
    kind: GenSubTaskKind,
    window: (usize, usize),
    time: usize,
    rect: stl_maze::CellRect,
    target: [f64; 2],
    field: Arc<Field>,
}

/// A map as the guidance sees it (avoid regions blocked, the task's start and target cells
/// kept free) and the BFS distances from the target over it, shared by every sub-task,
/// chained piece and candidate that asks for the same.
struct Field {
    maze: Arc<Maze>,
    dist: Option<Mutex<LazyDistances>>,
}

impl Field {
    /// The BFS distance of `c` from the field's source (`None`: no source, or `c` unreachable).
    fn distance(&self, c: Cell) -> Option<u32> {
        let mut d = self
            .dist
            .as_ref()?
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        d.distance(&self.maze, c)
    }
}

/// BFS distances from a source cell, searched only as far as they are asked for: a cell the
/// search has not reached yet takes it on until it has (or has reached every cell it can). A
/// BFS labels cells in the order of their distance, with their final distance, so every answer
/// is the one of a whole search ([`Maze::bfs`]). A chained piece's features ask the distances
/// of the cells its rows pass, a few dozen cells from its targets: measured on a 128 x 128
/// maze, one cell in 24 of those a whole search labels.
struct LazyDistances {
    cols: usize,
    dist: Vec<u32>,
    queue: VecDeque<Cell>,
}

impl LazyDistances {
    /// Not yet reached.
    const UNSEEN: u32 = u32::MAX;

    /// The search from `source` over `maze`, none of it done; `None` where `source` is not a
    /// free cell (where [`Maze::bfs`] errs).
    fn new(maze: &Maze, source: Cell) -> Option<Self> {
        if !maze.is_free(source) {
            return None;
        }
        let cols = maze.cols();
        let mut dist = vec![Self::UNSEEN; maze.rows() * cols];
        dist[source.row * cols + source.col] = 0;
        Some(LazyDistances {
            cols,
            dist,
            queue: VecDeque::from([source]),
        })
    }

    /// The distance of `c` over `maze` (the search's own map), searching on as far as needed.
    fn distance(&mut self, maze: &Maze, c: Cell) -> Option<u32> {
        // Only free cells are ever reached (this also rules out cells outside the map).
        if !maze.is_free(c) {
            return None;
        }
        let at = c.row * self.cols + c.col;
        while self.dist[at] == Self::UNSEEN {
            let next = self.queue.pop_front()?;
            let d = self.dist[next.row * self.cols + next.col] + 1;
            for n in maze.neighbours(next) {
                let k = n.row * self.cols + n.col;
                if self.dist[k] == Self::UNSEEN {
                    self.dist[k] = d;
                    self.queue.push_back(n);
                }
            }
        }
        Some(self.dist[at])
    }
}

/// What makes a [`Field`]'s map: the map (by address: a cache lives no longer than one
/// rollout, whose maps outlive it), the avoid boxes, the cells freed inside them.
#[derive(Clone, PartialEq, Eq, Hash)]
struct MapKey {
    maze: usize,
    avoid: Vec<stl_maze::CellRect>,
    freed: Vec<Cell>,
}

/// What makes a [`Field`]: its map and the BFS source.
#[derive(Clone, PartialEq, Eq, Hash)]
struct FieldKey {
    map: MapKey,
    source: Option<Cell>,
}

/// The guidance fields made so far, so that the pieces of a chained rollout (and the tasks
/// of a batch on one map) search each field once; the same fields as made afresh. Fields
/// from different sources over the same map share one copy of it. Each entry holds a map's
/// distances (and a share of the map), so a chained rollout keeps only those its last piece
/// used ([`GuidanceFields::keep_used`]): a passed waypoint is not asked again.
#[derive(Default)]
pub(crate) struct GuidanceFields {
    made: RefCell<HashMap<FieldKey, (Arc<Field>, bool)>>,
    maps: RefCell<HashMap<MapKey, Arc<Maze>>>,
}

impl GuidanceFields {
    /// The field of `maze` with the boxes `avoid` blocked but the cells `freed`, with BFS
    /// distances from `source`.
    fn get(
        &self,
        maze: &Maze,
        avoid: &[stl_maze::CellRect],
        freed: &[Cell],
        source: Option<Cell>,
    ) -> Arc<Field> {
        let map = MapKey {
            maze: std::ptr::from_ref(maze) as usize,
            avoid: avoid.to_vec(),
            freed: freed.to_vec(),
        };
        let key = FieldKey { map, source };
        if let Some((f, used)) = self.made.borrow_mut().get_mut(&key) {
            *used = true;
            return f.clone();
        }
        let field = self
            .maps
            .borrow_mut()
            .entry(key.map.clone())
            .or_insert_with(|| {
                let mut field = maze.clone();
                field.clear_regions();
                for c in avoid.iter().flat_map(|r| r.cells()) {
                    let _ = field.set_obstacle(c, true);
                }
                for &c in freed {
                    let _ = field.set_obstacle(c, false);
                }
                Arc::new(field)
            })
            .clone();
        let dist = source
            .and_then(|g| LazyDistances::new(&field, g))
            .map(Mutex::new);
        let made = Arc::new(Field { maze: field, dist });
        self.made.borrow_mut().insert(key, (made.clone(), true));
        made
    }

    /// Drops the fields not asked for since the last call, and the maps no field kept uses.
    pub(crate) fn keep_used(&self) {
        self.made
            .borrow_mut()
            .retain(|_, (_, used)| std::mem::take(used));
        self.maps
            .borrow_mut()
            .retain(|_, map| Arc::strong_count(map) > 1);
    }
}

impl Guidance {
    /// Fields of every sub-task of `task` on `maze`.
    pub fn of_task(maze: &Maze, task: &GenTask) -> Vec<Guidance> {
        Self::of_task_with(maze, task, &GuidanceFields::default())
    }

    /// [`Guidance::of_task`] with the fields of `fields` where they were made before.
    pub(crate) fn of_task_with(
        maze: &Maze,
        task: &GenTask,
        fields: &GuidanceFields,
    ) -> Vec<Guidance> {
        let avoid: Vec<stl_maze::CellRect> = task
            .subtasks
            .iter()
            .filter(|s| s.kind == GenSubTaskKind::Avoid)
            .map(|s| s.rect)
            .collect();
        let start = maze.cell_of(task.start);
        task.subtasks
            .iter()
            .map(|s| {
                let goal = maze.cell_of(s.target);
                // The start and the target stay free where the map has them free (only a cell
                // inside an avoid box changes).
                let freed: Vec<Cell> = [start, goal]
                    .into_iter()
                    .flatten()
                    .filter(|c| maze.is_free(*c) && avoid.iter().any(|r| r.contains(*c)))
                    .collect();
                let source = goal.filter(|_| s.kind.has_target());
                let mut field = fields.get(maze, &avoid, &freed, source);
                // Avoid regions that cut the start off: guide over the plain map instead.
                if let (Some(_), Some(st)) = (&field.dist, start)
                    && field.distance(st).is_none()
                {
                    field = fields.get(maze, &[], &[], source);
                }
                Guidance {
                    kind: s.kind,
                    window: s.window,
                    time: s.time,
                    rect: s.rect,
                    target: s.target,
                    field,
                }
            })
            .collect()
    }

    /// `[inside, distance / 16, direction x, y, offset to target x, y / 4, time left / 50,
    /// speed needed (cells per step), window active]` at `p` and step `now`.
    fn features(&self, view: &MapView<'_>, p: [f64; 2], now: usize, out: &mut Vec<f32>) {
        let here = view.maze.cell_of(p);
        let inside = here.is_some_and(|c| self.rect.contains(c));
        let pc = view.cells(p);
        let tc = view.cells(self.target);
        let off = [
            ((tc[0] - pc[0]) / 4.0).clamp(-2.0, 2.0) as f32,
            ((tc[1] - pc[1]) / 4.0).clamp(-2.0, 2.0) as f32,
        ];
        let mut dist = 2.0f32;
        let mut cells_left = None;
        let mut dir = [0f32; 2];
        if let (Some(search), Some(c)) = (self.field.dist.as_ref(), here) {
            // One lock for the cell and its neighbours.
            let mut d = search.lock().unwrap_or_else(PoisonError::into_inner);
            let fmaze = &*self.field.maze;
            if let Some(k) = d.distance(fmaze, c) {
                dist = (k as f32 / 16.0).min(2.0);
                // Cell steps through cell centres, plus the way from here to this cell's centre.
                let cc = view.maze.centre_of(c);
                let cc = view.cells(cc);
                cells_left = Some(f64::from(k) + (cc[0] - pc[0]).hypot(cc[1] - pc[1]));
                let aim = if k == 0 {
                    self.target
                } else {
                    let next = fmaze
                        .neighbours(c)
                        .find(|n| d.distance(fmaze, *n) == Some(k - 1));
                    next.map_or(self.target, |n| view.maze.centre_of(n))
                };
                let ac = view.cells(aim);
                let (dx, dy) = (ac[0] - pc[0], ac[1] - pc[1]);
                let norm = dx.hypot(dy);
                if norm > 1e-9 {
                    dir = [(dx / norm) as f32, (dy / norm) as f32];
                }
            }
        }
        if !self.kind.has_target() {
            dist = 0.0;
            cells_left = None;
        }
        let left = self.time as f64 - now as f64;
        let speed = match cells_left {
            Some(c) if left >= 1.0 => (c / left).min(2.0),
            Some(c) if c > 0.5 => 2.0,
            _ => 0.0,
        };
        let active = (self.window.0..=self.window.1).contains(&now);
        out.extend([
            f32::from(u8::from(inside)),
            dist,
            dir[0],
            dir[1],
            off[0],
            off[1],
            (left / 50.0).clamp(-2.0, 2.0) as f32,
            speed as f32,
            f32::from(u8::from(active)),
        ]);
    }
}

/// The context tokens of a batch of tasks, padded to the largest map and sub-task count.
#[derive(Clone, Debug)]
pub struct ContextBatch {
    /// `[B, 1, F]` start features.
    pub start: Tensor<3>,
    /// `[B, P, F]` map patch features.
    pub patches: Tensor<3>,
    /// `[B, P, d]` their 2-D positional encodings.
    pub patch_pe: Tensor<3>,
    /// `[B, S, F]` region features.
    pub regions: Tensor<3>,
    /// `[B, S, d]` encodings of the regions' targets.
    pub region_pe: Tensor<3>,
    /// `[B, S, F]` time-window features.
    pub times: Tensor<3>,
    /// `[B, S, d]` encodings of the scheduled times.
    pub time_pe: Tensor<3>,
    /// Padding of each context token, `B x (1 + P + 2S)`, `true` = padding.
    pub pad: Vec<bool>,
    /// `(B, P, S)`.
    pub shape: (usize, usize, usize),
}

impl ContextBatch {
    /// Context tokens per sample, padding included.
    pub fn len(&self) -> usize {
        1 + self.shape.1 + 2 * self.shape.2
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.shape.0 == 0
    }
}

/// Feature widths for a configuration.
pub struct Widths {
    /// Start token.
    pub start: usize,
    /// Map patch token.
    pub patch: usize,
    /// Region token.
    pub region: usize,
    /// Time token.
    pub time: usize,
    /// Trajectory token.
    pub traj: usize,
}

impl GeneratorConfig {
    /// Input widths of the token encoders.
    pub fn widths(&self) -> Widths {
        let local = (2 * self.local + 1).pow(2);
        let k = self.steps_per_token;
        let guidance = if self.guidance {
            GUIDANCE_WIDTH * self.max_subtasks
        } else {
            0
        };
        Widths {
            start: 4 + local,
            patch: self.patch * self.patch + 2,
            region: 4 + 4 + 2 + 2,
            time: 4 + 4,
            traj: 4 * k + 4 + local + 1 + guidance,
        }
    }
}

fn tensor3(data: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(data, shape), device)
}

/// Builds the context tokens of `tasks` (each on its map).
pub fn context_batch(
    items: &[(&Maze, &GenTask)],
    cfg: &GeneratorConfig,
    device: &Device,
) -> ContextBatch {
    let w = cfg.widths();
    let d = cfg.d_model;
    let b = items.len();
    let ps = cfg.patch.max(1);
    let views: Vec<MapView<'_>> = items.iter().map(|(m, t)| MapView::for_task(m, t)).collect();
    let patches_of = |v: &MapView<'_>| v.size.0.div_ceil(ps) * v.size.1.div_ceil(ps);
    let p_max = views.iter().map(patches_of).max().unwrap_or(1);
    let s_max = items
        .iter()
        .map(|(_, t)| t.subtasks.len().min(cfg.max_subtasks))
        .max()
        .unwrap_or(0)
        .max(1);
    let c_len = 1 + p_max + 2 * s_max;
    let mut start = Vec::with_capacity(b * w.start);
    let mut patches = vec![0f32; b * p_max * w.patch];
    let mut patch_pe = vec![0f32; b * p_max * d];
    let mut regions = vec![0f32; b * s_max * w.region];
    let mut region_pe = vec![0f32; b * s_max * d];
    let mut times = vec![0f32; b * s_max * w.time];
    let mut time_pe = vec![0f32; b * s_max * d];
    let mut pad = vec![true; b * c_len];
    for (i, ((_, task), view)) in items.iter().zip(&views).enumerate() {
        view.point_features(task.start, cfg.local, &mut start);
        pad[i * c_len] = false;
        let (pr, pc) = (view.size.0.div_ceil(ps), view.size.1.div_ceil(ps));
        for r in 0..pr {
            for c in 0..pc {
                let k = r * pc + c;
                let base = (i * p_max + k) * w.patch;
                let mut j = base;
                for dr in 0..ps {
                    for dc in 0..ps {
                        let blocked = view.blocked((r * ps + dr) as i64, (c * ps + dc) as i64);
                        patches[j] = if blocked { 1.0 } else { 0.0 };
                        j += 1;
                    }
                }
                let centre = [
                    (c * ps) as f64 + ps as f64 / 2.0,
                    (r * ps) as f64 + ps as f64 / 2.0,
                ];
                let n = view.normalised(centre);
                patches[j] = n[0];
                patches[j + 1] = n[1];
                let pe = plane_encoding(centre, d);
                patch_pe[(i * p_max + k) * d..(i * p_max + k + 1) * d].copy_from_slice(&pe);
                pad[i * c_len + 1 + k] = false;
            }
        }
        for (s, sub) in task.subtasks.iter().take(s_max).enumerate() {
            let base = (i * s_max + s) * w.region;
            let f = &mut regions[base..base + w.region];
            f[sub.kind.index()] = 1.0;
            let (lo, hi) = (sub.rect.min(), sub.rect.max());
            let a = view.normalised(view.corner(lo.row, lo.col));
            let z = view.normalised(view.corner(hi.row + 1, hi.col + 1));
            f[4..8].copy_from_slice(&[a[0], a[1], z[0], z[1]]);
            let t = view.cells(sub.target);
            let tn = view.normalised(t);
            f[8..10].copy_from_slice(&tn);
            f[10] = ((hi.col - lo.col + 1) as f64 / 4.0) as f32;
            f[11] = ((hi.row - lo.row + 1) as f64 / 4.0) as f32;
            let pe = plane_encoding(t, d);
            region_pe[(i * s_max + s) * d..(i * s_max + s + 1) * d].copy_from_slice(&pe);
            let base = (i * s_max + s) * w.time;
            let f = &mut times[base..base + w.time];
            let (wa, wb) = (sub.window.0 as f64, sub.window.1 as f64);
            f[0] = (wa / TIME_SCALE) as f32;
            f[1] = (wb / TIME_SCALE) as f32;
            f[2] = ((wb - wa) / TIME_SCALE) as f32;
            f[3] = (sub.time as f64 / TIME_SCALE) as f32;
            f[4 + sub.kind.index()] = 1.0;
            let pe = time_encoding(sub.time as f64, d);
            time_pe[(i * s_max + s) * d..(i * s_max + s + 1) * d].copy_from_slice(&pe);
            pad[i * c_len + 1 + p_max + s] = false;
            pad[i * c_len + 1 + p_max + s_max + s] = false;
        }
    }
    ContextBatch {
        start: tensor3(start, [b, 1, w.start], device),
        patches: tensor3(patches, [b, p_max, w.patch], device),
        patch_pe: tensor3(patch_pe, [b, p_max, d], device),
        regions: tensor3(regions, [b, s_max, w.region], device),
        region_pe: tensor3(region_pe, [b, s_max, d], device),
        times: tensor3(times, [b, s_max, w.time], device),
        time_pe: tensor3(time_pe, [b, s_max, d], device),
        pad,
        shape: (b, p_max, s_max),
    }
}

/// Host-side features of one task for its trajectory tokens.
#[derive(Clone)]
pub struct TokenFeaturizer<'a> {
    view: MapView<'a>,
    guidance: Vec<Guidance>,
    cfg: &'a GeneratorConfig,
}

impl<'a> TokenFeaturizer<'a> {
    /// The featurizer of `task` on `maze`.
    pub fn new(maze: &'a Maze, task: &GenTask, cfg: &'a GeneratorConfig) -> Self {
        Self::with_fields(maze, task, cfg, &GuidanceFields::default())
    }

    /// [`TokenFeaturizer::new`] with the guidance fields of `fields` where they were made
    /// before.
    pub(crate) fn with_fields(
        maze: &'a Maze,
        task: &GenTask,
        cfg: &'a GeneratorConfig,
        fields: &GuidanceFields,
    ) -> Self {
        let guidance = if cfg.guidance {
            Guidance::of_task_with(maze, task, fields)
        } else {
            Vec::new()
        };
        TokenFeaturizer {
            view: MapView::for_task(maze, task),
            guidance,
            cfg,
        }
    }

    /// Features (width `widths().traj`) and positional encoding (`d_model`) of token `g`,
    /// given the fed positions `fed[0..=g*k]` (world coordinates).
    pub fn token(&self, fed: &[[f64; 2]], g: usize, feats: &mut Vec<f32>, pe: &mut Vec<f32>) {
        let k = self.cfg.steps_per_token;
        let last_i = g * k;
        let last = fed[last_i];
        let lc = self.view.cells(last);
        for j in 0..k {
            let i = (last_i + j + 1).saturating_sub(k);
            let p = fed[i];
            let c = self.view.cells(p);
            feats.extend(self.view.normalised(c));
            feats.extend([(c[0] - lc[0]) as f32, (c[1] - lc[1]) as f32]);
        }
        self.view.point_features(last, self.cfg.local, feats);
        feats.push((last_i as f64 / TIME_SCALE) as f32);
        if self.cfg.guidance {
            for s in 0..self.cfg.max_subtasks {
                match self.guidance.get(s) {
                    Some(gd) => gd.features(&self.view, last, last_i, feats),
                    None => feats.extend([0f32; GUIDANCE_WIDTH]),
                }
            }
        }
        let d = self.cfg.d_model;
        let mut a = time_encoding(last_i as f64, d);
        let b = plane_encoding(lc, d);
        for (x, y) in a.iter_mut().zip(b) {
            *x += y;
        }
        pe.extend(a);
    }
}

/// Trajectory tokens as tensors: `[B, G, F]` features and `[B, G, d]` encodings.
pub fn traj_tensors(
    feats: Vec<f32>,
    pe: Vec<f32>,
    b: usize,
    g: usize,
    cfg: &GeneratorConfig,
    device: &Device,
) -> (Tensor<3>, Tensor<3>) {
    (
        tensor3(feats, [b, g, cfg.widths().traj], device),
        tensor3(pe, [b, g, cfg.d_model], device),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::task::GenSubTask;

    /// A reach of the cell at `(row, col)` of `maze` at step `time`.
    fn reach(maze: &Maze, row: usize, col: usize, time: usize) -> GenSubTask {
        GenSubTask::reach_cell(maze, Cell::new(row, col), time)
    }

    #[test]
    fn a_map_up_to_41_cells_a_side_is_seen_whole() {
        let maze = Maze::open(41, 30, 12.0).unwrap();
        let task = GenTask {
            start: maze.centre_of(Cell::new(0, 0)),
            subtasks: vec![reach(&maze, 40, 29, 50)],
            steps: 50,
        };
        let view = MapView::for_task(&maze, &task);
        assert_eq!((view.origin, view.size()), ((0, 0), (41, 30)));
        assert_eq!(view.cells([18.0, 30.0]), [1.5, 2.5]);
    }

    #[test]
    fn a_larger_map_is_seen_through_a_window_around_the_task() {
        let maze = Maze::open(100, 200, 12.0).unwrap();
        // From row 50, column 100 to a cell 10 rows up and 5 columns left.
        let task = GenTask {
            start: maze.centre_of(Cell::new(50, 100)),
            subtasks: vec![reach(&maze, 60, 95, 50)],
            steps: 50,
        };
        let view = MapView::for_task(&maze, &task);
        // 25 x 25, centred on rows 44..=66 and columns 89..=106 (the cells with their margin).
        assert_eq!(view.size(), (25, 25));
        assert_eq!(view.origin, (43, 85));
        // Positions are cell units from the window's corner; outside it is obstacle.
        assert_eq!(view.cells(maze.centre_of(Cell::new(50, 100))), [15.5, 7.5]);
        assert!(view.blocked(-1, 0) && view.blocked(0, 25) && !view.blocked(24, 24));
        // The context holds the window's patches, not the map's.
        let cfg = GeneratorConfig {
            d_model: 16,
            heads: 2,
            layers: 1,
            ..Default::default()
        };
        let device = crate::device("flex").unwrap();
        let ctx = context_batch(&[(&maze, &task)], &cfg, &device);
        assert_eq!(ctx.shape.1, 25usize.div_ceil(cfg.patch).pow(2));
        // Near the map's edge the window stays inside it; a task spanning more than 25 cells
        // gets a window that holds all of it.
        let far = GenTask {
            start: maze.centre_of(Cell::new(2, 3)),
            subtasks: vec![reach(&maze, 2, 150, 500)],
            steps: 500,
        };
        let view = MapView::for_task(&maze, &far);
        assert_eq!(view.origin, (0, 0));
        assert_eq!(view.size(), (25, 157));
    }

    #[test]
    fn a_window_keeps_to_the_start_and_the_first_leg_when_the_regions_are_far_apart() {
        let maze = Maze::open(100, 200, 12.0).unwrap();
        let avoid = GenSubTask {
            kind: GenSubTaskKind::Avoid,
            window: (0, 500),
            ..reach(&maze, 90, 190, 0)
        };
        // The first leg near the start, the second leg and an avoid region across the map.
        let task = GenTask {
            start: maze.centre_of(Cell::new(50, 100)),
            subtasks: vec![reach(&maze, 60, 95, 50), reach(&maze, 10, 20, 400), avoid],
            steps: 500,
        };
        let view = MapView::for_task(&maze, &task);
        // The window of the first leg alone (as in the test above).
        assert_eq!((view.origin, view.size()), ((43, 85), (25, 25)));
        // A first leg farther than the window reaches widens it as before.
        let long = GenTask {
            subtasks: vec![reach(&maze, 50, 160, 200), task.subtasks[2].clone()],
            ..task.clone()
        };
        let view = MapView::for_task(&maze, &long);
        assert_eq!(view.size(), (25, 73));
        assert_eq!(view.origin.1, 94);
    }

    #[test]
    fn a_window_sees_the_cells_around_a_point_as_the_whole_map_does() {
        let maze = stl_maze::perfect_maze(63, 63, 12.0, 0.25, 4).unwrap();
        let start = maze.free_cells().nth(400).unwrap();
        let task = GenTask {
            start: maze.centre_of(start),
            subtasks: vec![reach(&maze, start.row, start.col, 10)],
            steps: 10,
        };
        let (window, whole) = (MapView::for_task(&maze, &task), MapView::new(&maze));
        assert_eq!(window.size(), (25, 25));
        let (mut a, mut b) = (Vec::new(), Vec::new());
        window.local(task.start, 3, &mut a);
        whole.local(task.start, 3, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn distances_searched_as_far_as_asked_are_those_of_a_whole_search_in_any_order() {
        use rand::seq::SliceRandom;
        use rand::{Rng, SeedableRng};
        for seed in 0..6u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut maze = stl_maze::perfect_maze(21, 31, 1.0, 0.3, seed).unwrap();
            maze.clear_regions();
            // A closed-off pocket: free cells no search from outside it reaches.
            for c in [Cell::new(1, 2), Cell::new(2, 1), Cell::new(2, 2)] {
                maze.set_obstacle(c, true).unwrap();
            }
            maze.set_obstacle(Cell::new(1, 1), false).unwrap();
            let free: Vec<Cell> = maze
                .free_cells()
                .filter(|&c| c != Cell::new(1, 1))
                .collect();
            let source = free[rng.random_range(0..free.len())];
            let whole = maze.bfs(source).unwrap();
            let mut cells: Vec<Cell> = (0..maze.rows() + 2)
                .flat_map(|r| (0..maze.cols() + 2).map(move |c| Cell::new(r, c)))
                .collect();
            cells.shuffle(&mut rng);
            let mut lazy = LazyDistances::new(&maze, source).unwrap();
            for &c in &cells {
                assert_eq!(lazy.distance(&maze, c), whole.distance(c), "{c:?}");
            }
            assert_eq!(lazy.distance(&maze, Cell::new(1, 1)), None);
        }
        let maze = stl_maze::perfect_maze(9, 9, 1.0, 0.3, 1).unwrap();
        let wall = (0..9).map(|c| Cell::new(0, c)).find(|&c| !maze.is_free(c));
        assert!(LazyDistances::new(&maze, wall.unwrap()).is_none());
    }

    #[test]
    fn a_guidance_field_is_searched_once_and_is_the_one_made_afresh() {
        let maze = stl_maze::perfect_maze(15, 15, 12.0, 0.25, 3).unwrap();
        let free: Vec<Cell> = maze.free_cells().collect();
        let (a, b, c) = (free[0], free[40], free[80]);
        let avoid = GenSubTask {
            kind: GenSubTaskKind::Avoid,
            window: (0, 90),
            ..GenSubTask::reach_cell(&maze, free[60], 0)
        };
        let task = |from: Cell| GenTask {
            start: maze.centre_of(from),
            subtasks: vec![
                GenSubTask::reach_cell(&maze, b, 40),
                GenSubTask::reach_cell(&maze, c, 80),
                avoid.clone(),
            ],
            steps: 90,
        };
        let fields = GuidanceFields::default();
        // A later piece of the same task starts elsewhere: its fields are the first piece's.
        let (first, later) = (
            Guidance::of_task_with(&maze, &task(a), &fields),
            Guidance::of_task_with(&maze, &task(b), &fields),
        );
        for (x, y) in first.iter().zip(&later) {
            assert!(Arc::ptr_eq(&x.field, &y.field));
        }
        assert_eq!(fields.made.borrow().len(), 3);
        // The two reaches see one map (the box blocked), one copy of it; the avoid box's own
        // field frees its target cell, another map.
        assert_eq!(fields.maps.borrow().len(), 2);
        assert!(Arc::ptr_eq(&first[0].field.maze, &first[1].field.maze));
        // A piece that no longer names the first leg lets its field go.
        fields.keep_used();
        let rest = GenTask {
            subtasks: task(b).subtasks[1..].to_vec(),
            ..task(b)
        };
        let _ = Guidance::of_task_with(&maze, &rest, &fields);
        fields.keep_used();
        assert_eq!(fields.made.borrow().len(), 2);
        // The features are those of fields made afresh, at every free cell.
        let view = MapView::new(&maze);
        let fresh = Guidance::of_task(&maze, &task(b));
        for (cached, fresh) in later.iter().zip(&fresh) {
            for &cell in &free {
                let (mut u, mut v) = (Vec::new(), Vec::new());
                cached.features(&view, maze.centre_of(cell), 10, &mut u);
                fresh.features(&view, maze.centre_of(cell), 10, &mut v);
                assert_eq!(u, v, "{cell:?}");
            }
        }
    }
}
