//! The `stl-zero robustness` subcommand, run as a user would.

use std::path::PathBuf;
use std::process::Command;

fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stl-zero-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const CSV: &str = "t,x,y\n0,1,0\n1,3,0\n2,2,0\n3,5,0\n4,4,0\n5,0,0\n";

#[test]
fn prints_robustness_and_trace() {
    let p = write_temp("ok.csv", CSV);
    let (ok, out, _) = run(&[
        "robustness",
        "--formula",
        "F[1,2] x > 2",
        "--signal",
        p.to_str().unwrap(),
    ]);
    assert!(ok);
    assert_eq!(out.trim(), "1");
    let (ok, out, _) = run(&[
        "robustness",
        "--formula",
        "F[1,2] x > 2",
        "--signal",
        p.to_str().unwrap(),
        "--trace",
    ]);
    assert!(ok);
    assert_eq!(out.trim(), "[1.0,3.0,3.0,2.0]");
    let (ok, out, _) = run(&[
        "robustness",
        "--formula",
        "x > 1.5 U[0,1] x > 0.5",
        "--signal",
        p.to_str().unwrap(),
        "--until",
        "rtamt",
    ]);
    assert!(ok);
    assert_eq!(out.trim(), "0.5");
}

#[test]
fn regions_from_json() {
    let p = write_temp("reg.csv", CSV);
    let r = write_temp(
        "regions.json",
        r#"{"shapes": {"A": {"box": {"min": [2.0, -1.0], "max": [4.0, 1.0]}}}}"#,
    );
    let (ok, out, err) = run(&[
        "robustness",
        "--formula",
        "F[0,5] in(A)",
        "--signal",
        p.to_str().unwrap(),
        "--regions",
        r.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.trim(), "1");
}

#[test]
fn bad_inputs_fail_with_a_message() {
    let p = write_temp("bad.csv", CSV);
    let s = p.to_str().unwrap();
    let (ok, _, err) = run(&["robustness", "--formula", "F[0,2 x > 0", "--signal", s]);
    assert!(!ok);
    assert!(err.contains("parse error at bytes"), "{err}");
    let (ok, _, err) = run(&["robustness", "--formula", "speed > 0", "--signal", s]);
    assert!(!ok);
    assert!(err.contains("no component `speed`"), "{err}");
    let (ok, _, err) = run(&["robustness", "--formula", "G[0,9] x > 0", "--signal", s]);
    assert!(!ok);
    assert!(err.contains("at least 10 samples"), "{err}");
    let q = write_temp("gap.csv", "t,x\n0,1\n2,3\n");
    let (ok, _, err) = run(&[
        "robustness",
        "--formula",
        "x > 0",
        "--signal",
        q.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("CSV line 3"), "{err}");
    let q = write_temp("nan.csv", "x\n1\nabc\n");
    let (ok, _, err) = run(&[
        "robustness",
        "--formula",
        "x > 0",
        "--signal",
        q.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("not a number"), "{err}");
    let q = write_temp("ragged.csv", "x,y\n1,2\n3\n");
    let (ok, _, _) = run(&[
        "robustness",
        "--formula",
        "x > 0",
        "--signal",
        q.to_str().unwrap(),
    ]);
    assert!(!ok);
    let (ok, _, err) = run(&["robustness", "--formula", "F[0,1] in(Z)", "--signal", s]);
    assert!(!ok);
    assert!(err.contains("unknown region `Z`"), "{err}");
}

/// rtamt's way: time stamps in seconds, bounds in seconds, past operators and `abs`.
const SECONDS: &str = "t,x\n0.0,1\n0.5,3\n1.0,2\n1.5,5\n2.0,4\n2.5,0\n";

#[test]
fn seconds_with_a_period_read_as_rtamt_writes_them() {
    let p = write_temp("seconds.csv", SECONDS);
    let path = p.to_str().unwrap();
    // always[0:1] at 0.5 s is G[0,2]: min(1, 3, 2) - 0.5 = 0.5.
    let (ok, out, err) = run(&[
        "robustness",
        "--formula",
        "always[0:1] (x > 0.5)",
        "--signal",
        path,
        "--dt",
        "0.5",
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.trim(), "0.5");
    // once[0.5:1] at 0.5 s: at t = 0 nothing lies behind; the trace from there on.
    let (ok, out, err) = run(&[
        "robustness",
        "--formula",
        "once[0.5:1] (abs(x - 2) <= 1)",
        "--signal",
        path,
        "--dt",
        "0.5",
        "--trace",
    ]);
    assert!(!ok, "{err}");
    // |x - 2| = [1, 1, 0, 3, 2, 2]: 1 - |x - 2| = [0, 0, 1, -2, -1, -1].
    assert_eq!(out.trim(), "[\"-inf\",0.0,0.0,1.0,1.0,-1.0]");
}

#[test]
fn an_irregular_clock_or_an_off_grid_bound_is_refused_with_the_reason() {
    let p = write_temp("irregular.csv", "t,x\n0.0,1\n0.5,3\n1.2,2\n");
    let (ok, _, err) = run(&[
        "robustness",
        "--formula",
        "F[0:0.5] x > 0",
        "--signal",
        p.to_str().unwrap(),
        "--dt",
        "0.5",
    ]);
    assert!(!ok);
    assert!(
        err.contains("line 4") && err.contains("reads 1.2, expected 1"),
        "{err}"
    );
    let p = write_temp("seconds2.csv", SECONDS);
    let out = Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(["robustness", "--formula", "F[0:0.7] x > 0", "--signal"])
        .arg(&p)
        .args(["--dt", "0.5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("multiple of the sampling period 0.5"), "{err}");
}
