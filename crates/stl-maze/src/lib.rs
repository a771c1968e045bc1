//! # stl-maze
//!
//! Grid maps for STL planning: an `H x W` occupancy grid embedded in the plane ([`Maze`]), the
//! paper's world-to-cell mapping, semantic regions that become `in(A)` atoms of `stl-core`,
//! exact segment collision, clearance, BFS reachability ([`Reachability`]), and seeded map
//! generators with region placement. Real maps come in as ROS map_server files
//! ([`load_ros_map`]) or `nav_msgs/OccupancyGrid` data ([`OccupancyGrid`]), coarsened to
//! planning cells for a robot's radius ([`OccupancyGrid::coarsen`]), placed in map metres by a
//! [`MapFrame`], with named regions from a [`RegionsFile`].
//!
//! ```
//! use stl_core::{Monitor, MonitorOptions, Signal, parse};
//! use stl_maze::{Cell, Maze};
//!
//! let maze = Maze::from_text("#####\n#A..#\n###.#\n#B..#\n#####", 12.0).unwrap();
//! let reach = maze.bfs(Cell::new(1, 3)).unwrap();
//! assert_eq!(reach.region_cost(maze.region("A").unwrap()), Some(2));
//! assert_eq!(reach.region_cost(maze.region("B").unwrap()), Some(4));
//!
//! // Regions resolve `in(A)` directly: a path from (1,3) to A's cell centre.
//! let path = Signal::from_xy(&[maze.centre_of(Cell::new(1, 3)), maze.centre_of(Cell::new(1, 1))]).unwrap();
//! let m = Monitor::new(&parse("F[0,1] in(A)").unwrap(), &maze, MonitorOptions::default()).unwrap();
//! assert_eq!(m.robustness(&path).unwrap(), 6.0); // half a cell inside
//! ```

#![warn(missing_docs)]

mod buildings;
mod collision;
mod error;
mod events;
mod frame;
mod generate;
mod grid;
mod occupancy;
mod reach;
mod regions_file;
mod ros_map;
mod text;

pub use buildings::{BuildingLayout, office_floor, warehouse_floor};
pub use error::MazeError;
pub use events::{MapChange, MapEvent, MapEvents};
pub use frame::MapFrame;
pub use generate::{
    MapPreset, REGION_LETTERS, perfect_maze, place_regions, random_obstacles, rooms_with_doors,
    warehouse,
};
pub use grid::{Cell, CellRect, Maze, Region};
pub use occupancy::{
    CoarsenOptions, DEFAULT_OCCUPIED_FROM, OCCUPANCY_FREE, OCCUPANCY_OCCUPIED, OCCUPANCY_UNKNOWN,
    OccupancyGrid, PLANNER_CELL_SIZE, UnknownCells,
};
pub use reach::Reachability;
pub use regions_file::{RegionGeometry, RegionSpec, RegionsFile};
pub use ros_map::{MapMode, MapYaml, Pixels, RosMapError, RosMapProblem, load_ros_map};
