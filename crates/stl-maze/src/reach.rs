//! BFS reachability over the 4-connected graph of free cells.
//!
//! Moves go to the four edge neighbours only: a diagonal step could cut a corner that the
//! exact segment test rejects, so 4-connectivity keeps "reachable" and "collision-free path
//! through cell centres" the same thing.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::grid::{Cell, Maze, Region};

const UNSEEN: u32 = u32::MAX;

/// BFS distances (in cell steps) from one start cell to every cell of a map.
///
/// Compute it once per (map, start) and reuse it for every branch and region.
///
/// ```
/// use stl_maze::{Cell, Maze};
/// let m = Maze::from_text("...\n##.\nA..", 1.0).unwrap();
/// let r = m.bfs(Cell::new(0, 0)).unwrap();
/// assert_eq!(r.distance(Cell::new(2, 0)), Some(6));
/// assert_eq!(r.region_cost(m.region("A").unwrap()), Some(6));
/// assert_eq!(r.distance(Cell::new(1, 0)), None); // an obstacle
/// ```
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reachability {
    start: Cell,
    rows: usize,
    cols: usize,
    dist: Vec<u32>,
}

impl Maze {
    /// BFS from `start`; errors when `start` is outside the map or an obstacle.
    pub fn bfs(&self, start: Cell) -> Result<Reachability, MazeError> {
        self.check_inside(start)?;
        if self.is_obstacle(start) {
            return Err(MazeError::CellBlocked(start));
        }
        let (rows, cols) = (self.rows(), self.cols());
        let mut dist = vec![UNSEEN; rows * cols];
        let mut queue = VecDeque::with_capacity(rows * cols);
        dist[self.index(start)] = 0;
        queue.push_back(start);
        while let Some(c) = queue.pop_front() {
            let d = dist[self.index(c)] + 1;
            for n in self.neighbours(c) {
                let k = self.index(n);
                if dist[k] == UNSEEN {
                    dist[k] = d;
                    queue.push_back(n);
                }
            }
        }
        Ok(Reachability {
            start,
            rows,
            cols,
            dist,
        })
    }

    /// BFS from the cell of a world position.
    pub fn bfs_from_point(&self, p: [f64; 2]) -> Result<Reachability, MazeError> {
        let c = self.cell_of(p).ok_or(MazeError::PointOutside(p))?;
        self.bfs(c)
    }

    /// The free edge neighbours of `c`.
    pub fn neighbours(&self, c: Cell) -> impl Iterator<Item = Cell> + '_ {
        let cand = [
            (c.row.wrapping_sub(1), c.col),
            (c.row + 1, c.col),
            (c.row, c.col.wrapping_sub(1)),
            (c.row, c.col + 1),
        ];
        cand.into_iter()
            .map(|(r, k)| Cell::new(r, k))
            .filter(|n| self.is_free(*n))
    }

    /// Whether every free cell is reachable from every other.
    pub fn free_space_connected(&self) -> bool {
        let Some(first) = self.free_cells().next() else {
            return false;
        };
        let r = self.bfs(first).expect("free cell");
        self.free_cells().all(|c| r.distance(c).is_some())
    }

    /// Whether the free cells other than `closed` are all reachable from each other (true
    /// when none is left): what standing robots, or a cell about to close, leave of the map.
    /// Cells of `closed` outside the map or already blocked change nothing; region cells
    /// count like any other.
    ///
    /// ```
    /// let m = stl_maze::Maze::from_text("A....\n.##.#\n.....", 12.0).unwrap();
    /// let cell = stl_maze::Cell::new;
    /// assert!(m.free_space_connected_without(&[cell(0, 2)])); // round the other way
    /// assert!(!m.free_space_connected_without(&[cell(0, 3)])); // (0, 4) cut off
    /// ```
    pub fn free_space_connected_without(&self, closed: &[Cell]) -> bool {
        let mut open = self.clone();
        for &c in closed {
            open.close(c);
        }
        open.free_cells().next().is_none() || open.free_space_connected()
    }
}

impl Reachability {
    /// The start cell.
    pub fn start(&self) -> Cell {
        self.start
    }

    /// Steps from the start to `c`; `None` when unreachable (or an obstacle, or outside).
    pub fn distance(&self, c: Cell) -> Option<u32> {
        if c.row >= self.rows || c.col >= self.cols {
            return None;
        }
        let d = self.dist[c.row * self.cols + c.col];
        (d != UNSEEN).then_some(d)
    }

    /// The reachability cost `d_M(R)`: steps to the nearest cell of the region; `None` when no
    /// cell of it is reachable.
    pub fn region_cost(&self, region: &Region) -> Option<u32> {
        region.rect.cells().filter_map(|c| self.distance(c)).min()
    }

    /// The nearest reachable cell of a region (ties: the first in row order).
    pub fn nearest_cell(&self, region: &Region) -> Option<Cell> {
        region
            .rect
            .cells()
            .filter_map(|c| self.distance(c).map(|d| (d, c)))
            .min()
            .map(|(_, c)| c)
    }

    /// A shortest path of cells from the start to `goal` (both included); `None` when
    /// unreachable. Among equal paths it prefers, at each step back, row moves before column
    /// moves, so the result is deterministic.
    pub fn path_to(&self, maze: &Maze, goal: Cell) -> Option<Vec<Cell>> {
        let mut d = self.distance(goal)?;
        let mut path = vec![goal];
        let mut c = goal;
        while d > 0 {
            c = maze
                .neighbours(c)
                .find(|n| self.distance(*n) == Some(d - 1))
                .expect("BFS distances decrease along some neighbour");
            path.push(c);
            d -= 1;
        }
        path.reverse();
        Some(path)
    }

    /// The number of cells reachable from the start.
    pub fn reachable_count(&self) -> usize {
        self.dist.iter().filter(|d| **d != UNSEEN).count()
    }
}
