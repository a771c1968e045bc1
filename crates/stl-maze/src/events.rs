//! Maps that change during execution: timed changes (cells blocked or freed, regions moved,
//! added or removed), their JSON format, and applying them with typed errors.
//!
//! ```
//! use stl_maze::{Cell, MapChange, MapEvent, MapEvents, Maze};
//! let mut m = Maze::from_text("A...\n....", 12.0).unwrap();
//! let events: MapEvents = serde_json::from_str(
//!     r#"{"events": [{"step": 5, "kind": "block", "cells": [{"row": 0, "col": 2}]}]}"#,
//! ).unwrap();
//! events.validate(&m).unwrap();
//! m.apply(&events.events()[0].change).unwrap();
//! assert!(m.is_obstacle(Cell::new(0, 2)));
//! ```

use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::grid::{Cell, CellRect, Maze, Region};

/// One change of a map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MapChange {
    /// These cells become obstacles (a closed door, a pallet in an aisle).
    Block {
        /// The cells.
        cells: Vec<Cell>,
    },
    /// These cells become free.
    Free {
        /// The cells.
        cells: Vec<Cell>,
    },
    /// A region's cells move to another rectangle (a charging station in another bay).
    MoveRegion {
        /// The region.
        region: String,
        /// Its new cells.
        to: CellRect,
    },
    /// A new region.
    AddRegion {
        /// Its name.
        region: String,
        /// Its cells.
        rect: CellRect,
    },
    /// A region that goes away (its atoms then hold nowhere).
    RemoveRegion {
        /// The region.
        region: String,
    },
}

impl MapChange {
    /// The cells this change blocks (empty for the others).
    pub fn blocked_cells(&self) -> &[Cell] {
        match self {
            MapChange::Block { cells } => cells,
            _ => &[],
        }
    }
}

impl std::fmt::Display for MapChange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cells = |c: &[Cell]| {
            c.iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        };
        let rect = |r: &CellRect| format!("{} to {}", r.min(), r.max());
        match self {
            MapChange::Block { cells: c } => write!(f, "block {}", cells(c)),
            MapChange::Free { cells: c } => write!(f, "free {}", cells(c)),
            MapChange::MoveRegion { region, to } => write!(f, "move {region} to {}", rect(to)),
            MapChange::AddRegion { region, rect: r } => write!(f, "add {region} at {}", rect(r)),
            MapChange::RemoveRegion { region } => write!(f, "remove {region}"),
        }
    }
}

/// A change that takes effect at a step of the execution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapEvent {
    /// The step from which the change holds.
    pub step: usize,
    /// The change.
    #[serde(flatten)]
    pub change: MapChange,
}

/// Timed map changes in step order (events of the same step keep their order). The JSON
/// form is `{"events": [{"step": 12, "kind": "block", "cells": [{"row": 1, "col": 3}]}, ...]}`
/// with kinds `block`, `free` (`cells`), `move_region` (`region`, `to`), `add_region`
/// (`region`, `rect`) and `remove_region` (`region`); rectangles are `{"min": CELL, "max":
/// CELL}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "RawEvents", into = "RawEvents")]
pub struct MapEvents {
    events: Vec<MapEvent>,
}

#[derive(Serialize, Deserialize)]
struct RawEvents {
    events: Vec<MapEvent>,
}

impl From<RawEvents> for MapEvents {
    fn from(r: RawEvents) -> Self {
        MapEvents::new(r.events)
    }
}

impl From<MapEvents> for RawEvents {
    fn from(e: MapEvents) -> Self {
        RawEvents { events: e.events }
    }
}

impl MapEvents {
    /// The events, sorted by step (stable).
    pub fn new(mut events: Vec<MapEvent>) -> Self {
        events.sort_by_key(|e| e.step);
        MapEvents { events }
    }

    /// The events in step order.
    pub fn events(&self) -> &[MapEvent] {
        &self.events
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// Applies every event to a copy of `maze` in order; the first that cannot apply is an
    /// error that names it ([`MazeError::Event`]). Returns the final map.
    pub fn validate(&self, maze: &Maze) -> Result<Maze, MazeError> {
        let mut m = maze.clone();
        for (index, e) in self.events.iter().enumerate() {
            m.apply(&e.change).map_err(|source| MazeError::Event {
                index,
                step: e.step,
                source: Box::new(source),
            })?;
        }
        Ok(m)
    }
}

impl Maze {
    /// Applies one change, all or nothing: a cell outside the map, a blocked cell under a
    /// region, an unknown region or a region moved onto obstacles is an error and leaves the
    /// map as it was.
    pub fn apply(&mut self, change: &MapChange) -> Result<(), MazeError> {
        let mut m = self.clone();
        match change {
            MapChange::Block { cells } | MapChange::Free { cells } => {
                let blocked = matches!(change, MapChange::Block { .. });
                for c in cells {
                    m.set_obstacle(*c, blocked)?;
                }
            }
            MapChange::MoveRegion { region, to } => {
                let old = m.take_region(region)?;
                m.add_region(Region { rect: *to, ..old })?;
            }
            MapChange::AddRegion { region, rect } => m.add_region(Region {
                name: region.clone(),
                label: String::new(),
                rect: *rect,
            })?,
            MapChange::RemoveRegion { region } => {
                m.take_region(region)?;
            }
        }
        *self = m;
        Ok(())
    }
}
