//! `suite`, `bench`, `train` and `eval` on tiny inputs (seconds), and the command line's error
//! paths for bad files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn stl_zero(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .args(args)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stl-zero-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails_with(out: &Output, words: &[&str]) {
    assert!(!out.status.success(), "expected a failure");
    let err = String::from_utf8_lossy(&out.stderr);
    for w in words {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn suite_then_bench_gives_table_rows() {
    let dir = scratch("suite");
    let out = stl_zero(&["suite", "--out", s(&dir), "--tasks", "9", "--seed", "3"]);
    let text = ok(&out);
    assert_eq!(text.lines().count(), 3, "{text}");
    assert!(dir.join("manifest.json").exists());
    let json = dir.join("rows.json");
    let out = stl_zero(&[
        "bench",
        "--suite",
        s(&dir),
        "--pipeline",
        "plain",
        "--selector",
        "heuristic",
        "--dynamics",
        "di",
        "--tasks",
        "9",
        "--json",
        s(&json),
    ]);
    let table = ok(&out);
    // One row per scale, each over the 9 tasks.
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with("| plain |"))
        .collect();
    assert_eq!(rows.len(), 3, "{table}");
    assert!(rows.iter().all(|r| r.contains("| 9 |")), "{table}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 3);
    assert_eq!(v["results"][0].as_array().unwrap().len(), 9);
    // The planning time's tail beside its mean: the 99th percentile of 9 tasks is the
    // slowest, the largest of the rows' tasks' own times.
    assert!(
        table.contains("| planning ms | planning ms p99 / max |"),
        "{table}"
    );
    for (row, results) in v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .zip(v["results"].as_array().unwrap())
    {
        let tail = row["planning_ms_tail"].as_array().unwrap();
        let (p99, max) = (tail[0].as_f64().unwrap(), tail[1].as_f64().unwrap());
        let slowest = results
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["planning_us"].as_f64().unwrap() / 1000.0)
            .fold(0.0, f64::max);
        // serde_json reads a float back to within an ulp (without its `float_roundtrip`).
        assert!((p99 - slowest).abs() < 1e-9 && (max - slowest).abs() < 1e-9);
        assert!(max >= row["mean_planning_ms"].as_f64().unwrap());
    }
    // A folder without suite files, and a bad selector.
    fails_with(
        &stl_zero(&["bench", "--suite", s(&scratch("empty"))]),
        &["no suite files"],
    );
    fails_with(
        &stl_zero(&["bench", "--suite", s(&dir), "--selector", "best"]),
        &[
            "invalid value 'best' for '--selector",
            "heuristic, random, all",
        ],
    );
    let settings = scratch("settings").join("slow.json");
    std::fs::create_dir_all(settings.parent().unwrap()).unwrap();
    std::fs::write(&settings, r#"{"planner": {"speed_bound": 0}}"#).unwrap();
    fails_with(
        &stl_zero(&["bench", "--suite", s(&dir), "--config", s(&settings)]),
        &["slow.json", "planner.speed_bound: `0`", "positive speed"],
    );
}

#[test]
fn the_tight_split_is_its_own_suite() {
    let dir = scratch("tight");
    let text = ok(&stl_zero(&[
        "suite",
        "--out",
        s(&dir),
        "--tasks",
        "9",
        "--seed",
        "3",
        "--split",
        "tight",
    ]));
    assert_eq!(text.lines().count(), 3, "{text}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["split"], "tight");
    assert!(
        manifest["command"]
            .as_str()
            .unwrap()
            .ends_with("--split tight")
    );
    let suite: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("suite-v1-M7.json")).unwrap())
            .unwrap();
    assert_eq!(suite["split"], "tight");
    assert!(
        suite["tasks"][0]["id"]
            .as_str()
            .unwrap()
            .starts_with("TM7-")
    );
    let table = ok(&stl_zero(&[
        "bench",
        "--suite",
        s(&dir),
        "--pipeline",
        "plain",
        "--selector",
        "heuristic",
        "--dynamics",
        "di",
    ]));
    assert_eq!(
        table.lines().filter(|l| l.starts_with("| plain |")).count(),
        3
    );
    fails_with(
        &stl_zero(&["suite", "--out", s(&dir), "--split", "loose"]),
        &[
            "invalid value 'loose' for '--split",
            "standard, tight, dynamic, rooms, large, patterns, patterns-large",
        ],
    );
}

#[cfg(feature = "learned")]
#[test]
fn train_and_eval_run_on_a_tiny_dataset() {
    let dir = scratch("train");
    let data = dir.join("d.stlz");
    ok(&stl_zero(&[
        "dataset",
        "--maps",
        "5",
        "--trajectories",
        "2",
        "--sizes",
        "5,7",
        "--seed",
        "1",
        "--out",
        s(&data),
    ]));
    let tp = dir.join("tp");
    let text = ok(&stl_zero(&[
        "train",
        "time-predictor",
        "--data",
        s(&data),
        "--out",
        s(&tp),
        "--steps",
        "3",
    ]));
    assert!(text.contains("3 steps"), "{text}");
    assert!(text.contains("quantile 0.1: coverage"), "{text}");
    assert!(dir.join("tp.bpk").exists() && dir.join("tp.json").exists());
    let text = ok(&stl_zero(&[
        "eval",
        "time-predictor",
        "--model",
        s(&tp),
        "--data",
        s(&data),
    ]));
    assert!(
        text.contains("MAE") && text.contains("coverage q=0.5"),
        "{text}"
    );
    // Calibration on every map of a dataset writes the shifts into the card.
    let text = ok(&stl_zero(&[
        "train",
        "calibrate",
        "--model",
        s(&tp),
        "--data",
        s(&data),
        "--holdout",
        "1",
    ]));
    assert!(text.contains("quantile 0.1: shift"), "{text}");
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("tp.json")).unwrap()).unwrap();
    assert_eq!(card["config"]["calibration"].as_array().unwrap().len(), 2);
    assert!(
        card["command"]
            .as_str()
            .unwrap()
            .contains("&& stl-zero train calibrate")
    );
    // The paper's single output, and levels that do not increase.
    let single = dir.join("single");
    let text = ok(&stl_zero(&[
        "train",
        "time-predictor",
        "--data",
        s(&data),
        "--out",
        s(&single),
        "--steps",
        "2",
        "--quantiles",
        "none",
        "--no-guidance",
        "--max-gap",
        "40",
        "--size-buckets",
    ]));
    assert!(!text.contains("quantile"), "{text}");
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("single.json")).unwrap()).unwrap();
    assert_eq!(card["config"]["quantiles"], serde_json::json!([]));
    assert_eq!(card["config"]["guidance"], false);
    // The card keeps the gap and the batching it was trained with, and its command says them;
    // the default run's command names neither.
    assert_eq!(card["training"]["max_gap"], 40);
    assert_eq!(card["training"]["size_buckets"], true);
    let says =
        |card: &serde_json::Value, what: &str| card["command"].as_str().unwrap().contains(what);
    assert!(says(
        &card,
        "--no-guidance --steps 2 --patience 6 --max-gap 40 --size-buckets --seed 0"
    ));
    let default: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("tp.json")).unwrap()).unwrap();
    assert!(!says(&default, "--max-gap") && !says(&default, "--size-buckets"));
    fails_with(
        &stl_zero(&[
            "train",
            "time-predictor",
            "--data",
            s(&data),
            "--out",
            s(&tp),
            "--quantiles",
            "0.5,0.1",
        ]),
        &["--quantiles", "`0.5,0.1`", "increasing levels"],
    );
    let g = dir.join("g");
    ok(&stl_zero(&[
        "train",
        "generator",
        "--data",
        s(&data),
        "--out",
        s(&g),
        "--steps",
        "2",
        "--batch",
        "2",
        "--d-model",
        "16",
        "--layers",
        "1",
        "--pace",
        "0.5,2",
        "--smoothness",
        "0.25",
        "--size-buckets",
    ]));
    // The card keeps the re-timing range, the smoothness weight and the batching it was
    // trained with, and its command says them.
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("g.json")).unwrap()).unwrap();
    assert_eq!(
        card["training"]["hindsight"]["pace"],
        serde_json::json!([0.5, 2.0])
    );
    assert_eq!(card["training"]["smoothness"], serde_json::json!(0.25));
    assert_eq!(card["training"]["size_buckets"], serde_json::json!(true));
    assert!(
        card["command"]
            .as_str()
            .unwrap()
            .contains("--pace 0.5,2 --smoothness 0.25 --size-buckets")
    );
    for (flag, value, says) in [
        ("--pace", "2,0.5", "positive, ordered"),
        ("--pace", "fast", "positive, ordered"),
        ("--smoothness", "NaN", "finite weight"),
    ] {
        fails_with(
            &stl_zero(&[
                "train",
                "generator",
                "--data",
                s(&data),
                "--out",
                s(&g),
                "--steps",
                "1",
                flag,
                value,
            ]),
            &[says],
        );
    }
    let text = ok(&stl_zero(&[
        "eval",
        "generator",
        "--model",
        s(&g),
        "--data",
        s(&data),
        "--tasks",
        "4",
    ]));
    // The demonstrations' own row first: a perfect generator's scores (ADE 0, all met, on time).
    let truth = text
        .lines()
        .find(|l| l.starts_with("| all | TRUTH |"))
        .expect("a TRUTH row");
    assert!(
        truth.contains("| 0.000 | 0.000 | 100.0 | 100.0 | 100.0 |") && truth.ends_with("| 0 / 0 |"),
        "{truth}"
    );
    assert!(text.contains("| all | NOMINAL |"), "{text}");
    // A file that is not a dataset.
    let junk = dir.join("junk.stlz");
    std::fs::write(&junk, "hello").unwrap();
    fails_with(
        &stl_zero(&[
            "train",
            "time-predictor",
            "--data",
            s(&junk),
            "--out",
            s(&tp),
        ]),
        &["not a stl-zero dataset file"],
    );
}

#[test]
fn bad_map_files_and_signals_are_reported() {
    let dir = scratch("files");
    // A missing map file.
    let out = stl_zero(&[
        "plan",
        "--map",
        s(&dir.join("nothing.txt")),
        "--start",
        "6,6",
        "--formula",
        "F[0,9] in(A)",
    ]);
    fails_with(&out, &["nothing.txt", "No such file"]);
    assert_eq!(out.status.code(), Some(1));
    // JSON that is no map.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"rows": "three"}"#).unwrap();
    let out = stl_zero(&[
        "plan",
        "--map",
        s(&bad),
        "--start",
        "6,6",
        "--formula",
        "F[0,9] in(A)",
    ]);
    fails_with(&out, &["bad.json", "JSON"]);
    // A CSV with a header and no rows, and one with an empty column name.
    let csv = dir.join("s.csv");
    std::fs::write(&csv, "x,y\n").unwrap();
    let out = stl_zero(&["robustness", "--formula", "x > 0", "--signal", s(&csv)]);
    fails_with(&out, &["CSV line 1", "no samples"]);
    std::fs::write(&csv, "x,,y\n1,2,3\n").unwrap();
    let out = stl_zero(&["robustness", "--formula", "x > 0", "--signal", s(&csv)]);
    fails_with(&out, &["CSV line 1", "empty column name"]);
}

#[test]
fn scale_writes_a_table_and_a_plot_per_series_with_peak_memory() {
    let dir = scratch("scale");
    let out = ok(&stl_zero(&[
        "scale",
        "--out",
        s(&dir),
        "--quick",
        "--repeats",
        "1",
    ]));
    for name in [
        "map-size",
        "disjunctions",
        "robustness-length",
        "robustness-window",
    ] {
        let svg = std::fs::read_to_string(dir.join(format!("scale-{name}.svg"))).unwrap();
        assert!(svg.contains("<polyline"), "{name}");
        assert!(out.contains(&format!("scale-{name}.svg")), "{out}");
    }
    // The counting allocator measured something: a 10^6-sample window needs two 7.6 MiB buffers.
    assert!(
        out.contains("| 10 | G |") && out.contains("15.3 MiB"),
        "{out}"
    );
    assert!(out.contains("ranked lazily"), "{out}");
    let points: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scale.json")).unwrap()).unwrap();
    assert_eq!(points.as_array().unwrap().len(), 4);
}
