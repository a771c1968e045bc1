//! `stl-zero dataset`, run as a user would.

use std::path::Path;
use std::process::{Command, Output};

/// `stl-zero dataset ARGS --out OUT`.
fn dataset(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stl-zero"))
        .arg("dataset")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn writes_a_readable_dataset_and_rejects_bad_dynamics() {
    let dir = std::env::temp_dir().join(format!("stl-zero-ds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("d.stlz");
    let run = dataset(
        &[
            "--maps",
            "3",
            "--trajectories",
            "2",
            "--sizes",
            "5,7",
            "--seed",
            "9",
        ],
        &out,
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(text.starts_with("3 maps, 6 trajectories"), "{text}");
    let data = stl_dynamics::read_dataset(std::fs::File::open(&out).unwrap()).unwrap();
    assert_eq!(data.maps.len(), 3);
    assert!(data.maps.iter().all(|m| m.rows() == 5 || m.rows() == 7));

    let bad = dataset(&["--maps", "1", "--dynamics", "car"], &dir.join("x.stlz"));
    // A usage error: exit 2, the values it could be named.
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("invalid value 'car' for '--dynamics")
            && err.contains("[possible values: di, uni]"),
        "{err}"
    );
}

#[test]
fn building_floors_follow_the_other_maps_and_a_side_under_nine_is_refused() {
    let dir = std::env::temp_dir().join(format!("stl-zero-dsb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("b.stlz");
    let args = [
        "--maps",
        "2",
        "--trajectories",
        "2",
        "--sizes",
        "5",
        "--buildings",
    ];
    let run = dataset(
        &[&args[..], &["2", "--building-sizes", "20,60"]].concat(),
        &out,
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(String::from_utf8_lossy(&run.stdout).starts_with("4 maps, 8 trajectories"));
    let data = stl_dynamics::read_dataset(std::fs::File::open(&out).unwrap()).unwrap();
    assert!(data.maps[..2].iter().all(|m| m.rows() == 5));
    for m in &data.maps[2..] {
        assert!([20, 60].contains(&m.rows()) && [20, 60].contains(&m.cols()));
    }

    let bad = dataset(
        &[&args[..], &["1", "--building-sizes", "30,8"]].concat(),
        &dir.join("y.stlz"),
    );
    assert_eq!(bad.status.code(), Some(1));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("building_sizes must be non-empty and at least 9"),
        "{err}"
    );
}
