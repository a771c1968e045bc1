//! The occupancy grid, the world <-> cell mapping and semantic regions.

use serde::{Deserialize, Serialize};
use stl_core::{Regions, Shape};

use crate::error::MazeError;

/// A grid cell: row `i` (grows with world `y`) and column `j` (grows with world `x`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Row index `i = floor(y / cell_size)`.
    pub row: usize,
    /// Column index `j = floor(x / cell_size)`.
    pub col: usize,
}

impl Cell {
    /// The cell at row `row`, column `col`.
    pub const fn new(row: usize, col: usize) -> Self {
        Cell { row, col }
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "(row {}, col {})", self.row, self.col)
    }
}

/// A rectangle of whole cells, rows `row_min..=row_max`, columns `col_min..=col_max`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "RawRect", into = "RawRect")]
pub struct CellRect {
    min: Cell,
    max: Cell,
}

#[derive(Serialize, Deserialize)]
struct RawRect {
    min: Cell,
    max: Cell,
}

impl TryFrom<RawRect> for CellRect {
    type Error = String;
    fn try_from(r: RawRect) -> Result<Self, String> {
        CellRect::new(r.min, r.max).ok_or_else(|| "rectangle min exceeds max".to_string())
    }
}

impl From<CellRect> for RawRect {
    fn from(r: CellRect) -> Self {
        RawRect {
            min: r.min,
            max: r.max,
        }
    }
}

impl CellRect {
    /// The rectangle spanned by two corner cells; `None` when `min` exceeds `max`.
    pub fn new(min: Cell, max: Cell) -> Option<Self> {
        (min.row <= max.row && min.col <= max.col).then_some(CellRect { min, max })
    }

    /// A single cell.
    pub fn single(c: Cell) -> Self {
        CellRect { min: c, max: c }
    }

    /// The lowest-row, lowest-column cell.
    pub fn min(&self) -> Cell {
        self.min
    }

    /// The highest-row, highest-column cell.
    pub fn max(&self) -> Cell {
        self.max
    }

    /// Whether `c` lies in the rectangle.
    pub fn contains(&self, c: Cell) -> bool {
        (self.min.row..=self.max.row).contains(&c.row)
            && (self.min.col..=self.max.col).contains(&c.col)
    }

    /// Every cell, row by row.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        (self.min.row..=self.max.row)
            .flat_map(move |r| (self.min.col..=self.max.col).map(move |c| Cell::new(r, c)))
    }
}

/// A named, labelled group of free cells.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// The name that `in(NAME)` refers to.
    pub name: String,
    /// A semantic label ("goal", "key", "door", ...), free text.
    pub label: String,
    /// The cells.
    pub rect: CellRect,
}

/// An `H x W` occupancy grid embedded in the plane with square cells of `cell_size` metres,
/// together with its semantic regions.
///
/// Cell `(i, j)` covers `[j*s, (j+1)*s) x [i*s, (i+1)*s)`: row `i` grows with `y`. Positions outside
/// `[0, W*s) x [0, H*s)` are out of bounds and never free.
///
/// ```
/// use stl_maze::{Cell, Maze};
/// let m = Maze::from_text("#.#\n...\n#A#", 12.0).unwrap();
/// assert_eq!((m.rows(), m.cols()), (3, 3));
/// assert_eq!(m.cell_of([13.0, 25.0]), Some(Cell::new(2, 1)));
/// assert_eq!(m.centre_of(Cell::new(2, 1)), [18.0, 30.0]);
/// assert!(m.is_obstacle(Cell::new(0, 0)));
/// assert_eq!(m.cell_of([-0.1, 5.0]), None);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawMaze", into = "RawMaze")]
pub struct Maze {
    rows: usize,
    cols: usize,
    cell_size: f64,
    /// Row-major, `true` for an obstacle.
    blocked: Vec<bool>,
    regions: Vec<Region>,
}

/// The JSON form: occupancy as text rows (`#` obstacle, `.` free), so files stay readable.
#[derive(Serialize, Deserialize)]
struct RawMaze {
    cell_size: f64,
    /// One string per row, row 0 first.
    occupancy: Vec<String>,
    regions: Vec<Region>,
}

impl TryFrom<RawMaze> for Maze {
    type Error = MazeError;
    fn try_from(r: RawMaze) -> Result<Self, MazeError> {
        let text = r.occupancy.join("\n");
        let mut m = Maze::from_text(&text, r.cell_size)?;
        if !m.regions.is_empty() {
            return Err(MazeError::Generator(
                "JSON occupancy must use only `#` and `.`; regions go in `regions`".into(),
            ));
        }
        for reg in r.regions {
            m.add_region(reg)?;
        }
        Ok(m)
    }
}

impl From<Maze> for RawMaze {
    fn from(m: Maze) -> Self {
        let occupancy = (0..m.rows)
            .map(|i| {
                (0..m.cols)
                    .map(|j| if m.blocked[i * m.cols + j] { '#' } else { '.' })
                    .collect()
            })
            .collect();
        RawMaze {
            cell_size: m.cell_size,
            occupancy,
            regions: m.regions,
        }
    }
}

fn check_cell_size(s: f64) -> Result<(), MazeError> {
    if s.is_finite() && s > 0.0 {
        Ok(())
    } else {
        Err(MazeError::BadCellSize(s))
    }
}

impl Maze {
    /// A map from row-major occupancy (`true` = obstacle), without regions.
    pub fn new(
        rows: usize,
        cols: usize,
        cell_size: f64,
        blocked: Vec<bool>,
    ) -> Result<Self, MazeError> {
        if rows == 0 || cols == 0 {
            return Err(MazeError::Empty(format!("{rows} x {cols}")));
        }
        check_cell_size(cell_size)?;
        if blocked.len() != rows * cols {
            return Err(MazeError::BadOccupancy {
                rows,
                cols,
                found: blocked.len(),
            });
        }
        Ok(Maze {
            rows,
            cols,
            cell_size,
            blocked,
            regions: Vec::new(),
        })
    }

    /// An all-free map.
    pub fn open(rows: usize, cols: usize, cell_size: f64) -> Result<Self, MazeError> {
        Maze::new(rows, cols, cell_size, vec![false; rows * cols])
    }

    /// Number of rows `H`.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns `W`.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Side of a cell in metres.
    pub fn cell_size(&self) -> f64 {
        self.cell_size
    }

    /// World extent `[W * s, H * s]`.
    pub fn extent(&self) -> [f64; 2] {
        [
            self.cols as f64 * self.cell_size,
            self.rows as f64 * self.cell_size,
        ]
    }

    /// Whether `c` lies inside the grid.
    pub fn contains(&self, c: Cell) -> bool {
        c.row < self.rows && c.col < self.cols
    }

    pub(crate) fn index(&self, c: Cell) -> usize {
        c.row * self.cols + c.col
    }

    /// Whether `c` is an obstacle; cells outside the grid count as obstacles.
    pub fn is_obstacle(&self, c: Cell) -> bool {
        !self.contains(c) || self.blocked[self.index(c)]
    }

    /// Whether `c` is inside the grid and free.
    pub fn is_free(&self, c: Cell) -> bool {
        !self.is_obstacle(c)
    }

    /// Marks `c` as an obstacle or free. Errors for a cell outside the grid or under a region.
    pub fn set_obstacle(&mut self, c: Cell, blocked: bool) -> Result<(), MazeError> {
        self.check_inside(c)?;
        if blocked && let Some(r) = self.regions.iter().find(|r| r.rect.contains(c)) {
            return Err(MazeError::RegionOnObstacle {
                region: r.name.clone(),
                cell: c,
            });
        }
        let k = self.index(c);
        self.blocked[k] = blocked;
        Ok(())
    }

    /// Blocks `c` whatever lies there (a region's cell too): for questions about what is left
    /// of the map, never for a map a planner uses. Outside the map, nothing happens.
    pub(crate) fn close(&mut self, c: Cell) {
        if self.contains(c) {
            let k = self.index(c);
            self.blocked[k] = true;
        }
    }

    pub(crate) fn check_inside(&self, c: Cell) -> Result<(), MazeError> {
        if self.contains(c) {
            Ok(())
        } else {
            Err(MazeError::CellOutside {
                cell: c,
                rows: self.rows,
                cols: self.cols,
            })
        }
    }

    /// The cell of a world position, `j = floor(x / s)`, `i = floor(y / s)`; `None` out of bounds.
    pub fn cell_of(&self, p: [f64; 2]) -> Option<Cell> {
        let (gx, gy) = (p[0] / self.cell_size, p[1] / self.cell_size);
        if !(gx >= 0.0 && gy >= 0.0) {
            return None; // also NaN
        }
        let (j, i) = (gx.floor(), gy.floor());
        if j < self.cols as f64 && i < self.rows as f64 {
            Some(Cell::new(i as usize, j as usize))
        } else {
            None
        }
    }

    /// The world coordinates of a cell's centre.
    pub fn centre_of(&self, c: Cell) -> [f64; 2] {
        [
            (c.col as f64 + 0.5) * self.cell_size,
            (c.row as f64 + 0.5) * self.cell_size,
        ]
    }

    /// Whether a world position lies in a free cell (out of bounds is never free).
    pub fn is_free_point(&self, p: [f64; 2]) -> bool {
        self.cell_of(p).is_some_and(|c| self.is_free(c))
    }

    /// Every cell, row by row.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        (0..self.rows).flat_map(move |r| (0..self.cols).map(move |c| Cell::new(r, c)))
    }

    /// Every free cell, row by row.
    pub fn free_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        self.cells().filter(|c| self.is_free(*c))
    }

    /// The semantic regions.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// The region called `name`.
    pub fn region(&self, name: &str) -> Option<&Region> {
        self.regions.iter().find(|r| r.name == name)
    }

    /// Adds a region: a rectangle of free cells inside the map with a fresh, valid name.
    pub fn add_region(&mut self, region: Region) -> Result<(), MazeError> {
        if !stl_core::is_valid_name(&region.name) {
            return Err(MazeError::BadRegionName(region.name));
        }
        if self.region(&region.name).is_some() {
            return Err(MazeError::DuplicateRegion(region.name));
        }
        if !self.contains(region.rect.max()) {
            return Err(MazeError::RegionOutside {
                region: region.name,
                rows: self.rows,
                cols: self.cols,
            });
        }
        if let Some(cell) = region.rect.cells().find(|c| self.is_obstacle(*c)) {
            return Err(MazeError::RegionOnObstacle {
                region: region.name,
                cell,
            });
        }
        self.regions.push(region);
        Ok(())
    }

    /// Removes the region called `name` and returns it.
    pub fn take_region(&mut self, name: &str) -> Result<Region, MazeError> {
        let k = self
            .regions
            .iter()
            .position(|r| r.name == name)
            .ok_or_else(|| MazeError::UnknownRegion(name.to_string()))?;
        Ok(self.regions.remove(k))
    }

    /// Removes every region.
    pub fn clear_regions(&mut self) {
        self.regions.clear();
    }

    /// The world box of a cell rectangle.
    pub fn rect_shape(&self, r: &CellRect) -> Shape {
        let s = self.cell_size;
        Shape::Box {
            min: [r.min().col as f64 * s, r.min().row as f64 * s],
            max: [(r.max().col + 1) as f64 * s, (r.max().row + 1) as f64 * s],
        }
    }

    /// The region that contains cell `c`, if any.
    pub fn region_at(&self, c: Cell) -> Option<&Region> {
        self.regions.iter().find(|r| r.rect.contains(c))
    }
}

/// A map resolves `in(NAME)` to its region's box, so formulas evaluate on trajectories directly.
impl Regions for Maze {
    fn shape(&self, name: &str) -> Option<Shape> {
        self.region(name).map(|r| self.rect_shape(&r.rect))
    }

    fn labelled(&self, label: &str) -> Vec<String> {
        let mut names: Vec<String> = self
            .regions()
            .iter()
            .filter(|r| r.label == label)
            .map(|r| r.name.clone())
            .collect();
        names.sort();
        names
    }
}
