//! Maps from files: the text form, the JSON form, or a ROS map_server `map.yaml` coarsened to
//! planning cells; with an optional regions file, placed in map metres by a [`MapFrame`].

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use stl_maze::{CoarsenOptions, MapFrame, Maze, RegionsFile, UnknownCells, load_ros_map};

use crate::error::CliError;
use crate::files::{parse_json, read_input, read_json};

/// The default cell size of a text map, metres.
pub const TEXT_CELL_SIZE: f64 = 12.0;
/// The default planning cell of a ROS map, metres.
pub const ROS_CELL_SIZE: f64 = 1.0;
/// The default robot radius a ROS map is coarsened for, metres.
pub const ROS_ROBOT_RADIUS: f64 = 0.3;

/// `--unknown`: what the unknown pixels of a ROS map are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum UnknownArg {
    /// Obstacles: the robot never plans through unseen space.
    Obstacle,
    /// Free space.
    Free,
}

/// Where the map comes from and how it becomes a planning grid.
#[derive(Args, Clone, Debug)]
#[command(next_help_heading = "Map")]
pub struct MapArgs {
    /// Map file: the text form (`#`, `.`, region letters), JSON, or a ROS map_server
    /// `map.yaml` (with its PGM or PNG); `-` reads text or JSON from standard input.
    #[arg(long)]
    pub map: PathBuf,
    /// Cell size in metres (its help names the defaults, which differ by kind of map).
    #[arg(long, help = cell_size_help())]
    pub cell_size: Option<f64>,
    /// ROS maps: the robot's radius in metres; a planning cell is free only when no occupied
    /// pixel lies within it of the cell (text maps have no pixels to keep clear of).
    #[arg(long, default_value_t = ROS_ROBOT_RADIUS)]
    pub robot_radius: f64,
    /// ROS maps: what unknown pixels are.
    #[arg(long, value_enum, default_value_t = UnknownArg::Obstacle)]
    pub unknown: UnknownArg,
    /// Regions file (JSON): named rectangles or polygons in map metres with optional labels,
    /// `{"regions": [{"name": "dock", "label": "dock", "rect": {"min": [X, Y], "max": [X, Y]}},
    /// {"name": "C1", "polygon": [[X, Y], ...]}]}`.
    #[arg(long)]
    pub regions: Option<PathBuf>,
}

/// The help of `--cell-size`, with the defaults of both kinds of map.
fn cell_size_help() -> String {
    format!(
        "Cell size in metres: a text map's cells (default {TEXT_CELL_SIZE}), or the planning \
         cells a ROS map is coarsened to, a whole number of its pixels (default {ROS_CELL_SIZE})"
    )
}

/// A planning grid and where it lies in map metres.
pub struct LoadedMap {
    /// The grid the planner works on.
    pub maze: Maze,
    /// Its placement in map coordinates.
    pub frame: MapFrame,
}

/// Whether `path` names a ROS map_server YAML file.
fn is_ros_yaml(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"))
}

impl MapArgs {
    /// The map these arguments name, with its regions file applied.
    pub fn load(&self) -> Result<LoadedMap, CliError> {
        let mut loaded = if is_ros_yaml(&self.map) {
            let grid = load_ros_map(&self.map)?;
            let options = CoarsenOptions {
                unknown: match self.unknown {
                    UnknownArg::Obstacle => UnknownCells::Obstacle,
                    UnknownArg::Free => UnknownCells::Free,
                },
                ..CoarsenOptions::new(self.cell_size.unwrap_or(ROS_CELL_SIZE), self.robot_radius)
            };
            let (maze, frame) = grid.coarsen(&options)?;
            LoadedMap { maze, frame }
        } else {
            let maze = load_map(&self.map, self.cell_size.unwrap_or(TEXT_CELL_SIZE))?;
            LoadedMap {
                maze,
                frame: MapFrame::default(),
            }
        };
        if let Some(path) = &self.regions {
            let file: RegionsFile = read_json(path)?;
            file.apply(&mut loaded.maze, &loaded.frame)
                .map_err(|e| CliError::MapFile {
                    file: path.clone(),
                    source: e,
                })?;
        }
        Ok(loaded)
    }
}

/// Reads a text or JSON map: JSON when the file starts with `{`, else the text form with
/// `cell_size`; `-` reads standard input.
pub fn load_map(path: &Path, cell_size: f64) -> Result<Maze, CliError> {
    let text = read_input(path)?;
    if text.trim_start().starts_with('{') {
        parse_json(&text, path)
    } else {
        Maze::from_text(&text, cell_size).map_err(|e| CliError::MapFile {
            file: path.to_path_buf(),
            source: e,
        })
    }
}
