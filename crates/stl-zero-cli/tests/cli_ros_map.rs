//! Real maps in, timed trajectories out, exit codes: `stl-zero` on the shipped ROS map, run as a
//! robotics user would, its outputs read back and checked from outside the planner.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

const START: &str = "-1.5,-0.5";
const FORMULA: &str = "F[0,200] in(pick) & F[200,500] in(C1) & G[0,500] (!in(hall) & x > -4.5)";

fn data(name: &str) -> String {
    format!("{}/../../examples/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlz-cli-ros-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stl_zero(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(args)
        .output()
        .unwrap()
}

fn code(out: &Output) -> i32 {
    out.status.code().expect("exited, not killed")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `stl-zero COMMAND` on the shipped warehouse with its regions file, then `args`.
fn on_warehouse(command: &str, args: &[&str]) -> Output {
    let (map, regions) = (data("warehouse.yaml"), data("warehouse-regions.json"));
    let mut all = vec![command, "--map", &map, "--regions", &regions];
    all.extend_from_slice(args);
    stl_zero(&all)
}

/// `plan` on the warehouse (plain pipeline) with the shipped task and `extra` arguments.
fn plan_warehouse(extra: &[&str]) -> Output {
    let mut args = vec![
        "--start",
        START,
        "--formula",
        FORMULA,
        "--pipeline",
        "plain",
    ];
    args.extend_from_slice(extra);
    on_warehouse("plan", &args)
}

/// The rows of a trajectory CSV, after checking its header.
fn csv_rows(path: &Path) -> Vec<[f64; 6]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y,vx,vy,heading"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3], v[4], v[5]]
        })
        .collect()
}

/// The map's rectangle of racks and walls, read from the PGM by hand: whether a point in map
/// metres lies on a dark pixel (a wall or a rack) or off the building.
fn on_obstacle(p: [f64; 2]) -> bool {
    let bytes = std::fs::read(data("warehouse.pgm")).unwrap();
    // The header is four lines: magic, comment, size, maximum.
    let mut newlines = 0;
    let start = bytes
        .iter()
        .position(|&b| {
            newlines += usize::from(b == b'\n');
            newlines == 4
        })
        .unwrap()
        + 1;
    let (w, h) = (400usize, 240usize);
    // Origin (-5, -3), 0.1 m pixels, image row 0 at the top.
    let x = ((p[0] + 5.0) / 0.1).floor();
    let y = ((p[1] + 3.0) / 0.1).floor();
    if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
        return true;
    }
    let row = h - 1 - y as usize;
    bytes[start + row * w + x as usize] < 128
}

#[test]
fn a_ros_map_plans_in_map_metres_and_writes_timed_trajectories() {
    let dir = folder("plan");
    let (csv, json) = (dir.join("executed.csv"), dir.join("nominal.json"));
    let out = plan_warehouse(&[
        "--dynamics",
        "uni",
        "--executed-out",
        csv.to_str().unwrap(),
        "--nominal-out",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let rows = csv_rows(&csv);
    // The clock steps by the unicycle's 0.5 s from 0; the first row is the start in map metres.
    for (k, r) in rows.iter().enumerate() {
        assert!((r[0] - 0.5 * k as f64).abs() < 1e-9, "row {k}: t {}", r[0]);
    }
    assert!((rows[0][1] + 1.5).abs() < 1e-9 && (rows[0][2] + 0.5).abs() < 1e-9);
    // Velocities re-integrate the positions, and the heading is their direction.
    for w in rows.windows(2) {
        assert!((w[0][1] + 0.5 * w[0][3] - w[1][1]).abs() < 1e-9);
        assert!((w[0][2] + 0.5 * w[0][4] - w[1][2]).abs() < 1e-9);
        if w[0][3] != 0.0 || w[0][4] != 0.0 {
            assert!((w[0][5] - w[0][4].atan2(w[0][3])).abs() < 1e-9);
        }
    }
    // Read from outside: the run never stands on a dark pixel, keeps x > -4.5 m, enters pick's
    // cells (x 15..16, y 3..6) by step 200 (100 s) and C1's (x 29..33, y 16..18) in steps
    // 200..=500.
    for r in &rows {
        assert!(
            !on_obstacle([r[1], r[2]]),
            "on an obstacle at t = {}: ({}, {})",
            r[0],
            r[1],
            r[2]
        );
        assert!(r[1] > -4.5);
    }
    let inside = |r: &[f64; 6], lo: [f64; 2], hi: [f64; 2]| {
        (lo[0]..=hi[0]).contains(&r[1]) && (lo[1]..=hi[1]).contains(&r[2])
    };
    assert!(
        rows.iter()
            .take(201)
            .any(|r| inside(r, [15.0, 3.0], [16.0, 6.0]))
    );
    assert!(
        rows.iter()
            .skip(200)
            .take(301)
            .any(|r| inside(r, [29.0, 16.0], [33.0, 18.0]))
    );
    // The JSON nominal names its kind, formula and clock.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["kind"], "nominal");
    assert_eq!(v["dt"], 0.5);
    assert_eq!(v["formula"], stl_core::parse(FORMULA).unwrap().to_string());
    assert!((v["samples"][0]["x"].as_f64().unwrap() + 1.5).abs() < 1e-9);
}

#[test]
fn a_saved_plan_replays_to_the_same_run_and_a_broken_one_exits_4() {
    let dir = folder("replay");
    let (nominal, executed, replayed) = (
        dir.join("nominal.json"),
        dir.join("executed.csv"),
        dir.join("replayed.csv"),
    );
    let out = plan_warehouse(&[
        "--nominal-out",
        nominal.to_str().unwrap(),
        "--executed-out",
        executed.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let replay = |plan: &Path, extra: &[&str]| {
        let mut args = vec!["--plan", plan.to_str().unwrap()];
        args.extend_from_slice(extra);
        on_warehouse("replay", &args)
    };
    let out = replay(&nominal, &["--executed-out", replayed.to_str().unwrap()]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("-> MET"));
    let (a, b) = (csv_rows(&executed), csv_rows(&replayed));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x[1] - y[1]).abs() < 1e-6 && (x[2] - y[2]).abs() < 1e-6);
    }
    // The same plan with its robot held at the start from step 10 on misses pick: NOT MET,
    // exit 4.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&nominal).unwrap()).unwrap();
    let first = v["samples"][0].clone();
    for (k, s) in v["samples"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
        .skip(10)
    {
        s["x"] = first["x"].clone();
        s["y"] = first["y"].clone();
        s["t"] = serde_json::json!(0.5 * k as f64);
    }
    let held = dir.join("held.json");
    std::fs::write(&held, v.to_string()).unwrap();
    let out = replay(&held, &[]);
    assert_eq!(code(&out), 4, "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("NOT MET"));
    // A plan whose clock does not step by its dt is refused, naming the sample.
    v["samples"][3]["t"] = serde_json::json!(7.0);
    std::fs::write(&held, v.to_string()).unwrap();
    let out = replay(&held, &[]);
    assert_eq!(code(&out), 2);
    assert!(
        stderr(&out).contains("sample 3 has t = 7"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn exit_0_when_met_and_quiet_prints_nothing() {
    let out = plan_warehouse(&["--quiet"]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert!(out.stdout.is_empty());
}

#[test]
fn exit_1_for_files_that_do_not_load_naming_the_file() {
    let dir = folder("bad-files");
    let out = stl_zero(&[
        "plan",
        "--map",
        "no/such/map.txt",
        "--start",
        "1,1",
        "--formula",
        "F[0,5] in(A)",
    ]);
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("no/such/map.txt"), "{}", stderr(&out));
    // A regions file with a region on racks only.
    let regions = dir.join("regions.json");
    std::fs::write(
        &regions,
        r#"{"regions": [{"name": "rack", "rect": {"min": [1.1, 2.5], "max": [1.9, 7.5]}}]}"#,
    )
    .unwrap();
    let map = data("warehouse.yaml");
    let out = stl_zero(&[
        "plan",
        "--map",
        &map,
        "--regions",
        regions.to_str().unwrap(),
        "--start",
        START,
        "--formula",
        "F[0,40] in(rack)",
    ]);
    assert_eq!(code(&out), 1);
    let err = stderr(&out);
    assert!(
        err.contains("regions.json") && err.contains("`rack` lies on obstacle cells only"),
        "{err}"
    );
    // A map.yaml whose image is missing names the image.
    let yaml = dir.join("map.yaml");
    std::fs::write(
        &yaml,
        "image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    let out = stl_zero(&[
        "plan",
        "--map",
        yaml.to_str().unwrap(),
        "--start",
        "1,1",
        "--formula",
        "x > 0",
    ]);
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("gone.pgm"), "{}", stderr(&out));
}

#[test]
fn exit_2_for_usage_errors_with_a_caret_under_a_bad_formula() {
    let map = data("maze9.txt");
    let out = stl_zero(&[
        "plan",
        "--map",
        &map,
        "--start",
        "66,54",
        "--formula",
        "F[0,80] in(A) & & in(B)",
    ]);
    assert_eq!(code(&out), 2);
    let err = stderr(&out);
    assert!(
        err.contains("F[0,80] in(A) & & in(B)\n                ^"),
        "{err}"
    );
    let out = stl_zero(&[
        "plan",
        "--map",
        &map,
        "--start",
        "66,54",
        "--formula",
        "F[0,9] in(A)",
        "--dynamics",
        "boat",
    ]);
    assert_eq!(code(&out), 2);
    // A value that is none of an option's choices: clap's error, naming them.
    let out = stl_zero(&[
        "plan",
        "--map",
        &map,
        "--start",
        "66,54",
        "--formula",
        "F[0,9] in(A)",
        "--unknown",
        "maybe",
    ]);
    assert_eq!(code(&out), 2);
    assert!(
        stderr(&out).contains("possible values: obstacle, free"),
        "{}",
        stderr(&out)
    );
    // A start off the map says where the map lies, in map metres.
    let out = plan_warehouse_at("60,0");
    assert_eq!(code(&out), 2);
    assert!(
        stderr(&out).contains("spans x -5 .. 35, y -3 .. 21"),
        "{}",
        stderr(&out)
    );
    // clap's own usage errors.
    let out = stl_zero(&["plan", "--no-such-flag"]);
    assert_eq!(code(&out), 2);
}

fn plan_warehouse_at(start: &str) -> Output {
    on_warehouse("plan", &["--start", start, "--formula", FORMULA])
}

#[test]
fn exit_3_when_no_plan_exists() {
    // C1 lies some 40 m away: no plan gets there in 5 steps.
    let out = on_warehouse(
        "plan",
        &[
            "--start",
            START,
            "--formula",
            "F[0,5] in(C1)",
            "--pipeline",
            "plain",
        ],
    );
    assert_eq!(code(&out), 3, "{}", stderr(&out));
    assert!(
        stderr(&out).contains("no branch gave a valid plan"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn exit_4_when_the_executed_run_fails_a_plan_that_met_the_formula() {
    // The nominal keeps below 2.05 m per step; the double integrator's tracking overshoots it.
    let map = data("maze9.txt");
    let formula = "G[0,60] speed < 2.05 & F[0,60] in(B)";
    let args = [
        "plan",
        "--map",
        &map,
        "--start",
        "66,54",
        "--formula",
        formula,
        "--pipeline",
        "plain",
    ];
    let out = stl_zero(&args);
    assert_eq!(code(&out), 4, "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAILURE"));
    let out = stl_zero(&[&args[..], &["--json"]].concat());
    assert_eq!(code(&out), 4);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["success"], false);
    // From outside: the nominal meets the formula, the executed run does not.
    let maze = stl_maze::Maze::from_text(&std::fs::read_to_string(&map).unwrap(), 12.0).unwrap();
    let f = stl_core::parse(formula).unwrap();
    let maps = stl_verify::Maps::fixed(&maze);
    let points = |k: &str| -> Vec<[f64; 2]> { serde_json::from_value(v[k].clone()).unwrap() };
    assert!(
        stl_verify::judge(&f, &maps, &points("nominal"))
            .unwrap()
            .met()
    );
    assert!(
        !stl_verify::judge(&f, &maps, &points("executed"))
            .unwrap()
            .satisfied
    );
}

#[test]
fn exit_4_when_the_verdict_is_not_met() {
    // A signal on which the formula fails.
    let dir = folder("robustness");
    let csv = dir.join("s.csv");
    std::fs::write(&csv, "t,x\n0,0\n1,1\n").unwrap();
    let out = stl_zero(&[
        "robustness",
        "--formula",
        "F[0,1] x > 2",
        "--signal",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 4);
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "-1");
    let out = stl_zero(&[
        "robustness",
        "--formula",
        "F[0,1] x > 0.5",
        "--signal",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0);
}

#[test]
fn standard_input_serves_as_a_file() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args([
            "plan",
            "--map",
            "-",
            "--start",
            "18,18",
            "--formula",
            "F[0,30] in(A)",
            "--pipeline",
            "plain",
            "--quiet",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"#####\n#...#\n#.#A#\n#####\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(code(&out), 0, "{}", stderr(&out));
}

#[test]
fn completions_are_printed_for_each_shell() {
    for shell in ["bash", "zsh", "fish"] {
        let out = stl_zero(&["completions", shell]);
        assert_eq!(code(&out), 0);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("stl-zero") && text.contains("replay"),
            "{shell}"
        );
    }
}

#[test]
fn a_simulation_on_a_ros_map_times_its_events_and_replans_on_the_trajectory_clock() {
    let dir = folder("simulate");
    // At step 10 a pallet closes pick's aisle (planning cell row 4, column 20) below pick; the
    // way round crosses the hall, which the formula keeps out of: no plan, NOT MET, exit 4.
    let events = dir.join("events.json");
    std::fs::write(
        &events,
        r#"{"events": [{"step": 10, "kind": "block", "cells": [{"row": 4, "col": 20}]}]}"#,
    )
    .unwrap();
    let executed = dir.join("run.json");
    let out = on_warehouse(
        "simulate",
        &[
            "--start",
            START,
            "--formula",
            FORMULA,
            "--events",
            events.to_str().unwrap(),
            "--executed-out",
            executed.to_str().unwrap(),
        ],
    );
    assert_eq!(code(&out), 4, "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    // The formula still asked is printed in map metres (x > -4.5, not the planner's x > 6).
    assert!(
        text.contains("remaining F[0,190] in(pick) & F[190,490] in(C1) & G[0,490] (!in(hall) & x > -4.5) -> STOP"),
        "{text}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&executed).unwrap()).unwrap();
    assert_eq!(v["kind"], "executed");
    assert_eq!(v["events"][0]["step"], 10);
    assert_eq!(v["events"][0]["t"], 5.0);
    assert_eq!(v["replans"][0]["t"], 5.0);
    assert!(
        v["replans"][0]["result"]
            .as_str()
            .unwrap()
            .starts_with("STOP")
    );
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples[10]["t"], 5.0);
    // The robot stopped where the replan failed and stays clear of the closed cell (map x
    // 15..16, y 1..2).
    for s in samples {
        let (x, y) = (s["x"].as_f64().unwrap(), s["y"].as_f64().unwrap());
        assert!(!((15.0..16.0).contains(&x) && (1.0..2.0).contains(&y)));
    }
}

#[test]
fn map_writes_the_planning_grid_that_loads_back() {
    let dir = folder("map");
    let (text, json) = (dir.join("grid.txt"), dir.join("grid.json"));
    let out = on_warehouse(
        "map",
        &[
            "--text",
            text.to_str().unwrap(),
            "--json-out",
            json.to_str().unwrap(),
        ],
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("24 rows x 40 columns of 1 m (12 m to the planner)"),
        "{said}"
    );
    assert!(
        said.contains("region:   pick (bay): 3 cells, centres (15.5, 3.5) .. (15.5, 5.5)"),
        "{said}"
    );
    // Row 0 first: the bottom wall, then the dock area's row 1 (a wall within the radius).
    let grid = std::fs::read_to_string(&text).unwrap();
    let lines: Vec<&str> = grid.lines().collect();
    assert_eq!(lines.len(), 24);
    assert!(lines[0].chars().all(|c| c == '#') && lines[1].chars().all(|c| c == '#'));
    assert_eq!(&lines[2][..6], "##....");
    // The JSON form keeps the regions and loads back as a map of 12 m cells.
    let out = stl_zero(&[
        "map",
        "--map",
        json.to_str().unwrap(),
        "--text",
        dir.join("again.txt").to_str().unwrap(),
    ]);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(dir.join("again.txt")).unwrap(),
        grid
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("region:   C1 (charger): 8 cells"));
}
