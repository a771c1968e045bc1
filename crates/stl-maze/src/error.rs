//! The error type of `stl-maze`.

use thiserror::Error;

use crate::grid::Cell;

/// Every error that `stl-maze` reports.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum MazeError {
    /// A map with no rows or no columns.
    #[error("empty map: {0}")]
    Empty(String),
    /// Rows of different lengths in a text map (`line` is 1-based).
    #[error("ragged map: line {line} has {found} cells, line 1 has {expected}")]
    Ragged {
        /// The offending line.
        line: usize,
        /// Its length.
        found: usize,
        /// The first line's length.
        expected: usize,
    },
    /// A line after the grid of a text map that is not `LETTER: label`.
    #[error("line {line} of the map, `{text}`: expected `LETTER: label` (a region's label)")]
    BadLabelLine {
        /// 1-based line.
        line: usize,
        /// The line.
        text: String,
    },
    /// A character that is not `#`, `.` or a letter (`line`, `column` 1-based).
    #[error("unknown character `{ch}` at line {line}, column {column}")]
    UnknownChar {
        /// The character.
        ch: char,
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
    },
    /// A cell size that is zero, negative, NaN or infinite.
    #[error("cell size must be positive and finite, got {0}")]
    BadCellSize(f64),
    /// Occupancy data of the wrong length.
    #[error("occupancy has {found} cells, expected {rows} x {cols}")]
    BadOccupancy {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Cells given.
        found: usize,
    },
    /// A region that covers an obstacle cell.
    #[error("region `{region}` covers obstacle cell {cell}")]
    RegionOnObstacle {
        /// The region.
        region: String,
        /// The obstacle cell.
        cell: Cell,
    },
    /// A region that reaches outside the map.
    #[error("region `{region}` reaches outside the {rows} x {cols} map")]
    RegionOutside {
        /// The region.
        region: String,
        /// Map rows.
        rows: usize,
        /// Map columns.
        cols: usize,
    },
    /// The cells of a letter in a text map that do not form a rectangle.
    #[error("region `{0}` is not a rectangle of cells")]
    RegionNotRectangle(String),
    /// Two regions with the same name.
    #[error("region `{0}` is defined twice")]
    DuplicateRegion(String),
    /// A region name that STL text cannot refer to.
    #[error("`{0}` cannot name a region (use letters, digits and `_`, not a reserved word)")]
    BadRegionName(String),
    /// A cell outside the map.
    #[error("cell {cell} lies outside the {rows} x {cols} map")]
    CellOutside {
        /// The cell.
        cell: Cell,
        /// Map rows.
        rows: usize,
        /// Map columns.
        cols: usize,
    },
    /// A world position outside the map.
    #[error("position ({}, {}) lies outside the map", .0[0], .0[1])]
    PointOutside([f64; 2]),
    /// A start (or other required free) cell that is an obstacle.
    #[error("cell {0} is an obstacle")]
    CellBlocked(Cell),
    /// A region name the map does not have.
    #[error("the map has no region `{0}`")]
    UnknownRegion(String),
    /// A map event that cannot apply to the map as it is by then.
    #[error("map event {index} (step {step}): {source}")]
    Event {
        /// Its number in step order (0 is the first).
        index: usize,
        /// Its step.
        step: usize,
        /// Why it cannot apply.
        source: Box<MazeError>,
    },
    /// A map origin that is not a finite point.
    #[error("map origin ({}, {}) is not a finite point", .0[0], .0[1])]
    BadOrigin([f64; 2]),
    /// An occupancy value outside `-1..=100` (`index` in the row-major data).
    #[error("occupancy value {value} at index {index} is outside -1..=100")]
    BadOccupancyValue {
        /// Its index.
        index: usize,
        /// The value.
        value: i8,
    },
    /// A robot radius that is negative or not finite.
    #[error("robot radius must be a finite number of metres >= 0, got {0}")]
    BadRobotRadius(f64),
    /// A planning cell that is not a whole number of the map's pixels.
    #[error("cell size {cell_size} m is not a whole number of {resolution} m pixels")]
    CellNotWholePixels {
        /// The cell size asked for.
        cell_size: f64,
        /// The map's resolution.
        resolution: f64,
    },
    /// A region of a regions file whose shape means nothing.
    #[error("region `{region}`: {reason}")]
    BadRegionShape {
        /// The region.
        region: String,
        /// What is wrong.
        reason: String,
    },
    /// A region of a regions file with a vertex off the map.
    #[error("region `{region}` has a vertex ({}, {}) off the map", .point[0], .point[1])]
    RegionOffMap {
        /// The region.
        region: String,
        /// The vertex, in map metres.
        point: [f64; 2],
    },
    /// A region of a regions file that holds no cell centre.
    #[error("region `{0}` holds no cell centre: draw it over at least one whole cell")]
    RegionHoldsNoCell(String),
    /// A region of a regions file whose cells are all obstacles.
    #[error("region `{0}` lies on obstacle cells only")]
    RegionOnObstaclesOnly(String),
    /// A generator asked for something it cannot produce.
    #[error("generator: {0}")]
    Generator(String),
}
