//! `stl-zero team`: the shipped team meets its formulas and keeps apart (exit 0, the JSON
//! read back); a team whose starts are too close is an error naming both robots (exit 1).

use std::process::Command;

fn data(name: &str) -> String {
    format!("{}/../../examples/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_shipped_team_meets_and_keeps_apart() {
    let out = std::env::temp_dir().join("stl-zero-cli-team.json");
    let status = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["team", "--pipeline", "plain", "-q", "--map"])
        .arg(data("maze21.txt"))
        .arg("--robots")
        .arg(data("team-maze21.json"))
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["met"], true);
    assert_eq!(json["robots"].as_array().unwrap().len(), 4);
    assert!(json["closest_executed"]["distance"].as_f64().unwrap() >= 6.0);
}

#[test]
fn starts_too_close_are_an_error_naming_both_robots() {
    let team = std::env::temp_dir().join("stl-zero-cli-team-close.json");
    std::fs::write(
        &team,
        r#"{"separation": 6.0, "robots": [
            {"name": "a", "start": [18.0, 18.0], "formula": "F[0,300] in(A)"},
            {"name": "b", "start": [26.0, 18.0], "formula": "F[0,300] in(B)"}]}"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["team", "--pipeline", "plain", "--map"])
        .arg(data("maze21.txt"))
        .arg("--robots")
        .arg(&team)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("robots a and b start 8.00 m apart"), "{err}");
}

/// With `--events` the team runs on a changing map: the north side of a ring closes ahead of
/// r1, which replans the long way round past r2; both meet their formulas (exit 0), apart.
#[test]
fn a_team_on_a_changing_map_replans_and_meets() {
    let dir = std::env::temp_dir();
    let map = dir.join("stl-zero-cli-team-ring.txt");
    std::fs::write(
        &map,
        "#########\n#A.....B#\n#.......#\n#..###..#\n#.......#\n#.......#\n#########\n",
    )
    .unwrap();
    let team = dir.join("stl-zero-cli-team-ring.json");
    std::fs::write(
        &team,
        r#"{"separation": 6.0, "robots": [
            {"name": "r1", "start": [30.0, 18.0], "formula": "F[0,150] in(B)"},
            {"name": "r2", "start": [90.0, 66.0], "formula": "F[0,150] in(A)"}]}"#,
    )
    .unwrap();
    let events = dir.join("stl-zero-cli-team-ring-events.json");
    std::fs::write(
        &events,
        r#"{"events": [{"step": 4, "kind": "block", "cells": [{"row": 1, "col": 4}, {"row": 2, "col": 4}]}]}"#,
    )
    .unwrap();
    let out = dir.join("stl-zero-cli-team-ring-out.json");
    let output = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["team", "--pipeline", "plain", "--map"])
        .arg(&map)
        .arg("--robots")
        .arg(&team)
        .arg("--events")
        .arg(&events)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{text}");
    assert!(text.contains("1 replan(s)"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["met"], true);
    assert!(json["closest_executed"]["distance"].as_f64().unwrap() >= 6.0);
}

/// A team file with a team formula and an exclusive hall: the visit goes to the robot nearest
/// to it (printed), every robot keeps out of B, and the team meets (exit 0).
#[test]
fn a_team_formula_and_an_exclusive_hall_are_planned() {
    let dir = std::env::temp_dir();
    let map = dir.join("stl-zero-cli-team-cross.txt");
    std::fs::write(
        &map,
        "########A########\n########.########\n######HHHHH######\n######HHHHH######\nC.....HHHHH.....D\n######HHHHH######\n######HHHHH######\n########.########\n########B########\n",
    )
    .unwrap();
    let team = dir.join("stl-zero-cli-team-cross.json");
    std::fs::write(
        &team,
        r#"{"separation": 6.0, "team": "F[0,80] in(A) & G[0,200] !in(B)", "exclusive": ["H"],
            "robots": [
            {"name": "west", "start": [18.0, 54.0], "formula": "F[0,200] in(D)"},
            {"name": "north", "start": [102.0, 18.0], "formula": "F[0,200] in(C)"}]}"#,
    )
    .unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["team", "--pipeline", "plain", "--map"])
        .arg(&map)
        .arg("--robots")
        .arg(&team)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{text}");
    assert!(text.contains("team part F[0,80] in(A) -> north"), "{text}");
    assert!(text.contains("-> west, north"), "{text}");
}

/// `team-bench` refuses a team of no robots and a map too small, naming the flag (exit 2).
#[test]
fn team_bench_refuses_empty_teams_and_tiny_maps() {
    for (flag, value) in [("--robots", "0"), ("--size", "4"), ("--teams", "0")] {
        let out = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
            .args(["team-bench", flag, value])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(&format!("{flag}: `{value}`")), "{err}");
    }
}
