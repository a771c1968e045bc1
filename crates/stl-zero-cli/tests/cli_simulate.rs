//! `stl-zero simulate`, run as a user would: a corridor closes, the robot replans.

use std::process::{Command, Output};

fn data(name: &str) -> String {
    format!("{}/../../examples/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn simulate(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["simulate", "--map", &data("fork.txt"), "--start", "18,18"])
        .args(["--formula", "F[0,90] in(A) | F[0,90] in(B)"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_replan_is_printed_and_the_baseline_fails() {
    let events = data("fork-events.json");
    let out = simulate(&["--events", &events]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("event 0 at step 8: block (row 1, col 5)"),
        "{text}"
    );
    assert!(text.contains("new plan, branch F[0,82] in(B)"), "{text}");
    assert!(text.trim_end().ends_with("-> MET"), "{text}");
    assert_eq!(out.status.code(), Some(0));
    let out = simulate(&["--events", &events, "--mode", "no-replan"]);
    assert_eq!(out.status.code(), Some(4), "NOT MET exits 4");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("COLLIDES") && text.trim_end().ends_with("NOT MET"),
        "{text}"
    );
}

#[test]
fn json_and_pictures() {
    let dir = std::env::temp_dir().join(format!("stl-zero-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("run.svg");
    let out = simulate(&[
        "--events",
        &data("fork-events.json"),
        "--json",
        "--picture",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["outcome"]["kind"], "met");
    assert_eq!(v["replans"][0]["reason"]["kind"], "collision");
    assert_eq!(v["replans"][0]["result"]["branch"], "F[0,82] in(B)");
    assert_eq!(v["events"][0]["kind"], "block");
    assert_eq!(v["blocked_steps"], serde_json::json!([]));
    assert_eq!(v["collision"], serde_json::Value::Null);
    assert_eq!(v["satisfied"], true);
    let executed: Vec<[f64; 2]> = serde_json::from_value(v["executed"].clone()).unwrap();
    assert_eq!(executed.len(), 91, "one point per step of the horizon");
    assert_eq!(executed[0], [18.0, 18.0]);
    // From outside: the events applied at the steps the run reports, every step judged on
    // the map in force then.
    let maze = stl_maze::Maze::from_text(&std::fs::read_to_string(data("fork.txt")).unwrap(), 12.0)
        .unwrap();
    let changes: Vec<(usize, stl_maze::MapChange)> = v["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["step"].as_u64().unwrap() as usize,
                serde_json::from_value(e.clone()).unwrap(),
            )
        })
        .collect();
    assert_eq!(changes[0].0, 8);
    let maps = stl_verify::Maps::changing(&maze, &changes).unwrap();
    let formula = stl_core::parse("F[0,90] in(A) | F[0,90] in(B)").unwrap();
    let verdict = stl_verify::judge(&formula, &maps, &executed).unwrap();
    assert!(
        verdict.met() && verdict.blocked_steps.is_empty(),
        "{verdict:?}"
    );
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.contains("1 events | 1 replans | met"), "{picture}");
}

#[test]
fn bad_event_files_say_what_is_wrong() {
    let dir = std::env::temp_dir().join(format!("stl-zero-sim-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unknown = dir.join("unknown.json");
    std::fs::write(
        &unknown,
        r#"{"events": [{"step": 3, "kind": "remove_region", "region": "Q"}]}"#,
    )
    .unwrap();
    let out = simulate(&["--events", unknown.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("map event 0 (step 3): the map has no region `Q`"),
        "{err}"
    );
    let on_robot = dir.join("on-robot.json");
    std::fs::write(
        &on_robot,
        r#"{"events": [{"step": 0, "kind": "block", "cells": [{"row": 1, "col": 1}]}]}"#,
    )
    .unwrap();
    let out = simulate(&["--events", on_robot.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("blocks the robot's own cell (row 1, col 1)"),
        "{err}"
    );
    // Told to wait, the block takes effect once the robot has left the cell.
    let out = simulate(&["--events", on_robot.to_str().unwrap(), "--on-robot", "wait"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("(due at step 0, waited for the robot to leave)")
            && text.trim_end().ends_with("-> MET"),
        "{text}"
    );
    let out = simulate(&[
        "--events",
        on_robot.to_str().unwrap(),
        "--on-robot",
        "later",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("later") && err.contains("on-robot"),
        "{err}"
    );
    let junk = dir.join("junk.json");
    std::fs::write(&junk, r#"{"events": [{"step": 1, "kind": "teleport"}]}"#).unwrap();
    let out = simulate(&["--events", junk.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("JSON") && err.contains("teleport"), "{err}");
}

#[test]
fn a_triggered_event_comes_when_the_robot_reaches_its_cell() {
    let dir = std::env::temp_dir().join(format!("stl-zero-sim-trigger-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let events = dir.join("triggered.json");
    // The corridor to A closes at step 30, or as the robot reaches (1, 3).
    std::fs::write(
        &events,
        r#"{"events": [{"step": 30, "trigger": {"row": 1, "col": 3}, "kind": "block",
            "cells": [{"row": 1, "col": 5}]}]}"#,
    )
    .unwrap();
    let events = events.to_str().unwrap();
    let out = simulate(&["--events", events]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("(due at step 30, the robot reached its trigger cell)")
            && text.contains("new plan, branch")
            && text.trim_end().ends_with("-> MET"),
        "{text}"
    );
    // By the clock alone it comes when the robot already stands in A.
    let out = simulate(&["--events", events, "--event-timing", "step"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("event 0 at step 30: block (row 1, col 5) -> plan still good"),
        "{text}"
    );
    let out = simulate(&["--events", events, "--event-timing", "soon"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(2)
            && err.contains("invalid value 'soon' for '--event-timing")
            && err.contains("[possible values: progress, step]"),
        "{err}"
    );
}
