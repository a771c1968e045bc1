//! Named regions given in map metres (a regions file), snapped to the cells of a planning grid.

use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::frame::MapFrame;
use crate::grid::{Cell, CellRect, Maze, Region};

/// A regions file: named regions in map metres, each a rectangle or a polygon with an optional
/// semantic label. Its JSON form:
///
/// ```json
/// {"regions": [
///   {"name": "dock", "label": "dock", "rect": {"min": [2.0, 1.0], "max": [4.0, 3.0]}},
///   {"name": "C1", "label": "charger", "polygon": [[10, 1], [12, 1], [12, 3], [10, 3]]}
/// ]}
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionsFile {
    /// The regions, in the order they are added.
    pub regions: Vec<RegionSpec>,
}

/// One region of a [`RegionsFile`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionSpec {
    /// The name `in(NAME)` refers to.
    pub name: String,
    /// A semantic label ("charger", "dock", ...); the name when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Where it lies.
    #[serde(flatten)]
    pub geometry: RegionGeometry,
}

/// The shape of a [`RegionSpec`] in map metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionGeometry {
    /// The axis-aligned rectangle between two corners.
    Rect {
        /// Lower-left corner.
        min: [f64; 2],
        /// Upper-right corner.
        max: [f64; 2],
    },
    /// A simple polygon, its vertices in order (at least three).
    Polygon(Vec<[f64; 2]>),
}

impl RegionGeometry {
    /// Whether a point lies inside (the boundary of a rectangle counts; a polygon by the
    /// even-odd rule).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match self {
            RegionGeometry::Rect { min, max } => {
                (min[0]..=max[0]).contains(&p[0]) && (min[1]..=max[1]).contains(&p[1])
            }
            RegionGeometry::Polygon(vs) => {
                let mut inside = false;
                for (k, a) in vs.iter().enumerate() {
                    let b = vs[(k + 1) % vs.len()];
                    if (a[1] > p[1]) != (b[1] > p[1]) {
                        let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                        if p[0] < x {
                            inside = !inside;
                        }
                    }
                }
                inside
            }
        }
    }

    fn vertices(&self) -> Vec<[f64; 2]> {
        match self {
            RegionGeometry::Rect { min, max } => vec![*min, *max],
            RegionGeometry::Polygon(vs) => vs.clone(),
        }
    }

    fn check(&self, name: &str) -> Result<(), MazeError> {
        let bad = |reason: &str| MazeError::BadRegionShape {
            region: name.to_string(),
            reason: reason.to_string(),
        };
        if !self.vertices().iter().flatten().all(|v| v.is_finite()) {
            return Err(bad("a coordinate that is not a finite number"));
        }
        match self {
            RegionGeometry::Rect { min, max } if min[0] > max[0] || min[1] > max[1] => {
                Err(bad("min corner exceeds max corner"))
            }
            RegionGeometry::Polygon(vs) if vs.len() < 3 => Err(bad("fewer than three vertices")),
            _ => Ok(()),
        }
    }
}

impl RegionsFile {
    /// Adds every region to `maze`, placed in map metres by `frame`.
    ///
    /// A region's cells are the cells whose centres lie inside its shape; those of them that
    /// are free must form a rectangle (the planner's regions are rectangles of free cells), so
    /// a rectangle drawn loosely over a wall keeps the free cells beside it. Errors, each
    /// naming the region: a vertex off the map, a shape that holds no cell centre or only
    /// obstacle cells, free cells that are not a rectangle, a bad shape or name, a name used
    /// twice.
    ///
    /// ```
    /// use stl_maze::{Cell, MapFrame, Maze, RegionsFile};
    /// let mut maze = Maze::from_text("....\n....\n###.", 1.0).unwrap();
    /// let frame = MapFrame::new([100.0, 50.0]).unwrap();
    /// let file: RegionsFile = serde_json::from_str(
    ///     r#"{"regions": [{"name": "C", "label": "charger", "rect": {"min": [101.0, 50.0], "max": [103.0, 52.0]}}]}"#,
    /// ).unwrap();
    /// file.apply(&mut maze, &frame).unwrap();
    /// let c = maze.region("C").unwrap();
    /// assert_eq!((c.rect.min(), c.rect.max()), (Cell::new(0, 1), Cell::new(1, 2)));
    /// assert_eq!(c.label, "charger");
    /// ```
    pub fn apply(&self, maze: &mut Maze, frame: &MapFrame) -> Result<(), MazeError> {
        for spec in &self.regions {
            if !stl_core::is_valid_name(&spec.name) {
                return Err(MazeError::BadRegionName(spec.name.clone()));
            }
            if maze.region(&spec.name).is_some() {
                return Err(MazeError::DuplicateRegion(spec.name.clone()));
            }
            let rect = spec.cells(maze, frame)?;
            maze.add_region(Region {
                name: spec.name.clone(),
                label: spec.label.clone().unwrap_or_else(|| spec.name.clone()),
                rect,
            })?;
        }
        Ok(())
    }
}

impl RegionSpec {
    /// The rectangle of free cells this region covers on `maze` (see [`RegionsFile::apply`]).
    pub fn cells(&self, maze: &Maze, frame: &MapFrame) -> Result<CellRect, MazeError> {
        let name = &self.name;
        self.geometry.check(name)?;
        let [w, h] = maze.extent();
        if let Some(p) = self.geometry.vertices().into_iter().find(|p| {
            let q = frame.to_local(*p);
            !(0.0..=w).contains(&q[0]) || !(0.0..=h).contains(&q[1])
        }) {
            return Err(MazeError::RegionOffMap {
                region: name.clone(),
                point: p,
            });
        }
        let inside: Vec<Cell> = maze
            .cells()
            .filter(|c| self.geometry.contains(frame.to_world(maze.centre_of(*c))))
            .collect();
        if inside.is_empty() {
            return Err(MazeError::RegionHoldsNoCell(name.clone()));
        }
        let free: Vec<Cell> = inside.into_iter().filter(|c| maze.is_free(*c)).collect();
        let (Some(first), Some(last)) = (free.first(), free.last()) else {
            return Err(MazeError::RegionOnObstaclesOnly(name.clone()));
        };
        let min_col = free.iter().map(|c| c.col).min().unwrap_or(first.col);
        let max_col = free.iter().map(|c| c.col).max().unwrap_or(last.col);
        let rect = CellRect::new(Cell::new(first.row, min_col), Cell::new(last.row, max_col))
            .expect("cells are listed row by row");
        // The free cells are distinct and inside `rect`: they fill it when they are as many.
        if rect.cells().count() != free.len() {
            return Err(MazeError::RegionNotRectangle(name.clone()));
        }
        Ok(rect)
    }
}
