//! Map events: the JSON format, applying changes, and the errors bad events get.

use stl_maze::{Cell, CellRect, MapChange, MapEvent, MapEvents, Maze, MazeError};

fn maze() -> Maze {
    Maze::from_text("A...\n.#..\n...B", 12.0).unwrap()
}

#[test]
fn events_round_trip_through_json_in_step_order() {
    let events = MapEvents::new(vec![
        MapEvent::new(9, MapChange::RemoveRegion { region: "B".into() }),
        MapEvent::new(
            3,
            MapChange::Block {
                cells: vec![Cell::new(0, 2), Cell::new(1, 2)],
            },
        ),
        MapEvent::new(
            3,
            MapChange::Free {
                cells: vec![Cell::new(1, 1)],
            },
        ),
    ]);
    let steps: Vec<usize> = events.events().iter().map(|e| e.step).collect();
    assert_eq!(steps, [3, 3, 9]);
    // Same-step events keep their order: the block, then the free.
    assert!(matches!(events.events()[0].change, MapChange::Block { .. }));
    let text = serde_json::to_string(&events).unwrap();
    assert!(
        text.starts_with(r#"{"events":[{"step":3,"kind":"block","cells":"#),
        "{text}"
    );
    let back: MapEvents = serde_json::from_str(&text).unwrap();
    assert_eq!(back, events);
    let end = events.validate(&maze()).unwrap();
    assert!(end.is_obstacle(Cell::new(0, 2)) && end.is_free(Cell::new(1, 1)));
    assert!(end.region("B").is_none() && end.region("A").is_some());
}

#[test]
fn regions_move_appear_and_go() {
    let mut m = maze();
    let to = CellRect::single(Cell::new(2, 0));
    m.apply(&MapChange::MoveRegion {
        region: "A".into(),
        to,
    })
    .unwrap();
    assert_eq!(m.region("A").unwrap().rect, to);
    m.apply(&MapChange::AddRegion {
        region: "C".into(),
        rect: CellRect::new(Cell::new(0, 2), Cell::new(0, 3)).unwrap(),
        label: Some("charger".into()),
    })
    .unwrap();
    assert_eq!(m.region_at(Cell::new(0, 3)).unwrap().name, "C");
    assert_eq!(
        stl_core::Regions::labelled(&m, "charger"),
        vec!["C".to_string()]
    );
    m.apply(&MapChange::RemoveRegion { region: "C".into() })
        .unwrap();
    assert!(m.region("C").is_none());
}

#[test]
fn bad_events_are_typed_errors_and_change_nothing() {
    let m = maze();
    let mut n = m.clone();
    // The second cell lies outside: the first is not blocked either.
    let e = n
        .apply(&MapChange::Block {
            cells: vec![Cell::new(0, 1), Cell::new(7, 0)],
        })
        .unwrap_err();
    assert!(matches!(e, MazeError::CellOutside { .. }), "{e}");
    assert_eq!(n, m);
    let e = n
        .apply(&MapChange::RemoveRegion { region: "Z".into() })
        .unwrap_err();
    assert_eq!(e, MazeError::UnknownRegion("Z".into()));
    // Blocking a region's cell, or moving a region onto an obstacle.
    assert!(matches!(
        n.apply(&MapChange::Block {
            cells: vec![Cell::new(0, 0)]
        }),
        Err(MazeError::RegionOnObstacle { .. })
    ));
    assert!(matches!(
        n.apply(&MapChange::MoveRegion {
            region: "A".into(),
            to: CellRect::single(Cell::new(1, 1))
        }),
        Err(MazeError::RegionOnObstacle { .. })
    ));
    assert_eq!(n, m);
    // In a list, the error names the event.
    let events = MapEvents::new(vec![
        MapEvent::new(
            2,
            MapChange::Free {
                cells: vec![Cell::new(1, 1)],
            },
        ),
        MapEvent::new(
            4,
            MapChange::MoveRegion {
                region: "Q".into(),
                to: CellRect::single(Cell::new(1, 1)),
            },
        ),
    ]);
    let e = events.validate(&m).unwrap_err();
    assert!(
        matches!(
            e,
            MazeError::Event {
                index: 1,
                step: 4,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "map event 1 (step 4): the map has no region `Q`"
    );
    // A rectangle turned inside out does not parse.
    let bad = r#"{"events": [{"step": 1, "kind": "add_region", "region": "C",
        "rect": {"min": {"row": 2, "col": 2}, "max": {"row": 1, "col": 1}}}]}"#;
    assert!(serde_json::from_str::<MapEvents>(bad).is_err());
}

#[test]
fn a_trigger_round_trips_and_one_outside_the_map_is_named() {
    let text = r#"{"events": [
        {"step": 6, "kind": "block", "cells": [{"row": 1, "col": 3}]},
        {"step": 9, "trigger": {"row": 2, "col": 1}, "kind": "remove_region", "region": "B"}]}"#;
    let events: MapEvents = serde_json::from_str(text).unwrap();
    assert_eq!(events.events()[0].trigger, None);
    assert_eq!(events.events()[1].trigger, Some(Cell::new(2, 1)));
    let back: MapEvents = serde_json::from_str(&serde_json::to_string(&events).unwrap()).unwrap();
    assert_eq!(back, events);
    // Without a trigger the field is left out of the JSON.
    let text = serde_json::to_string(&events.events()[0]).unwrap();
    assert!(!text.contains("trigger"), "{text}");
    // A trigger cell must lie on the map (3 x 4): the error names the event.
    let bad = MapEvents::new(vec![
        MapEvent::new(
            2,
            MapChange::Free {
                cells: vec![Cell::new(1, 1)],
            },
        ),
        MapEvent::new(5, MapChange::RemoveRegion { region: "B".into() })
            .with_trigger(Cell::new(3, 0)),
    ]);
    let e = bad.validate(&maze()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "map event 1 (step 5): cell (row 3, col 0) lies outside the 3 x 4 map"
    );
}
