//! Seeded map generators and region placement.

use rand::Rng;
use rand::SeedableRng;
use rand::seq::{IndexedRandom, SliceRandom};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::MazeError;
use crate::grid::{Cell, CellRect, Maze, Region};

/// Region names that STL text can use: the letters, less the operators `F`, `G`, `R`, `U`.
pub const REGION_LETTERS: &[char] = &[
    'A', 'B', 'C', 'D', 'E', 'H', 'I', 'J', 'K', 'L', 'M', 'N', 'O', 'P', 'Q', 'S', 'T', 'V', 'W',
    'X', 'Y', 'Z',
];

/// The paper's map sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MapPreset {
    /// 5 x 5, "U" scale: a perfect maze over 2 x 2 rooms is a U.
    U5,
    /// 7 x 7, "M" scale.
    M7,
    /// 9 x 9, "L" scale.
    L9,
}

impl MapPreset {
    /// All presets, smallest first.
    pub const ALL: [MapPreset; 3] = [MapPreset::U5, MapPreset::M7, MapPreset::L9];

    /// Side length in cells.
    pub fn size(self) -> usize {
        match self {
            MapPreset::U5 => 5,
            MapPreset::M7 => 7,
            MapPreset::L9 => 9,
        }
    }

    /// The paper's scale letter: U, M or L.
    pub fn scale(self) -> &'static str {
        match self {
            MapPreset::U5 => "U",
            MapPreset::M7 => "M",
            MapPreset::L9 => "L",
        }
    }

    /// A braided maze of this size (a quarter of the remaining inner walls opened), cell size
    /// 12 m, as the paper uses.
    pub fn generate(self, seed: u64) -> Result<Maze, MazeError> {
        let n = self.size();
        perfect_maze(n, n, 12.0, 0.25, seed)
    }
}

/// A maze on a grid with a wall border: rooms at odd (row, col), carved by a seeded recursive
/// backtracker (a perfect maze: one route between any two rooms); then each inner wall between
/// two rooms that is still standing opens with probability `braid`, so several routes exist.
///
/// ```
/// let m = stl_maze::perfect_maze(9, 9, 12.0, 0.0, 7).unwrap();
/// assert!(m.free_space_connected());
/// assert_eq!(m, stl_maze::perfect_maze(9, 9, 12.0, 0.0, 7).unwrap());
/// ```
pub fn perfect_maze(
    rows: usize,
    cols: usize,
    cell_size: f64,
    braid: f64,
    seed: u64,
) -> Result<Maze, MazeError> {
    if rows < 3 || cols < 3 {
        return Err(MazeError::Generator(format!(
            "a maze needs at least 3 x 3 cells, got {rows} x {cols}"
        )));
    }
    if !(0.0..=1.0).contains(&braid) {
        return Err(MazeError::Generator(format!(
            "braid share must lie in [0, 1], got {braid}"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut maze = Maze::new(rows, cols, cell_size, vec![true; rows * cols])?;
    let (room_rows, room_cols) = ((rows - 1) / 2, (cols - 1) / 2);
    let room = |r: usize, c: usize| Cell::new(2 * r + 1, 2 * c + 1);
    let mut seen = vec![false; room_rows * room_cols];
    let mut stack = vec![(0usize, 0usize)];
    seen[0] = true;
    maze.set_obstacle(room(0, 0), false)?;
    while let Some(&(r, c)) = stack.last() {
        let mut next: Vec<(usize, usize)> = Vec::with_capacity(4);
        if r > 0 {
            next.push((r - 1, c));
        }
        if r + 1 < room_rows {
            next.push((r + 1, c));
        }
        if c > 0 {
            next.push((r, c - 1));
        }
        if c + 1 < room_cols {
            next.push((r, c + 1));
        }
        next.retain(|(nr, nc)| !seen[nr * room_cols + nc]);
        match next.choose(&mut rng) {
            Some(&(nr, nc)) => {
                seen[nr * room_cols + nc] = true;
                let wall = Cell::new(r + nr + 1, c + nc + 1);
                maze.set_obstacle(wall, false)?;
                maze.set_obstacle(room(nr, nc), false)?;
                stack.push((nr, nc));
            }
            None => {
                stack.pop();
            }
        }
    }
    if braid > 0.0 {
        for i in 1..rows - 1 {
            for j in 1..cols - 1 {
                let between_rows = i % 2 == 0 && j % 2 == 1 && i + 1 < 2 * room_rows + 1;
                let between_cols = i % 2 == 1 && j % 2 == 0 && j + 1 < 2 * room_cols + 1;
                let c = Cell::new(i, j);
                if (between_rows || between_cols) && maze.is_obstacle(c) && rng.random_bool(braid) {
                    maze.set_obstacle(c, false)?;
                }
            }
        }
    }
    Ok(maze)
}

/// Rooms with doors: a border wall and walls every `room + 1` cells cut the map into square
/// rooms of `room x room` free cells; every wall between two neighbouring rooms gets one door
/// (a free cell) at a seeded position, and each further door of a wall opens with probability
/// `extra` (so there is a loop or a shortcut now and then). A family unlike the braided mazes
/// and obstacle fields of the training data: wide rooms, one-cell doorways.
///
/// ```
/// let m = stl_maze::rooms_with_doors(3, 3, 3, 12.0, 0.0, 5).unwrap();
/// assert_eq!((m.rows(), m.cols()), (13, 13));
/// assert!(m.free_space_connected());
/// // 9 rooms of 9 cells and 12 doors.
/// assert_eq!(m.free_cells().count(), 9 * 9 + 12);
/// ```
pub fn rooms_with_doors(
    room_rows: usize,
    room_cols: usize,
    room: usize,
    cell_size: f64,
    extra: f64,
    seed: u64,
) -> Result<Maze, MazeError> {
    if room_rows == 0 || room_cols == 0 || room == 0 {
        return Err(MazeError::Generator(format!(
            "rooms need at least one row, one column and one cell, got {room_rows} x {room_cols} of {room}"
        )));
    }
    if !(0.0..=1.0).contains(&extra) {
        return Err(MazeError::Generator(format!(
            "extra door share must lie in [0, 1], got {extra}"
        )));
    }
    let (rows, cols) = (room_rows * (room + 1) + 1, room_cols * (room + 1) + 1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blocked = (0..rows * cols)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            r % (room + 1) == 0 || c % (room + 1) == 0
        })
        .collect();
    let mut maze = Maze::new(rows, cols, cell_size, blocked)?;
    let step = room + 1;
    for rr in 0..room_rows {
        for rc in 0..room_cols {
            // The wall below room (rr, rc) and the one to its right.
            if rr + 1 < room_rows {
                let wall_row = (rr + 1) * step;
                let first = rng.random_range(0..room);
                for k in 0..room {
                    if k == first || (extra > 0.0 && rng.random_bool(extra)) {
                        maze.set_obstacle(Cell::new(wall_row, rc * step + 1 + k), false)?;
                    }
                }
            }
            if rc + 1 < room_cols {
                let wall_col = (rc + 1) * step;
                let first = rng.random_range(0..room);
                for k in 0..room {
                    if k == first || (extra > 0.0 && rng.random_bool(extra)) {
                        maze.set_obstacle(Cell::new(rr * step + 1 + k, wall_col), false)?;
                    }
                }
            }
        }
    }
    Ok(maze)
}

/// A warehouse floor of `rows` x `cols` cells: a wall round the edge, and inside it racks two
/// cells deep and `rack` cells long, with one-cell aisles between the racks' rows and a cross
/// aisle after every rack (and along every edge). Free space is connected; no randomness.
///
/// ```
/// let m = stl_maze::warehouse(11, 14, 4, 12.0).unwrap();
/// assert!(m.free_space_connected());
/// // Row 1 is an aisle, rows 2 and 3 racks broken by cross aisles at columns 1, 6 and 11.
/// assert!(m.is_free(stl_maze::Cell::new(1, 3)));
/// assert!(!m.is_free(stl_maze::Cell::new(2, 3)));
/// assert!(m.is_free(stl_maze::Cell::new(2, 6)));
/// ```
pub fn warehouse(rows: usize, cols: usize, rack: usize, cell_size: f64) -> Result<Maze, MazeError> {
    if rows < 5 || cols < rack + 3 || rack == 0 {
        return Err(MazeError::Generator(format!(
            "a warehouse of racks {rack} long needs at least 5 rows and {} columns, got {rows} x {cols}",
            rack + 3
        )));
    }
    let blocked = (0..rows * cols)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            if r == 0 || c == 0 || r == rows - 1 || c == cols - 1 {
                return true;
            }
            // Aisles on rows 1, 4, 7, ... and the last inner row; cross aisles on columns 1,
            // rack + 2, 2 rack + 3, ... and the last inner column.
            let aisle_row = (r - 1).is_multiple_of(3) || r == rows - 2;
            let cross = (c - 1).is_multiple_of(rack + 1) || c == cols - 2;
            !(aisle_row || cross)
        })
        .collect();
    Maze::new(rows, cols, cell_size, blocked)
}

/// A grid whose cells are obstacles with probability `density`, with every free cell outside
/// the largest connected free component filled in, so free space is connected.
pub fn random_obstacles(
    rows: usize,
    cols: usize,
    cell_size: f64,
    density: f64,
    seed: u64,
) -> Result<Maze, MazeError> {
    if !(0.0..1.0).contains(&density) {
        return Err(MazeError::Generator(format!(
            "obstacle density must lie in [0, 1), got {density}"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blocked = (0..rows * cols).map(|_| rng.random_bool(density)).collect();
    let mut maze = Maze::new(rows, cols, cell_size, blocked)?;
    // Keep the largest component.
    let mut best: Option<(usize, Cell)> = None;
    let mut assigned = vec![false; rows * cols];
    for c in maze.free_cells().collect::<Vec<_>>() {
        if assigned[maze.index(c)] {
            continue;
        }
        let r = maze.bfs(c)?;
        for d in maze.cells() {
            if r.distance(d).is_some() {
                assigned[maze.index(d)] = true;
            }
        }
        let n = r.reachable_count();
        if best.is_none_or(|(m, _)| n > m) {
            best = Some((n, c));
        }
    }
    let Some((_, seed_cell)) = best else {
        return Err(MazeError::Generator("no free cell was drawn".into()));
    };
    let keep = maze.bfs(seed_cell)?;
    for c in maze.cells().collect::<Vec<_>>() {
        if maze.is_free(c) && keep.distance(c).is_none() {
            maze.set_obstacle(c, true)?;
        }
    }
    Ok(maze)
}

/// Places `k` single-cell regions named `A`, `B`, ... ([`REGION_LETTERS`]) on distinct free
/// cells that are pairwise at least `min_separation` BFS steps apart and not in `exclude`.
/// Existing regions are kept; new names skip the ones in use.
pub fn place_regions(
    maze: &mut Maze,
    k: usize,
    min_separation: u32,
    exclude: &[Cell],
    seed: u64,
) -> Result<Vec<String>, MazeError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut names = REGION_LETTERS
        .iter()
        .map(|c| c.to_string())
        .filter(|n| maze.region(n).is_none())
        .collect::<Vec<_>>()
        .into_iter();
    let mut free: Vec<Cell> = maze
        .free_cells()
        .filter(|c| !exclude.contains(c) && maze.region_at(*c).is_none())
        .collect();
    const ATTEMPTS: usize = 64;
    for _ in 0..ATTEMPTS {
        free.shuffle(&mut rng);
        let mut chosen: Vec<Cell> = Vec::with_capacity(k);
        for &c in &free {
            if chosen.len() == k {
                break;
            }
            let r = maze.bfs(c)?;
            let far = chosen
                .iter()
                .all(|o| r.distance(*o).is_some_and(|d| d >= min_separation));
            if far {
                chosen.push(c);
            }
        }
        if chosen.len() == k {
            let mut placed = Vec::with_capacity(k);
            for c in chosen {
                let name = names
                    .next()
                    .ok_or_else(|| MazeError::Generator("ran out of region letters".into()))?;
                maze.add_region(Region {
                    name: name.clone(),
                    label: format!("goal {name}"),
                    rect: CellRect::single(c),
                })?;
                placed.push(name);
            }
            return Ok(placed);
        }
    }
    Err(MazeError::Generator(format!(
        "could not place {k} regions {min_separation} steps apart on {} free cells",
        free.len()
    )))
}
