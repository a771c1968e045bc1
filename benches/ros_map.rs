//! A building-sized ROS map: a 450 m x 170 m warehouse drawn at 0.05 m per pixel (9000 x 3400
//! pixels: rows of 1 m racks with 3 m aisles, cross aisles every 50 m, a dock area), loaded from
//! its `map.yaml` and PGM (and the same image as a PNG) and coarsened to 1 m cells for a robot of
//! 0.3 m; then a plain plan on the 170 x 450 grid: a visit to the far corner, then one to the
//! middle, keeping out of a cross aisle. Run: `cargo bench -p stl-bench --bench ros_map`
//! (release, no burn).

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use stl_maze::{CoarsenOptions, RegionsFile, load_ros_map};
use stl_plan::Planner;

const RES: f64 = 0.05;
const WIDTH_M: f64 = 450.0;
const HEIGHT_M: f64 = 170.0;

/// Writes the warehouse's image as a PGM and a PNG into a fresh folder, each with its
/// `map.yaml`; returns the two YAML paths.
fn write_warehouse() -> [PathBuf; 2] {
    let (w, h) = ((WIDTH_M / RES) as usize, (HEIGHT_M / RES) as usize);
    let mut img = vec![254u8; w * h];
    let px = |m: f64| (m / RES).round() as usize;
    // A rectangle in map metres (y up) set to `v`.
    let mut put = |x0: f64, y0: f64, x1: f64, y1: f64, v: u8| {
        for y in px(y0)..px(y1).min(h) {
            let row = h - 1 - y;
            img[row * w + px(x0)..row * w + px(x1).min(w)].fill(v);
        }
    };
    put(0.0, 0.0, WIDTH_M, 0.3, 0);
    put(0.0, HEIGHT_M - 0.3, WIDTH_M, HEIGHT_M, 0);
    put(0.0, 0.0, 0.3, HEIGHT_M, 0);
    put(WIDTH_M - 0.3, 0.0, WIDTH_M, HEIGHT_M, 0);
    // Racks along x from y = 12 m up, every 4 m; a 4 m cross aisle every 50 m of x.
    let mut y = 12.0;
    while y + 1.0 < HEIGHT_M - 4.0 {
        let mut x = 4.0;
        while x < WIDTH_M - 4.0 {
            put(x, y, (x + 46.0).min(WIDTH_M - 4.0), y + 1.0, 0);
            x += 50.0;
        }
        y += 4.0;
    }
    let dir = std::env::temp_dir().join(format!("stlz-bench-warehouse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend_from_slice(&img);
    std::fs::write(dir.join("warehouse.pgm"), pgm).unwrap();
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Grayscale);
        let mut writer = enc.write_header().unwrap();
        writer.write_image_data(&img).unwrap();
    }
    std::fs::write(dir.join("warehouse.png"), png_bytes).unwrap();
    let yaml = |image: &str| {
        let path = dir.join(format!("{image}.yaml"));
        std::fs::write(
            &path,
            format!("image: {image}\nresolution: 0.05\norigin: [-20.0, -5.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n"),
        )
        .unwrap();
        path
    };
    [yaml("warehouse.pgm"), yaml("warehouse.png")]
}

fn bench(c: &mut Criterion) {
    let [pgm, png] = write_warehouse();
    let options = CoarsenOptions::new(1.0, 0.3);
    let mut group = c.benchmark_group("ros_map");
    group.sample_size(10);
    for (name, yaml) in [("pgm", &pgm), ("png", &png)] {
        group.bench_function(format!("load_and_coarsen_9000x3400_{name}"), |b| {
            b.iter(|| {
                let grid = load_ros_map(yaml).expect("the map loads");
                grid.coarsen(&options).expect("it coarsens")
            })
        });
    }
    let (mut maze, frame) = load_ros_map(&pgm).unwrap().coarsen(&options).unwrap();
    assert_eq!(
        load_ros_map(&png).unwrap().coarsen(&options).unwrap().0,
        maze,
        "the PNG reads as the PGM"
    );
    assert_eq!((maze.rows(), maze.cols()), (170, 450));
    let regions: RegionsFile = serde_json::from_str(
        r#"{"regions": [
            {"name": "far", "rect": {"min": [400.0, 157.2], "max": [404.0, 157.8]}},
            {"name": "mid", "rect": {"min": [205.0, 93.2], "max": [208.0, 93.8]}},
            {"name": "cross", "rect": {"min": [231.0, 15.0], "max": [233.0, 145.0]}}
        ]}"#,
    )
    .unwrap();
    regions.apply(&mut maze, &frame).unwrap();
    let start = frame.to_local([-15.5, 0.5]);
    let formula = frame.localise(
        &stl_core::parse("F[0,4000] in(far) & F[4000,7000] in(mid) & G[0,7000] !in(cross)")
            .unwrap(),
    );
    let planner = Planner::plain();
    let plan = planner.plan(&maze, start, &formula).expect("a plan");
    println!("plain plan: {} steps", plan.nominal.len());
    group.bench_function("plan_plain_170x450", |b| {
        b.iter(|| planner.plan(&maze, start, &formula).expect("a plan"))
    });
    group.finish();
    // The images are 30 MB: leave nothing behind.
    if let Some(dir) = pgm.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
