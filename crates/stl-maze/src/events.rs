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
        /// Its label (`in(@label)` then holds in it too); its name when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        label: Option<String>,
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
            MapChange::AddRegion {
                region,
                rect: r,
                label,
            } => {
                write!(f, "add {region} at {}", rect(r))?;
                match label {
                    Some(l) => write!(f, " labelled {l}"),
                    None => Ok(()),
                }
            }
            MapChange::RemoveRegion { region } => write!(f, "remove {region}"),
        }
    }
}

/// A change that takes effect at a step of the execution, or earlier when the robot reaches
/// its trigger cell first.
///
/// A trigger ties an event to where the robot is rather than to the clock alone (a door that
/// closes as the robot comes into the hall before it): scripted against one robot's timing,
/// such an event meets a robot that drives the same way faster at the same place instead of
/// closer to the change. The JSON form adds `"trigger": {"row": R, "col": C}` to the event.
///
/// ```
/// use stl_maze::{Cell, MapChange, MapEvent};
/// let e = MapEvent::new(40, MapChange::Block { cells: vec![Cell::new(1, 5)] })
///     .with_trigger(Cell::new(1, 2));
/// let text = serde_json::to_string(&e).unwrap();
/// assert_eq!(
///     text,
///     r#"{"step":40,"trigger":{"row":1,"col":2},"kind":"block","cells":[{"row":1,"col":5}]}"#
/// );
/// assert_eq!(serde_json::from_str::<MapEvent>(&text).unwrap(), e);
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapEvent {
    /// The step from which the change holds (its latest step when it has a trigger).
    pub step: usize,
    /// A cell that brings the change forward: it holds from the first step before `step` at
    /// which the robot stands in this cell (and no earlier than the event before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger: Option<Cell>,
    /// The change.
    #[serde(flatten)]
    pub change: MapChange,
}

impl MapEvent {
    /// `change` at `step`, with no trigger.
    pub fn new(step: usize, change: MapChange) -> Self {
        MapEvent {
            step,
            trigger: None,
            change,
        }
    }

    /// The same event, brought forward when the robot reaches `cell` before its step.
    pub fn with_trigger(self, cell: Cell) -> Self {
        MapEvent {
            trigger: Some(cell),
            ..self
        }
    }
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

    /// Applies every event to a copy of `maze` in order; the first that cannot apply (or whose
    /// trigger cell lies outside the map) is an error that names it ([`MazeError::Event`]).
    /// Returns the final map.
    pub fn validate(&self, maze: &Maze) -> Result<Maze, MazeError> {
        let mut m = maze.clone();
        for (index, e) in self.events.iter().enumerate() {
            let named = |source| MazeError::Event {
                index,
                step: e.step,
                source: Box::new(source),
            };
            if let Some(cell) = e.trigger {
                m.check_inside(cell).map_err(named)?;
            }
            m.apply(&e.change).map_err(named)?;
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
            MapChange::AddRegion {
                region,
                rect,
                label,
            } => m.add_region(Region {
                name: region.clone(),
                label: label.clone().unwrap_or_else(|| region.clone()),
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
