//! `nav_msgs/OccupancyGrid`-shaped maps and their coarsening to planning cells.

use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::frame::MapFrame;
use crate::grid::Maze;

/// The value of a free pixel in an [`OccupancyGrid`].
pub const OCCUPANCY_FREE: i8 = 0;
/// The value of a surely occupied pixel.
pub const OCCUPANCY_OCCUPIED: i8 = 100;
/// The value of an unknown pixel.
pub const OCCUPANCY_UNKNOWN: i8 = -1;

/// An occupancy grid as ROS publishes it (`nav_msgs/OccupancyGrid`): `width x height` pixels
/// of `resolution` metres, row-major from the bottom row (`y = origin[1]`) up, each `-1`
/// (unknown) or an occupancy probability in percent, `0..=100`.
///
/// ```
/// use stl_maze::OccupancyGrid;
/// // Two rows of three pixels: the bottom row free, the top row's middle pixel occupied.
/// let grid = OccupancyGrid::new(3, 2, 0.5, [-1.0, 2.0], vec![0, 0, 0, 0, 100, -1]).unwrap();
/// assert_eq!(grid.value(1, 1), 100); // column 1, row 1 (the top row)
/// assert_eq!(grid.pixel_of([-0.6, 2.7]), Some((0, 1)));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    data: Vec<i8>,
}

/// What a planning cell does with unknown pixels (`-1`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnknownCells {
    /// Unknown space is an obstacle: the robot never plans through what the map has not seen.
    #[default]
    Obstacle,
    /// Unknown space is free (a map whose unknown pixels are known to be open floor).
    Free,
}

/// The side of a planning cell in the planner's own metres: the scale stl-zero's motion
/// defaults, trackers and learned models are made for (its text maps' cells).
pub const PLANNER_CELL_SIZE: f64 = 12.0;

/// How [`OccupancyGrid::coarsen`] turns pixels into planning cells.
///
/// The rule: a planning cell is free when no blocking pixel (occupied, or unknown under
/// [`UnknownCells::Obstacle`]) lies within `robot_radius` of the cell's square, measured as
/// the square grown by the radius on every side (so the corners are conservative). A disc of
/// `robot_radius` centred anywhere in a free cell then touches no blocking pixel. A cell that
/// the image does not cover entirely (at the top or right edge) is an obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoarsenOptions {
    /// Side of a planning cell in metres: a whole number of pixels.
    pub cell_size: f64,
    /// Radius of the robot in metres (`>= 0`).
    pub robot_radius: f64,
    /// What unknown pixels are.
    pub unknown: UnknownCells,
    /// A pixel with at least this occupancy (percent) blocks; the default 65 matches
    /// map_server's default `occupied_thresh` of 0.65.
    pub occupied_from: u8,
    /// The side of a planning cell in the planner's metres; the frame's scale is this over
    /// `cell_size`. Default [`PLANNER_CELL_SIZE`], so the planner's speeds keep their ratio to
    /// a cell: on 1 m cells a nominal cruise of 2 planner metres per step is 1/6 m per step.
    pub planner_cell: f64,
}

impl CoarsenOptions {
    /// Cells of `cell_size` metres for a robot of `robot_radius`, unknown space an obstacle.
    pub fn new(cell_size: f64, robot_radius: f64) -> Self {
        CoarsenOptions {
            cell_size,
            robot_radius,
            unknown: UnknownCells::Obstacle,
            occupied_from: DEFAULT_OCCUPIED_FROM,
            planner_cell: PLANNER_CELL_SIZE,
        }
    }
}

/// The default [`CoarsenOptions::occupied_from`].
pub const DEFAULT_OCCUPIED_FROM: u8 = 65;

impl OccupancyGrid {
    /// A grid from its parts. Errors for an empty grid, a resolution that is not positive and
    /// finite, a non-finite origin, data of the wrong length or a value outside `-1..=100`.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        data: Vec<i8>,
    ) -> Result<Self, MazeError> {
        if width == 0 || height == 0 {
            return Err(MazeError::Empty(format!("{width} x {height} pixels")));
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(MazeError::BadCellSize(resolution));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(MazeError::BadOrigin(origin));
        }
        if data.len() != width * height {
            return Err(MazeError::BadOccupancy {
                rows: height,
                cols: width,
                found: data.len(),
            });
        }
        if let Some(index) = data.iter().position(|v| !(-1..=100).contains(v)) {
            return Err(MazeError::BadOccupancyValue {
                index,
                value: data[index],
            });
        }
        Ok(OccupancyGrid {
            width,
            height,
            resolution,
            origin,
            data,
        })
    }

    /// Pixels per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows of pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Side of a pixel in metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Map coordinates (metres) of the bottom-left corner of pixel `(0, 0)`.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// The values, row-major from the bottom row.
    pub fn data(&self) -> &[i8] {
        &self.data
    }

    /// The value of pixel column `x`, row `y` (row 0 at the bottom). Panics outside the grid.
    pub fn value(&self, x: usize, y: usize) -> i8 {
        self.data[y * self.width + x]
    }

    /// The pixel `(x, y)` holding a point in map metres; `None` outside the grid.
    pub fn pixel_of(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let gx = (p[0] - self.origin[0]) / self.resolution;
        let gy = (p[1] - self.origin[1]) / self.resolution;
        if !(gx >= 0.0 && gy >= 0.0) {
            return None;
        }
        let (x, y) = (gx.floor(), gy.floor());
        (x < self.width as f64 && y < self.height as f64).then_some((x as usize, y as usize))
    }

    /// The planning grid of `options` ([`CoarsenOptions`] states the rule), its cells
    /// `options.planner_cell` planner metres, and the frame that places it in map metres:
    /// planning row 0 is the grid's bottom row, the map's origin is the frame's, and its scale
    /// is `planner_cell / cell_size`. Takes time linear in the pixels.
    ///
    /// ```
    /// use stl_maze::{Cell, CoarsenOptions, OccupancyGrid};
    /// // 4 x 2 pixels of 0.5 m; one occupied pixel at column 3, row 0.
    /// let grid = OccupancyGrid::new(4, 2, 0.5, [10.0, 0.0], vec![0, 0, 0, 100, 0, 0, 0, 0]).unwrap();
    /// let (maze, frame) = grid.coarsen(&CoarsenOptions::new(1.0, 0.0)).unwrap();
    /// assert_eq!((maze.rows(), maze.cols(), maze.cell_size(), frame.scale()), (1, 2, 12.0, 12.0));
    /// assert!(maze.is_free(Cell::new(0, 0)) && maze.is_obstacle(Cell::new(0, 1)));
    /// assert_eq!(frame.to_world(maze.centre_of(Cell::new(0, 0))), [10.5, 0.5]);
    /// // A robot of 0.75 m cannot use the left cell either: the pixel is within its radius.
    /// let (maze, _) = grid.coarsen(&CoarsenOptions::new(1.0, 0.75)).unwrap();
    /// assert!(maze.is_obstacle(Cell::new(0, 0)));
    /// ```
    pub fn coarsen(&self, options: &CoarsenOptions) -> Result<(Maze, MapFrame), MazeError> {
        let k = pixels_per_cell(options.cell_size, self.resolution)?;
        let r = options.robot_radius;
        if !(r.is_finite() && r >= 0.0) {
            return Err(MazeError::BadRobotRadius(r));
        }
        // Pixels a radius reaches beyond the cell's square, rounded up: conservative.
        let reach = (r / self.resolution - 1e-9).ceil().max(0.0) as usize;
        let blocking = |v: i8| match v {
            OCCUPANCY_UNKNOWN => options.unknown == UnknownCells::Obstacle,
            v => v >= options.occupied_from as i8,
        };
        let cols = self.width.div_ceil(k);
        let rows = self.height.div_ceil(k);
        // The pixels of cell index `c` along an axis of `n` pixels, grown by the reach.
        let grown =
            |c: usize, n: usize| (c * k).saturating_sub(reach)..((c + 1) * k + reach).min(n);
        // Pass 1: per pixel row, whether each cell column's grown x-range holds a blocking pixel.
        let mut row_hits = vec![false; self.height * cols];
        let mut prefix = vec![0u32; self.width + 1];
        for y in 0..self.height {
            let row = &self.data[y * self.width..(y + 1) * self.width];
            for (x, &v) in row.iter().enumerate() {
                prefix[x + 1] = prefix[x] + u32::from(blocking(v));
            }
            for c in 0..cols {
                let span = grown(c, self.width);
                row_hits[y * cols + c] = prefix[span.end] > prefix[span.start];
            }
        }
        // Pass 2: per cell column, whether the grown y-range holds such a row.
        let mut blocked = vec![false; rows * cols];
        let mut column = vec![0u32; self.height + 1];
        for c in 0..cols {
            for y in 0..self.height {
                column[y + 1] = column[y] + u32::from(row_hits[y * cols + c]);
            }
            for i in 0..rows {
                let span = grown(i, self.height);
                let partial = (c + 1) * k > self.width || (i + 1) * k > self.height;
                blocked[i * cols + c] = partial || column[span.end] > column[span.start];
            }
        }
        let planner_cell = options.planner_cell;
        let maze = Maze::new(rows, cols, planner_cell, blocked)?;
        let frame = MapFrame::with_scale(self.origin, planner_cell / (k as f64 * self.resolution))?;
        Ok((maze, frame))
    }
}

/// The whole number of pixels in a cell of `cell_size` metres, or the error that says why
/// there is none.
fn pixels_per_cell(cell_size: f64, resolution: f64) -> Result<usize, MazeError> {
    if !(cell_size.is_finite() && cell_size > 0.0) {
        return Err(MazeError::BadCellSize(cell_size));
    }
    let ratio = cell_size / resolution;
    let k = ratio.round();
    if k < 1.0 || (ratio - k).abs() > 1e-6 * ratio.max(1.0) {
        return Err(MazeError::CellNotWholePixels {
            cell_size,
            resolution,
        });
    }
    Ok(k as usize)
}
