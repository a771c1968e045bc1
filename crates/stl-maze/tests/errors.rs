//! Error paths of `stl-maze`: each bad input gets its typed error, naming what and where.

use stl_maze::{Cell, CellRect, Maze, MazeError, Region};

fn open() -> Maze {
    Maze::from_text("#####\n#A..#\n#...#\n#####", 12.0).unwrap()
}

fn region(name: &str, r: usize, c: usize) -> Region {
    Region {
        name: name.into(),
        label: String::new(),
        rect: CellRect::new(Cell::new(r, c), Cell::new(r, c)).unwrap(),
    }
}

#[test]
fn a_region_defined_twice_is_refused_by_name() {
    let mut m = open();
    let e = m.add_region(region("A", 2, 2)).unwrap_err();
    assert!(
        matches!(&e, MazeError::DuplicateRegion(n) if n == "A"),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "region `A` is defined twice");
    // Text maps: two letters over one cell cannot happen, but writing back a map whose regions
    // overlap says which one.
    m.add_region(Region {
        name: "B".into(),
        label: String::new(),
        rect: CellRect::new(Cell::new(1, 1), Cell::new(2, 2)).unwrap(),
    })
    .unwrap();
    let e = m.to_text().unwrap_err();
    assert!(e.to_string().contains("overlaps another region"), "{e}");
}

#[test]
fn points_and_cells_outside_the_map_are_errors() {
    let m = open();
    let e = m.bfs_from_point([-1.0, 5.0]).unwrap_err();
    assert!(
        matches!(e, MazeError::PointOutside(p) if p == [-1.0, 5.0]),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "position (-1, 5) lies outside the map");
    let e = m.bfs_from_point([5.0 * 12.0 + 1.0, 6.0]).unwrap_err();
    assert!(matches!(e, MazeError::PointOutside(_)));
    let mut m = open();
    let e = m.add_region(region("C", 9, 9)).unwrap_err();
    assert!(
        matches!(&e, MazeError::RegionOutside { region, rows: 4, cols: 5 } if region == "C"),
        "{e:?}"
    );
    let e = m.add_region(region("true", 2, 2)).unwrap_err();
    assert!(
        matches!(&e, MazeError::BadRegionName(n) if n == "true"),
        "{e:?}"
    );
    let e = m.add_region(region("D", 0, 0)).unwrap_err();
    assert!(e.to_string().contains("covers obstacle cell"), "{e}");
}
