//! ROS map_server maps: files, value modes, coarsening, frames and regions files, with values
//! worked out by hand.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use stl_maze::{
    Cell, CoarsenOptions, MapFrame, MapMode, MapYaml, Maze, MazeError, OccupancyGrid, RegionsFile,
    RosMapProblem, UnknownCells, load_ros_map,
};

/// A fresh folder for one test's files.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stlz-ros-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write_yaml(dir: &Path, image: &str, extra: &str) -> PathBuf {
    let path = dir.join("map.yaml");
    std::fs::write(
        &path,
        format!("image: {image}\nresolution: 0.5\norigin: [-2.0, 1.0, 0.0]\n{extra}"),
    )
    .unwrap();
    path
}

/// A binary PGM of 8-bit grey samples, row 0 at the top.
fn pgm(width: usize, height: usize, samples: &[u8]) -> Vec<u8> {
    let mut bytes = format!("P5\n# a comment\n{width} {height}\n255\n").into_bytes();
    bytes.extend_from_slice(samples);
    bytes
}

fn png_bytes(
    width: u32,
    height: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(colour);
        enc.set_depth(depth);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(data).unwrap();
    }
    out
}

#[test]
fn a_pgm_map_loads_flipped_with_trinary_values() {
    let dir = folder("pgm");
    // Top row: black, white, mid-grey 128; bottom row: white, white, black.
    std::fs::write(dir.join("m.pgm"), pgm(3, 2, &[0, 255, 128, 255, 255, 0])).unwrap();
    let grid = load_ros_map(&write_yaml(&dir, "m.pgm", "")).unwrap();
    assert_eq!(
        (grid.width(), grid.height(), grid.resolution()),
        (3, 2, 0.5)
    );
    assert_eq!(grid.origin(), [-2.0, 1.0]);
    // Grid row 0 is the image's bottom row.
    assert_eq!(grid.data(), &[0, 0, 100, 100, 0, -1]);
}

#[test]
fn an_ascii_pgm_and_a_16_bit_pgm_read_the_same_as_binary() {
    let dir = folder("p2");
    std::fs::write(dir.join("a.pgm"), "P2\n3 1\n# max\n15\n0 15 8\n").unwrap();
    let grid = load_ros_map(&write_yaml(&dir, "a.pgm", "")).unwrap();
    // 8/15 = 0.533: occ 0.467 is between the thresholds.
    assert_eq!(grid.data(), &[100, 0, -1]);
    let mut wide = b"P5 3 1 65535\n".to_vec();
    for v in [0u16, 65535, 30000] {
        wide.extend_from_slice(&v.to_be_bytes());
    }
    std::fs::write(dir.join("w.pgm"), wide).unwrap();
    let grid = load_ros_map(&write_yaml(&dir, "w.pgm", "")).unwrap();
    assert_eq!(grid.data(), &[100, 0, -1]);
}

#[test]
fn negate_swaps_dark_and_light_but_not_the_thresholds() {
    let dir = folder("negate");
    std::fs::write(dir.join("m.pgm"), pgm(3, 1, &[0, 255, 40])).unwrap();
    let grid = load_ros_map(&write_yaml(&dir, "m.pgm", "negate: 1\n")).unwrap();
    // occ = shade: 0 free, 1 occupied, 40/255 = 0.157 < 0.25 free.
    assert_eq!(grid.data(), &[0, 100, 0]);
}

#[test]
fn thresholds_are_strict_as_in_map_server() {
    let meta = MapYaml::parse(
        "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 0.5\nfree_thresh: 0.25\n",
    )
    .unwrap();
    // occ = 1 - shade: exactly 0.5 and exactly 0.25 are unknown; just past either side is not.
    assert_eq!(meta.value(0.5, 1.0), -1);
    assert_eq!(meta.value(0.49, 1.0), 100);
    assert_eq!(meta.value(0.75, 1.0), -1);
    assert_eq!(meta.value(0.76, 1.0), 0);
}

#[test]
fn scale_mode_interpolates_and_treats_transparency_as_unknown() {
    let mut meta =
        MapYaml::parse("image: m.png\nresolution: 1\norigin: [0, 0]\nmode: scale").unwrap();
    assert_eq!(meta.mode, MapMode::Scale);
    // occ 0.35: (0.35 - 0.25) / 0.4 = 0.25 -> 25.
    assert_eq!(meta.value(0.65, 1.0), 25);
    assert_eq!(meta.value(0.65, 0.5), -1);
    assert_eq!(meta.value(0.0, 1.0), 100);
    meta.mode = MapMode::Raw;
    // Raw: round(shade * 255) when it lies in 0..=100, whatever negate says.
    assert_eq!(meta.value(40.0 / 255.0, 1.0), 40);
    assert_eq!(meta.value(200.0 / 255.0, 1.0), -1);
    meta.negate = true;
    assert_eq!(meta.value(40.0 / 255.0, 1.0), 40);
}

#[test]
fn png_maps_of_each_colour_type_load() {
    use png::{BitDepth, ColorType};
    let dir = folder("png");
    let yaml = |img: &str, extra: &str| write_yaml(&dir, img, extra);
    // Grey, 8 bits: black, white.
    std::fs::write(
        dir.join("g.png"),
        png_bytes(2, 1, ColorType::Grayscale, BitDepth::Eight, &[0, 255]),
    )
    .unwrap();
    assert_eq!(load_ros_map(&yaml("g.png", "")).unwrap().data(), &[100, 0]);
    // RGB: the mean of the channels, (255 + 255 + 0) / 3 = 170 -> occ 0.333, unknown.
    std::fs::write(
        dir.join("c.png"),
        png_bytes(
            2,
            1,
            ColorType::Rgb,
            BitDepth::Eight,
            &[255, 255, 0, 255, 255, 255],
        ),
    )
    .unwrap();
    assert_eq!(load_ros_map(&yaml("c.png", "")).unwrap().data(), &[-1, 0]);
    // RGBA in trinary mode: alpha averaged in; white with alpha 0 -> 765 / 4 / 255 = 0.75,
    // occ 0.25, not below free_thresh 0.25: unknown. Opaque white stays free.
    std::fs::write(
        dir.join("a.png"),
        png_bytes(
            2,
            1,
            ColorType::Rgba,
            BitDepth::Eight,
            &[255, 255, 255, 0, 255, 255, 255, 255],
        ),
    )
    .unwrap();
    assert_eq!(load_ros_map(&yaml("a.png", "")).unwrap().data(), &[-1, 0]);
    // Scale mode: the transparent pixel is unknown, the opaque one free.
    assert_eq!(
        load_ros_map(&yaml("a.png", "mode: scale\n"))
            .unwrap()
            .data(),
        &[-1, 0]
    );
    // Grey with alpha, 16 bits: opaque black.
    std::fs::write(
        dir.join("w.png"),
        png_bytes(
            1,
            1,
            ColorType::GrayscaleAlpha,
            BitDepth::Sixteen,
            &[0, 0, 255, 255],
        ),
    )
    .unwrap();
    assert_eq!(load_ros_map(&yaml("w.png", "")).unwrap().data(), &[100]);
}

#[test]
fn bad_map_files_get_typed_errors_that_name_the_file() {
    let dir = folder("bad");
    let problem = |yaml: &str| {
        let path = dir.join("bad.yaml");
        std::fs::write(&path, yaml).unwrap();
        let e = load_ros_map(&path).unwrap_err();
        assert!(e.to_string().contains("bad.yaml"), "{e}");
        e.problem
    };
    assert_eq!(
        problem("resolution: 1\norigin: [0, 0, 0]"),
        RosMapProblem::MissingKey("image")
    );
    assert_eq!(
        problem("image: m.pgm\norigin: [0, 0, 0]"),
        RosMapProblem::MissingKey("resolution")
    );
    assert!(matches!(
        problem("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]"),
        RosMapProblem::BadValue {
            line: 2,
            key: "resolution",
            ..
        }
    ));
    assert!(matches!(
        problem("image: m.pgm\nresolution: 1\norigin: [0, zero]"),
        RosMapProblem::BadValue {
            line: 3,
            key: "origin",
            ..
        }
    ));
    assert!(matches!(
        problem("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: fancy"),
        RosMapProblem::BadValue {
            line: 4,
            key: "mode",
            ..
        }
    ));
    assert_eq!(
        problem("image: m.pgm\nresolution: 1\norigin: [0, 0, 0.5]"),
        RosMapProblem::RotatedOrigin(0.5)
    );
    assert_eq!(
        problem("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nfree_thresh: 0.7"),
        RosMapProblem::Thresholds {
            free: 0.7,
            occupied: 0.65
        }
    );
    assert!(matches!(
        problem("just text"),
        RosMapProblem::Yaml { line: 1, .. }
    ));
    // The image's own errors name the image.
    let yaml = write_yaml(&dir, "missing.pgm", "");
    let e = load_ros_map(&yaml).unwrap_err();
    assert!(
        e.file.ends_with("missing.pgm") && matches!(e.problem, RosMapProblem::Io(_)),
        "{e}"
    );
    std::fs::write(dir.join("short.pgm"), b"P5 4 4 255\n\x00\x00").unwrap();
    let e = load_ros_map(&write_yaml(&dir, "short.pgm", "")).unwrap_err();
    assert!(
        e.file.ends_with("short.pgm") && matches!(e.problem, RosMapProblem::BadImage(_)),
        "{e}"
    );
    std::fs::write(dir.join("m.bmp"), b"BM....").unwrap();
    let e = load_ros_map(&write_yaml(&dir, "m.bmp", "")).unwrap_err();
    assert!(
        matches!(e.problem, RosMapProblem::UnsupportedImage(_)),
        "{e}"
    );
    std::fs::write(dir.join("broken.png"), b"\x89PNG\r\n\x1a\nrubbish").unwrap();
    let e = load_ros_map(&write_yaml(&dir, "broken.png", "")).unwrap_err();
    assert!(matches!(e.problem, RosMapProblem::BadImage(_)), "{e}");
}

/// The 6 x 4 grid of 0.5 m pixels the coarsening tests work on, drawn with the top row first:
/// `#` occupied, `?` unknown, `.` free.
fn small_grid() -> OccupancyGrid {
    let rows = ["......", "..#...", "......", "....?."];
    let mut data = Vec::new();
    for row in rows.iter().rev() {
        data.extend(row.chars().map(|c| match c {
            '#' => 100,
            '?' => -1,
            _ => 0,
        }));
    }
    OccupancyGrid::new(6, 4, 0.5, [3.0, -1.0], data).unwrap()
}

#[test]
fn coarsening_a_small_map_by_hand() {
    let grid = small_grid();
    // 1 m cells: 2 x 2 pixels each, 3 columns, 2 rows. The occupied pixel (x 2, y 2) lies in
    // cell (row 1, col 1); the unknown one (x 4, y 0) in cell (row 0, col 2).
    let (maze, frame) = grid.coarsen(&CoarsenOptions::new(1.0, 0.0)).unwrap();
    // Planned as the planner's 12 m cells: the frame scales map metres by 12.
    assert_eq!((maze.rows(), maze.cols(), maze.cell_size()), (2, 3, 12.0));
    assert_eq!((frame.origin(), frame.scale()), ([3.0, -1.0], 12.0));
    let blocked: Vec<Cell> = maze.cells().filter(|c| maze.is_obstacle(*c)).collect();
    assert_eq!(blocked, vec![Cell::new(0, 2), Cell::new(1, 1)]);
    // Unknown as free frees (0, 2).
    let free_unknown = CoarsenOptions {
        unknown: UnknownCells::Free,
        ..CoarsenOptions::new(1.0, 0.0)
    };
    let (maze, _) = grid.coarsen(&free_unknown).unwrap();
    let blocked: Vec<Cell> = maze.cells().filter(|c| maze.is_obstacle(*c)).collect();
    assert_eq!(blocked, vec![Cell::new(1, 1)]);
    // A robot of 0.3 m reaches one pixel past each cell's square (0.6 pixels, rounded up):
    // cell (r, c) then looks at pixels x 2c-1..2c+3, y 2r-1..2r+3. The occupied pixel (2, 2)
    // is within that of every cell but (1, 2); the unknown one (4, 0) adds nothing new.
    let (maze, _) = grid.coarsen(&CoarsenOptions::new(1.0, 0.3)).unwrap();
    let free: Vec<Cell> = maze.free_cells().collect();
    assert_eq!(free, vec![Cell::new(1, 2)]);
    // 1.5 m cells: 3 x 3 pixels, 2 x 2 cells; the top row holds one pixel row of three, so it
    // is partial and blocked. Of the bottom row, (0, 0) holds the occupied pixel and (0, 1)
    // the unknown one, free when unknown space is.
    let (maze, _) = grid.coarsen(&CoarsenOptions::new(1.5, 0.0)).unwrap();
    assert_eq!((maze.rows(), maze.cols()), (2, 2));
    assert_eq!(maze.free_cells().count(), 0);
    let (maze, _) = grid
        .coarsen(&CoarsenOptions {
            unknown: UnknownCells::Free,
            ..CoarsenOptions::new(1.5, 0.0)
        })
        .unwrap();
    let free: Vec<Cell> = maze.free_cells().collect();
    assert_eq!(free, vec![Cell::new(0, 1)]);
}

#[test]
fn coarsening_refuses_cells_that_are_not_whole_pixels_and_bad_radii() {
    let grid = small_grid();
    assert_eq!(
        grid.coarsen(&CoarsenOptions::new(0.75, 0.0)).unwrap_err(),
        MazeError::CellNotWholePixels {
            cell_size: 0.75,
            resolution: 0.5
        }
    );
    assert_eq!(
        grid.coarsen(&CoarsenOptions::new(1.0, -0.1)).unwrap_err(),
        MazeError::BadRobotRadius(-0.1)
    );
    assert_eq!(
        OccupancyGrid::new(2, 1, 1.0, [0.0, 0.0], vec![0, 101]).unwrap_err(),
        MazeError::BadOccupancyValue {
            index: 1,
            value: 101
        }
    );
    assert!(matches!(
        OccupancyGrid::new(2, 2, 1.0, [0.0, 0.0], vec![0; 3]).unwrap_err(),
        MazeError::BadOccupancy { found: 3, .. }
    ));
}

#[test]
fn a_start_in_map_metres_lands_in_the_right_cell() {
    let (maze, frame) = small_grid()
        .coarsen(&CoarsenOptions::new(1.0, 0.0))
        .unwrap();
    // Map (4.2, 0.4) is 1.2 m right of and 1.4 m above the origin (3, -1): column 1, row 1.
    let local = frame.to_local([4.2, 0.4]);
    assert!((local[0] - 14.4).abs() < 1e-9 && (local[1] - 16.8).abs() < 1e-9);
    assert_eq!(maze.cell_of(local), Some(Cell::new(1, 1)));
    assert_eq!(
        maze.cell_of(frame.to_local([3.1, -0.9])),
        Some(Cell::new(0, 0))
    );
    assert_eq!(maze.cell_of(frame.to_local([2.9, 0.0])), None);
    assert_eq!(frame.to_world(maze.centre_of(Cell::new(1, 2))), [5.5, 0.5]);
}

#[test]
fn regions_files_snap_to_free_cells_and_refuse_bad_regions() {
    let mut maze = Maze::from_text("#....\n.....\n...#.", 2.0).unwrap();
    let frame = MapFrame::new([10.0, 20.0]).unwrap();
    let file = |json: &str| serde_json::from_str::<RegionsFile>(json).unwrap();
    // A rectangle over the wall cell (0, 0) keeps the free cells beside it: (0, 1) and (0, 2).
    file(r#"{"regions": [{"name": "dock", "rect": {"min": [10, 20], "max": [16, 22]}}]}"#)
        .apply(&mut maze, &frame)
        .unwrap();
    let dock = maze.region("dock").unwrap();
    assert_eq!(
        (dock.rect.min(), dock.rect.max(), dock.label.as_str()),
        (Cell::new(0, 1), Cell::new(0, 2), "dock")
    );
    // A trapezoid whose slanted side passes left of the centres of (0, 3) and (1, 3).
    file(r#"{"regions": [{"name": "C1", "label": "charger", "polygon": [[16, 20], [20, 20], [20, 24.5], [17.2, 24.5]]}]}"#)
        .apply(&mut maze, &frame)
        .unwrap();
    let c1 = maze.region("C1").unwrap();
    assert_eq!(
        (c1.rect.min(), c1.rect.max(), c1.label.as_str()),
        (Cell::new(0, 3), Cell::new(1, 4), "charger")
    );
    let err = |json: &str| file(json).apply(&mut maze.clone(), &frame).unwrap_err();
    assert_eq!(
        err(r#"{"regions": [{"name": "dock", "rect": {"min": [16, 24], "max": [18, 26]}}]}"#),
        MazeError::DuplicateRegion("dock".into())
    );
    assert_eq!(
        err(r#"{"regions": [{"name": "far", "rect": {"min": [16, 24], "max": [40, 26]}}]}"#),
        MazeError::RegionOffMap {
            region: "far".into(),
            point: [40.0, 26.0]
        }
    );
    assert_eq!(
        err(r#"{"regions": [{"name": "wall", "rect": {"min": [16, 24], "max": [18, 26]}}]}"#),
        MazeError::RegionOnObstaclesOnly("wall".into())
    );
    assert_eq!(
        err(r#"{"regions": [{"name": "thin", "rect": {"min": [10.1, 20], "max": [10.5, 26]}}]}"#),
        MazeError::RegionHoldsNoCell("thin".into())
    );
    // Free cells around the wall at (2, 3) in an L: not a rectangle.
    assert_eq!(
        err(r#"{"regions": [{"name": "ell", "rect": {"min": [14, 22], "max": [18, 26]}}]}"#),
        MazeError::RegionNotRectangle("ell".into())
    );
    assert!(matches!(
        err(r#"{"regions": [{"name": "two", "polygon": [[10, 20], [12, 22]]}]}"#),
        MazeError::BadRegionShape { .. }
    ));
    assert!(matches!(
        err(r#"{"regions": [{"name": "in", "rect": {"min": [10, 20], "max": [12, 22]}}]}"#),
        MazeError::BadRegionName(_)
    ));
}

#[test]
fn a_frame_shifts_formulas_without_changing_robustness() {
    use stl_core::{Monitor, MonitorOptions, NoRegions, Signal, parse};
    let frame = MapFrame::new([-7.5, 3.25]).unwrap();
    let world = [[-7.0, 4.0], [-5.0, 5.5], [-2.0, 9.0]];
    let local: Vec<[f64; 2]> = world.iter().map(|p| frame.to_local(*p)).collect();
    let f = parse("F[0,2] (x > -4 & 2 * y - x < 21) & G[0,2] y >= 3.5").unwrap();
    let rho = |f: &stl_core::Formula, pts: &[[f64; 2]]| {
        Monitor::new(f, &NoRegions, MonitorOptions::default())
            .unwrap()
            .robustness(&Signal::from_xy(pts).unwrap())
            .unwrap()
    };
    assert_eq!(rho(&f, &world), rho(&frame.localise(&f), &local));
    assert_eq!(rho(&f, &world), 0.5);
    // At scale 4 the planner's robustness is four times the map's, the truth the same.
    let frame = MapFrame::with_scale([-7.5, 3.25], 4.0).unwrap();
    let local: Vec<[f64; 2]> = world.iter().map(|p| frame.to_local(*p)).collect();
    assert_eq!(rho(&frame.localise(&f), &local), 2.0);
    assert_eq!(frame.globalise(&frame.localise(&f)), f);
    assert_eq!(
        MapFrame::with_scale([0.0, 0.0], 0.0).unwrap_err(),
        MazeError::BadCellSize(0.0)
    );
}

/// Whether the brute-force reading of the rule finds a blocking pixel within `radius` of the
/// square of cell `(row, col)`.
fn brute_force_blocked(
    grid: &OccupancyGrid,
    k: usize,
    reach: usize,
    row: usize,
    col: usize,
) -> bool {
    if (col + 1) * k > grid.width() || (row + 1) * k > grid.height() {
        return true;
    }
    let xs = (col * k).saturating_sub(reach)..((col + 1) * k + reach).min(grid.width());
    let ys = (row * k).saturating_sub(reach)..((row + 1) * k + reach).min(grid.height());
    ys.flat_map(|y| xs.clone().map(move |x| (x, y)))
        .any(|(x, y)| matches!(grid.value(x, y), -1) || grid.value(x, y) >= 65)
}

proptest! {
    #[test]
    fn coarsening_agrees_with_the_rule_read_pixel_by_pixel(
        width in 1usize..24,
        height in 1usize..24,
        k in 1usize..5,
        reach in 0usize..3,
        seed in any::<u64>(),
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let data: Vec<i8> = (0..width * height)
            .map(|_| match rng.random_range(0..10) {
                0 => 100,
                1 => -1,
                2 => 70,
                3 => 60,
                _ => 0,
            })
            .collect();
        let grid = OccupancyGrid::new(width, height, 0.1, [0.0, 0.0], data).unwrap();
        // A radius of `reach` pixels, a little less so that rounding up gives `reach`.
        let radius = (reach as f64 - 0.5).max(0.0) * 0.1;
        let options = CoarsenOptions::new(k as f64 * 0.1, radius);
        let (maze, _) = grid.coarsen(&options).unwrap();
        prop_assert_eq!((maze.rows(), maze.cols()), (height.div_ceil(k), width.div_ceil(k)));
        for c in maze.cells() {
            prop_assert_eq!(maze.is_obstacle(c), brute_force_blocked(&grid, k, reach, c.row, c.col), "{:?}", c);
        }
    }
}
