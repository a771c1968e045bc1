use proptest::prelude::*;
use stl_maze::{
    Cell, CellRect, MapPreset, Maze, MazeError, Region, perfect_maze, place_regions,
    random_obstacles,
};

#[test]
fn mapping_at_cell_borders_and_out_of_bounds() {
    let m = Maze::open(3, 4, 12.0).unwrap();
    assert_eq!(m.cell_of([0.0, 0.0]), Some(Cell::new(0, 0)));
    assert_eq!(m.cell_of([12.0, 0.0]), Some(Cell::new(0, 1)));
    assert_eq!(m.cell_of([11.999, 24.0]), Some(Cell::new(2, 0)));
    assert_eq!(m.cell_of([47.999, 35.999]), Some(Cell::new(2, 3)));
    assert_eq!(m.cell_of([48.0, 0.0]), None);
    assert_eq!(m.cell_of([0.0, 36.0]), None);
    assert_eq!(m.cell_of([-1e-9, 5.0]), None);
    assert_eq!(m.cell_of([f64::NAN, 5.0]), None);
    assert!(!m.is_free_point([50.0, 5.0]));
    assert_eq!(m.centre_of(Cell::new(2, 3)), [42.0, 30.0]);
    assert_eq!(m.extent(), [48.0, 36.0]);
}

#[test]
fn centre_maps_back_to_its_cell() {
    for (rows, cols, s) in [(1, 1, 1.0), (5, 7, 12.0), (9, 4, 0.3), (13, 13, 0.1)] {
        let m = Maze::open(rows, cols, s).unwrap();
        for c in m.cells() {
            assert_eq!(m.cell_of(m.centre_of(c)), Some(c));
        }
    }
}

#[test]
fn segment_through_a_corner_between_two_obstacles() {
    let m = Maze::from_text(".#\n#.", 1.0).unwrap();
    assert!(!m.segment_free([0.5, 0.5], [1.5, 1.5]));
    // The same diagonal on an open map is free.
    let open = Maze::open(2, 2, 1.0).unwrap();
    assert!(open.segment_free([0.5, 0.5], [1.5, 1.5]));
    // A diagonal that only grazes the corner of a single obstacle also collides.
    let one = Maze::from_text("..\n#.", 1.0).unwrap();
    assert!(!one.segment_free([0.5, 0.5], [1.5, 1.5]));
}

#[test]
fn segment_along_a_wall() {
    // Row 0 free, row 1 wall: y in [1, 2) is an obstacle.
    let m = Maze::from_text("....\n####", 1.0).unwrap();
    assert!(m.segment_free([0.5, 0.5], [3.5, 0.5]));
    assert!(m.segment_free([0.2, 0.999], [3.8, 0.999]));
    // Touching the wall's edge counts as contact.
    assert!(!m.segment_free([0.2, 0.5], [3.8, 1.0]));
    // Leaving the map collides.
    assert!(!m.segment_free([0.5, 0.5], [4.5, 0.5]));
    assert_eq!(
        m.first_collision(&[[0.5, 0.5], [3.5, 0.5], [3.5, 1.5]]),
        Some(1)
    );
    assert!(m.path_free(&[[0.5, 0.5], [3.5, 0.5]]));
}

#[test]
fn obstacle_distance_by_hand() {
    let m = Maze::from_text("...\n.#.\n...", 1.0).unwrap();
    // From (0.5, 0.5): the obstacle square [1,2]^2 is at (0.5, 0.5) away diagonally; the map
    // boundary is 0.5 away.
    assert_eq!(m.obstacle_distance([0.5, 0.5]), 0.5);
    assert!((m.obstacle_distance([0.7, 0.7]) - (0.3f64).hypot(0.3)).abs() < 1e-12);
    assert_eq!(m.obstacle_distance([1.5, 1.5]), 0.0);
}

fn sample_free(m: &Maze, p: [f64; 2], q: [f64; 2]) -> bool {
    (0..=400).all(|k| {
        let t = k as f64 / 400.0;
        m.is_free_point([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])])
    })
}

proptest! {
    #[test]
    fn exact_segment_test_never_more_permissive_than_sampling(
        seed in 0u64..1000,
        pts in proptest::array::uniform4(0.0f64..7.0),
        grid in proptest::array::uniform4(0u8..8),
    ) {
        let m = random_obstacles(7, 7, 1.0, 0.3, seed).unwrap();
        // Mix exact grid points (corners, edges) with arbitrary ones.
        let snap = |v: f64, g: u8| if g < 3 { (v * 2.0).round() / 2.0 } else { v };
        let p = [snap(pts[0], grid[0]), snap(pts[1], grid[1])];
        let q = [snap(pts[2], grid[2]), snap(pts[3], grid[3])];
        if m.segment_free(p, q) {
            prop_assert!(sample_free(&m, p, q), "{:?} -> {:?}", p, q);
        }
    }

    #[test]
    fn bfs_distances_are_symmetric(seed in 0u64..500) {
        let m = perfect_maze(9, 9, 1.0, 0.3, seed).unwrap();
        let free: Vec<Cell> = m.free_cells().collect();
        let a = free[seed as usize % free.len()];
        let b = free[(seed as usize * 7 + 3) % free.len()];
        let (ra, rb) = (m.bfs(a).unwrap(), m.bfs(b).unwrap());
        prop_assert_eq!(ra.distance(b), rb.distance(a));
        let path = ra.path_to(&m, b).unwrap();
        prop_assert_eq!(path.len() as u32, ra.distance(b).unwrap() + 1);
        let pts: Vec<[f64; 2]> = path.iter().map(|c| m.centre_of(*c)).collect();
        prop_assert!(m.path_free(&pts));
    }

    #[test]
    fn bfs_distances_are_the_fewest_edge_moves(
        seed in 0u64..500,
        rows in 1usize..12,
        cols in 1usize..12,
        density in 0.0f64..0.5,
    ) {
        // Obstacles drawn cell by cell (a cheap hash), free space not necessarily connected.
        let blocked = (0..rows * cols)
            .map(|i| {
                let h = (seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
                    .wrapping_mul(0xBF58_476D_1CE4_E5B9);
                ((h >> 40) as f64 / (1u64 << 24) as f64) < density
            })
            .collect();
        let m = Maze::new(rows, cols, 1.0, blocked).unwrap();
        let Some(start) = m.free_cells().nth(seed as usize % m.free_cells().count().max(1)) else {
            return Ok(());
        };
        // Relaxation to a fixed point, a search of its own: a free cell is one more than its
        // nearest free edge neighbour.
        let mut want: Vec<Option<u32>> = m.cells().map(|c| (c == start).then_some(0)).collect();
        let at = |c: Cell| c.row * cols + c.col;
        loop {
            let mut changed = false;
            for c in m.free_cells() {
                let best = m.neighbours(c).filter_map(|n| want[at(n)]).min().map(|d| d + 1);
                if let Some(d) = best && want[at(c)].is_none_or(|w| d < w) {
                    want[at(c)] = Some(d);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let got = m.bfs(start).unwrap();
        for c in m.cells() {
            prop_assert_eq!(got.distance(c), want[at(c)], "cell {:?}", c);
        }
    }

    #[test]
    fn generators_are_seeded_and_connected(seed in 0u64..200, size in 3usize..16, braid in 0.0f64..1.0) {
        let a = perfect_maze(size, size + 2, 12.0, braid, seed).unwrap();
        prop_assert_eq!(&a, &perfect_maze(size, size + 2, 12.0, braid, seed).unwrap());
        prop_assert!(a.free_space_connected());
        let b = random_obstacles(size, size, 12.0, 0.35, seed).unwrap();
        prop_assert_eq!(&b, &random_obstacles(size, size, 12.0, 0.35, seed).unwrap());
        prop_assert!(b.free_space_connected());
    }

    #[test]
    fn placed_regions_are_free_and_distinct(seed in 0u64..200) {
        let mut m = MapPreset::L9.generate(seed).unwrap();
        let names = place_regions(&mut m, 3, 2, &[], seed).unwrap();
        prop_assert_eq!(names, vec!["A", "B", "C"]);
        let cells: Vec<Cell> = m.regions().iter().map(|r| r.rect.min()).collect();
        for (k, c) in cells.iter().enumerate() {
            prop_assert!(m.is_free(*c));
            prop_assert!(!cells[..k].contains(c));
            let r = m.bfs(*c).unwrap();
            for o in &cells[..k] {
                prop_assert!(r.distance(*o).unwrap() >= 2);
            }
        }
    }
}

#[test]
fn bfs_on_a_hand_worked_map() {
    // Row 0 is the first line.
    let text = "A..#\n.#.#\n...B\n####";
    let m = Maze::from_text(text, 1.0).unwrap();
    let r = m.bfs(Cell::new(0, 0)).unwrap();
    let expect = [
        [Some(0), Some(1), Some(2), None],
        [Some(1), None, Some(3), None],
        [Some(2), Some(3), Some(4), Some(5)],
        [None, None, None, None],
    ];
    for (i, row) in expect.iter().enumerate() {
        for (j, d) in row.iter().enumerate() {
            assert_eq!(r.distance(Cell::new(i, j)), *d, "cell ({i},{j})");
        }
    }
    assert_eq!(r.region_cost(m.region("B").unwrap()), Some(5));
    assert_eq!(r.region_cost(m.region("A").unwrap()), Some(0));
}

#[test]
fn walled_off_region_is_unreachable() {
    let m = Maze::from_text("..#.\n..#B\n..#.", 1.0).unwrap();
    let r = m.bfs(Cell::new(0, 0)).unwrap();
    assert_eq!(r.region_cost(m.region("B").unwrap()), None);
    assert_eq!(r.path_to(&m, Cell::new(1, 3)), None);
    assert_eq!(
        m.bfs(Cell::new(0, 2)),
        Err(MazeError::CellBlocked(Cell::new(0, 2)))
    );
    assert!(matches!(
        m.bfs(Cell::new(5, 0)),
        Err(MazeError::CellOutside { .. })
    ));
}

#[test]
fn presets_have_the_papers_sizes() {
    // The paper's U-maze, medium and large maps: 5x5, 7x7, 9x9 cells of 12 m.
    let expected = [("U", 5), ("M", 7), ("L", 9)];
    assert_eq!(MapPreset::ALL.len(), expected.len());
    for (p, (scale, n)) in MapPreset::ALL.into_iter().zip(expected) {
        let m = p.generate(1).unwrap();
        assert_eq!(p.scale(), scale);
        assert_eq!((m.rows(), m.cols(), m.cell_size()), (n, n, 12.0));
        assert!(m.free_space_connected());
    }
    // A perfect 5x5 maze over 2x2 rooms is a U: 7 free cells.
    let u = perfect_maze(5, 5, 12.0, 0.0, 3).unwrap();
    assert_eq!(u.free_cells().count(), 7);
}

#[test]
fn text_and_json_round_trips() {
    let text = "#######\n#A..#.#\n#.#.#.#\n#...BB#\n#######";
    let m = Maze::from_text(text, 12.0).unwrap();
    assert_eq!(m.to_text().unwrap(), text);
    assert_eq!(m.region("B").unwrap().rect.cells().count(), 2);
    let json = serde_json::to_string(&m).unwrap();
    let back: Maze = serde_json::from_str(&json).unwrap();
    assert_eq!(back, m);
    let mut g = perfect_maze(11, 11, 0.5, 0.2, 9).unwrap();
    place_regions(&mut g, 4, 3, &[], 9).unwrap();
    let back: Maze = serde_json::from_str(&serde_json::to_string(&g).unwrap()).unwrap();
    assert_eq!(back, g);
    assert_eq!(
        Maze::from_text(&g.to_text().unwrap(), 0.5)
            .unwrap()
            .to_text()
            .unwrap(),
        g.to_text().unwrap()
    );
}

#[test]
fn bad_maps_get_typed_errors() {
    assert_eq!(
        Maze::from_text("...\n..\n...", 1.0),
        Err(MazeError::Ragged {
            line: 2,
            found: 2,
            expected: 3
        })
    );
    assert_eq!(
        Maze::from_text("..\n.x?", 1.0).unwrap_err(),
        MazeError::Ragged {
            line: 2,
            found: 3,
            expected: 2
        }
    );
    assert_eq!(
        Maze::from_text("..\n.?", 1.0),
        Err(MazeError::UnknownChar {
            ch: '?',
            line: 2,
            column: 2
        })
    );
    assert!(matches!(Maze::from_text("", 1.0), Err(MazeError::Empty(_))));
    assert!(matches!(
        Maze::from_text("\n\n", 1.0),
        Err(MazeError::Empty(_))
    ));
    for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Maze::from_text("..", s),
            Err(MazeError::BadCellSize(_))
        ));
    }
    assert_eq!(
        Maze::from_text("AA\nA.", 1.0),
        Err(MazeError::RegionNotRectangle("A".into()))
    );
    assert!(matches!(
        Maze::from_text("F.", 1.0),
        Err(MazeError::BadRegionName(_))
    ));
    let mut m = Maze::from_text(".#\n..", 1.0).unwrap();
    let on_wall = Region {
        name: "A".into(),
        label: "goal".into(),
        rect: CellRect::single(Cell::new(0, 1)),
    };
    assert_eq!(
        m.add_region(on_wall),
        Err(MazeError::RegionOnObstacle {
            region: "A".into(),
            cell: Cell::new(0, 1)
        })
    );
    let outside = Region {
        name: "B".into(),
        label: "goal".into(),
        rect: CellRect::new(Cell::new(1, 1), Cell::new(2, 1)).unwrap(),
    };
    assert!(matches!(
        m.add_region(outside),
        Err(MazeError::RegionOutside { .. })
    ));
    let bad_json = r#"{"cell_size": 1.0, "occupancy": ["..", "."], "regions": []}"#;
    assert!(serde_json::from_str::<Maze>(bad_json).is_err());
    let bad_json = r#"{"cell_size": -2.0, "occupancy": [".."], "regions": []}"#;
    assert!(serde_json::from_str::<Maze>(bad_json).is_err());
}

#[test]
fn regions_resolve_as_stl_atoms() {
    use stl_core::{Monitor, MonitorOptions, Signal, parse};
    let m = Maze::from_text("...\n.A.\n...", 10.0).unwrap();
    // A covers [10,20]^2. The centre (15,15) is 5 inside; (15, 0) is 10 below.
    let s = Signal::from_xy(&[[15.0, 0.0], [15.0, 15.0]]).unwrap();
    let mon = Monitor::new(&parse("in(A)").unwrap(), &m, MonitorOptions::default()).unwrap();
    assert_eq!(mon.robustness_trace(&s).unwrap(), vec![-10.0, 5.0]);
    let e = Monitor::new(&parse("in(Q)").unwrap(), &m, MonitorOptions::default()).unwrap_err();
    assert_eq!(e, stl_core::StlError::UnknownRegion("Q".into()));
}

#[test]
fn obstacle_distance_is_the_exact_minimum_over_every_obstacle() {
    // The ring search against a scan over every obstacle cell and the border.
    let brute = |m: &stl_maze::Maze, p: [f64; 2]| {
        if !m.is_free_point(p) {
            return 0.0;
        }
        let [w, h] = m.extent();
        let s = m.cell_size();
        let mut best = p[0].min(w - p[0]).min(p[1]).min(h - p[1]);
        for c in m.cells().filter(|c| m.is_obstacle(*c)) {
            let (x, y) = (c.col as f64 * s, c.row as f64 * s);
            let dx = (x - p[0]).max(0.0).max(p[0] - (x + s));
            let dy = (y - p[1]).max(0.0).max(p[1] - (y + s));
            best = best.min(dx.hypot(dy));
        }
        best
    };
    for (n, seed) in [(5usize, 1u64), (9, 2), (17, 3), (40, 4)] {
        let m = stl_maze::random_obstacles(n, n, 12.0, 0.3, seed).unwrap();
        let maze = stl_maze::perfect_maze(n, n, 12.0, 0.25, seed).unwrap();
        for map in [&m, &maze] {
            let [w, h] = map.extent();
            for k in 0..200u64 {
                // A deterministic spread of points over the map.
                let fx = ((k * 7919 + seed * 31) % 1000) as f64 / 1000.0;
                let fy = ((k * 104_729 + seed * 17) % 1000) as f64 / 1000.0;
                let p = [fx * w, fy * h];
                assert_eq!(map.obstacle_distance(p), brute(map, p), "{n}: {p:?}");
            }
        }
    }
}

#[test]
fn text_maps_carry_labels_after_the_grid() {
    let text = "#####\n#C.D#\n#####\n\nC: charger\nD: charger";
    let m = Maze::from_text(text, 12.0).unwrap();
    assert_eq!(m.region("C").unwrap().label, "charger");
    assert_eq!(
        stl_core::Regions::labelled(&m, "charger"),
        vec!["C".to_string(), "D".to_string()]
    );
    assert_eq!(m.to_text().unwrap(), text);
    assert_eq!(
        Maze::from_text("##\n#A\n\nA charger", 12.0).unwrap_err(),
        stl_maze::MazeError::BadLabelLine {
            line: 4,
            text: "A charger".into()
        }
    );
}
