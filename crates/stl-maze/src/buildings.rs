//! Seeded layouts like real buildings: warehouse floors, office floors and open halls, the
//! families the learned planner trains on beside the mazes and obstacle fields.

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::generate::random_obstacles;
use crate::grid::{Cell, Maze};

/// A kind of building floor, drawn by [`BuildingLayout::generate`] with a seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum BuildingLayout {
    /// Rows of racks two cells deep with one-cell aisles, cross aisles, now and then an open
    /// bay, and often a dock area along one wall ([`warehouse_floor`]).
    Warehouse,
    /// Rows of rooms and corridors in turn, one door a room onto its corridor
    /// ([`office_floor`]).
    Office,
    /// An open hall with scattered obstacles (3-12% of the cells, [`random_obstacles`]).
    Hall,
}

impl BuildingLayout {
    /// Every layout, in a fixed order.
    pub const ALL: [BuildingLayout; 3] = [
        BuildingLayout::Warehouse,
        BuildingLayout::Office,
        BuildingLayout::Hall,
    ];

    /// The shortest side, cells, a floor may have: the smallest on which every layout has room.
    pub const MIN_SIDE: usize = 9;

    /// A floor of this layout of `rows` x `cols` cells, its free space connected; the same
    /// seed gives the same floor.
    ///
    /// ```
    /// use stl_maze::BuildingLayout;
    /// for layout in BuildingLayout::ALL {
    ///     let m = layout.generate(30, 50, 12.0, 7).unwrap();
    ///     assert!(m.free_space_connected());
    ///     assert_eq!((m.rows(), m.cols()), (30, 50));
    ///     assert_eq!(m, layout.generate(30, 50, 12.0, 7).unwrap());
    /// }
    /// ```
    pub fn generate(
        self,
        rows: usize,
        cols: usize,
        cell_size: f64,
        seed: u64,
    ) -> Result<Maze, MazeError> {
        floor_size("a building floor", rows, cols)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        match self {
            BuildingLayout::Warehouse => warehouse_floor(rows, cols, cell_size, rng.random()),
            BuildingLayout::Office => office_floor(rows, cols, cell_size, rng.random()),
            BuildingLayout::Hall => {
                let density = rng.random_range(0.03..=0.12);
                random_obstacles(rows, cols, cell_size, density, rng.random())
            }
        }
    }
}

/// A seeded warehouse floor of `rows` x `cols` cells (each at least 9): a wall round the edge;
/// racks two cells deep and 4 to 14 cells long (drawn), in rows along the floor's longer or
/// shorter side (drawn), with one-cell aisles between them and a cross aisle after every rack
/// and along the edges; each rack is left out (an open bay) with probability 0.08; and, with
/// probability 3/4, a dock area 2 to 4 cells deep along one of the two walls the racks run
/// along, with a pillar every fifth cell down its middle when it is 3 or more deep. Free space
/// is connected: every rack touches an aisle and every aisle meets the cross aisles.
///
/// ```
/// let m = stl_maze::warehouse_floor(40, 60, 12.0, 3).unwrap();
/// assert!(m.free_space_connected());
/// assert_eq!(m, stl_maze::warehouse_floor(40, 60, 12.0, 3).unwrap());
/// assert_ne!(m, stl_maze::warehouse_floor(40, 60, 12.0, 4).unwrap());
/// ```
pub fn warehouse_floor(
    rows: usize,
    cols: usize,
    cell_size: f64,
    seed: u64,
) -> Result<Maze, MazeError> {
    floor_size("a warehouse floor", rows, cols)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Laid out as `along` x `across` with racks running along the columns, then turned.
    let turned = rng.random_bool(0.5);
    let (r_len, c_len) = if turned { (cols, rows) } else { (rows, cols) };
    let rack = rng.random_range(4..=14usize).min(c_len - 3);
    let dock = if rng.random_bool(0.75) {
        rng.random_range(2..=4usize).min(r_len - 7)
    } else {
        0
    };
    let dock_at_top = rng.random_bool(0.5);
    let inner_last = r_len - 2;
    // The rack zone's rows: below (or above) the dock.
    let (zone_first, zone_last) = if dock_at_top {
        (1 + dock, inner_last)
    } else {
        (1, inner_last - dock)
    };
    let mut blocked = vec![false; r_len * c_len];
    for r in 0..r_len {
        for c in 0..c_len {
            let edge = r == 0 || c == 0 || r == r_len - 1 || c == c_len - 1;
            blocked[r * c_len + c] = edge;
        }
    }
    // Racks: rows zone_first + 1 + 3k and the next, between aisles; cut by cross aisles.
    let mut r = zone_first + 1;
    while r + 1 < zone_last {
        let mut c = 2;
        while c < c_len - 2 {
            let end = (c + rack).min(c_len - 2);
            if !rng.random_bool(0.08) {
                for rr in r..r + 2 {
                    for cc in c..end {
                        blocked[rr * c_len + cc] = true;
                    }
                }
            }
            c = end + 1;
        }
        r += 3;
    }
    // Pillars down the dock's middle.
    if dock >= 3 {
        let mid = if dock_at_top {
            1 + dock / 2
        } else {
            inner_last - dock / 2
        };
        for c in (3..c_len - 3).step_by(5) {
            blocked[mid * c_len + c] = true;
        }
    }
    if turned {
        let mut t = vec![false; rows * cols];
        for r in 0..r_len {
            for c in 0..c_len {
                t[c * cols + r] = blocked[r * c_len + c];
            }
        }
        blocked = t;
    }
    Maze::new(rows, cols, cell_size, blocked)
}

/// Refuses a floor with a side under [`BuildingLayout::MIN_SIDE`].
fn floor_size(what: &str, rows: usize, cols: usize) -> Result<(), MazeError> {
    let min = BuildingLayout::MIN_SIDE;
    if rows < min || cols < min {
        return Err(MazeError::Generator(format!(
            "{what} needs at least {min} x {min} cells, got {rows} x {cols}"
        )));
    }
    Ok(())
}

/// What a row of an office floor holds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum OfficeRow {
    Rooms,
    Wall,
    Corridor,
}

/// A seeded office floor of `rows` x `cols` cells (each at least 9): a wall round the edge; a
/// corridor down each end (columns 1 and `cols - 2`); between them, rows of rooms 2 to 5 cells
/// deep and 3 to 6 wide (drawn) and corridors one or two cells wide, in turn, walls between
/// them; every room has one door (a gap in the wall, drawn) onto the corridor beside it.
/// Unlike [`crate::rooms_with_doors`], whose rooms open onto each other, the way between two
/// rooms goes by the corridors. Free space is connected.
///
/// ```
/// let m = stl_maze::office_floor(30, 44, 12.0, 5).unwrap();
/// assert!(m.free_space_connected());
/// // The end corridors run the whole floor.
/// let free = |r, c| m.is_free(stl_maze::Cell::new(r, c));
/// assert!((1..29).all(|r| free(r, 1) && free(r, 42)));
/// ```
pub fn office_floor(
    rows: usize,
    cols: usize,
    cell_size: f64,
    seed: u64,
) -> Result<Maze, MazeError> {
    floor_size("an office floor", rows, cols)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let depth = rng.random_range(2..=5usize);
    let width = rng.random_range(3..=6usize);
    let corridor = rng.random_range(1..=2usize);
    // Rows 1..rows - 1 in the cycle: rooms, wall, corridor, wall.
    let cycle: Vec<OfficeRow> = std::iter::repeat_n(OfficeRow::Rooms, depth)
        .chain([OfficeRow::Wall])
        .chain(std::iter::repeat_n(OfficeRow::Corridor, corridor))
        .chain([OfficeRow::Wall])
        .collect();
    let kind: Vec<OfficeRow> = (1..rows - 1)
        .map(|r| cycle[(r - 1) % cycle.len()])
        .collect();
    let kind_at = |r: usize| (1..rows - 1).contains(&r).then(|| kind[r - 1]);
    let mut blocked = vec![true; rows * cols];
    let (first, last) = (3, cols - 4);
    for r in 1..rows - 1 {
        for c in 1..cols - 1 {
            let free = match kind[r - 1] {
                _ if c == 1 || c == cols - 2 => true,
                OfficeRow::Corridor => true,
                OfficeRow::Wall => false,
                OfficeRow::Rooms => {
                    (first..=last).contains(&c) && (c - first) % (width + 1) != width
                }
            };
            blocked[r * cols + c] = !free;
        }
    }
    let mut maze = Maze::new(rows, cols, cell_size, blocked)?;
    // A door per room, in the wall to a corridor: below the room row if a corridor lies
    // there, else above (with at least 7 inner rows the first room row has its corridor
    // below, and a room row cut short by the far wall has one above).
    let mut r = 1;
    while r < rows - 1 {
        if kind[r - 1] != OfficeRow::Rooms {
            r += 1;
            continue;
        }
        let top = r;
        while kind_at(r) == Some(OfficeRow::Rooms) {
            r += 1;
        }
        let door_row = if kind_at(r + 1) == Some(OfficeRow::Corridor) {
            r
        } else {
            top - 1
        };
        let mut c = first;
        while c <= last {
            let end = (c + width).min(last + 1);
            maze.set_obstacle(Cell::new(door_row, rng.random_range(c..end)), false)?;
            c = end + 1;
        }
    }
    Ok(maze)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;

    #[test]
    fn every_layout_is_connected_and_the_size_asked_for_over_many_seeds() {
        for seed in 0..60 {
            for (rows, cols) in [(9, 9), (9, 31), (40, 25), (77, 130)] {
                for layout in BuildingLayout::ALL {
                    let m = layout.generate(rows, cols, 12.0, seed).unwrap();
                    assert!(
                        m.free_space_connected(),
                        "{layout:?} {rows}x{cols} seed {seed}"
                    );
                    let free = m.free_cells().count();
                    assert!(
                        free * 2 >= m.rows() * m.cols() / 2,
                        "{layout:?} mostly walls"
                    );
                    assert_eq!((m.rows(), m.cols()), (rows, cols));
                }
            }
        }
    }

    #[test]
    fn a_warehouse_floor_has_racks_two_deep_between_one_cell_aisles() {
        // Over seeds, both orientations occur; in each, some inner cell is a rack cell whose
        // neighbours across the rack's depth are one rack cell and one aisle cell.
        let mut turned = [false; 2];
        for seed in 0..20 {
            let m = warehouse_floor(30, 50, 12.0, seed).unwrap();
            let blocked_inner = (1..29)
                .flat_map(|r| (1..49).map(move |c| Cell::new(r, c)))
                .filter(|c| !m.is_free(*c))
                .count();
            assert!(blocked_inner > 30 * 50 / 5, "seed {seed}: racks missing");
            // A rack run along the columns: over four columns side by side, an aisle, two rack
            // rows, an aisle (a turned floor's racks are two columns wide instead).
            let along_cols = (1..26).any(|r| {
                (1..45).any(|c0| {
                    (c0..c0 + 4).all(|c| {
                        let free = |rr: usize| m.is_free(Cell::new(rr, c));
                        free(r) && !free(r + 1) && !free(r + 2) && free(r + 3)
                    })
                })
            });
            turned[usize::from(!along_cols)] = true;
        }
        assert_eq!(turned, [true, true]);
    }

    #[test]
    fn a_floor_smaller_than_nine_cells_is_refused() {
        let err = BuildingLayout::Hall.generate(8, 40, 12.0, 1).unwrap_err();
        assert!(err.to_string().contains("8 x 40"), "{err}");
        assert!(warehouse_floor(40, 5, 12.0, 1).is_err());
    }
}
