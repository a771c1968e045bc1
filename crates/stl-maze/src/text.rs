//! The text form of a map: `#` obstacle, `.` free, a letter for a cell of the region of that
//! name; one line per row, row 0 (smallest `y`) first. After the grid, a blank line and then
//! one line per labelled region, `C: charger`, give regions labels (`in(@charger)` names the
//! regions labelled `charger`); a region without a line is labelled with its letter.

use std::collections::BTreeMap;

use crate::error::MazeError;
use crate::grid::{Cell, CellRect, Maze, Region};

impl Maze {
    /// Parses the text form. Each letter's cells must form a rectangle; the region's label is
    /// its letter. `F`, `G`, `R` and `U` are STL operators and cannot name regions.
    ///
    /// ```
    /// use stl_maze::Maze;
    /// let text = "#####\n#A..#\n#.#.#\n#..B#\n#####";
    /// let m = Maze::from_text(text, 12.0).unwrap();
    /// assert_eq!(m.regions().len(), 2);
    /// assert_eq!(m.to_text().unwrap(), text);
    /// assert!(Maze::from_text("##\n#", 12.0).is_err());
    /// ```
    pub fn from_text(text: &str, cell_size: f64) -> Result<Maze, MazeError> {
        let mut lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
        while lines.last().is_some_and(|l| l.trim().is_empty()) {
            lines.pop();
        }
        let grid_rows = lines
            .iter()
            .position(|l| l.trim().is_empty())
            .unwrap_or(lines.len());
        let labels = label_lines(&lines[grid_rows..], grid_rows)?;
        lines.truncate(grid_rows);
        if lines.is_empty() {
            return Err(MazeError::Empty("no rows".into()));
        }
        let cols = lines[0].chars().count();
        if cols == 0 {
            return Err(MazeError::Empty("first row has no cells".into()));
        }
        let mut blocked = Vec::with_capacity(lines.len() * cols);
        let mut letters: BTreeMap<char, Vec<Cell>> = BTreeMap::new();
        for (i, line) in lines.iter().enumerate() {
            let n = line.chars().count();
            if n != cols {
                return Err(MazeError::Ragged {
                    line: i + 1,
                    found: n,
                    expected: cols,
                });
            }
            for (j, ch) in line.chars().enumerate() {
                match ch {
                    '#' => blocked.push(true),
                    '.' => blocked.push(false),
                    c if c.is_ascii_alphabetic() => {
                        blocked.push(false);
                        letters.entry(c).or_default().push(Cell::new(i, j));
                    }
                    c => {
                        return Err(MazeError::UnknownChar {
                            ch: c,
                            line: i + 1,
                            column: j + 1,
                        });
                    }
                }
            }
        }
        let mut maze = Maze::new(lines.len(), cols, cell_size, blocked)?;
        for (letter, cells) in letters {
            let name = letter.to_string();
            let min = Cell::new(
                cells.iter().map(|c| c.row).min().unwrap_or(0),
                cells.iter().map(|c| c.col).min().unwrap_or(0),
            );
            let max = Cell::new(
                cells.iter().map(|c| c.row).max().unwrap_or(0),
                cells.iter().map(|c| c.col).max().unwrap_or(0),
            );
            let rect =
                CellRect::new(min, max).ok_or(MazeError::RegionNotRectangle(name.clone()))?;
            if rect.cells().count() != cells.len() {
                return Err(MazeError::RegionNotRectangle(name));
            }
            maze.add_region(Region {
                label: labels.get(&letter).cloned().unwrap_or_else(|| name.clone()),
                name,
                rect,
            })?;
        }
        Ok(maze)
    }

    /// Prints the text form. Errors when a region's name is not a single letter or two regions
    /// overlap, since the text form cannot show either.
    pub fn to_text(&self) -> Result<String, MazeError> {
        let mut grid: Vec<Vec<char>> = (0..self.rows())
            .map(|i| {
                (0..self.cols())
                    .map(|j| {
                        if self.is_obstacle(Cell::new(i, j)) {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect();
        for r in self.regions() {
            let mut chars = r.name.chars();
            let (Some(letter), None) = (chars.next(), chars.next()) else {
                return Err(MazeError::BadRegionName(format!(
                    "{} (the text form needs one-letter region names)",
                    r.name
                )));
            };
            for c in r.rect.cells() {
                if grid[c.row][c.col] != '.' {
                    return Err(MazeError::DuplicateRegion(format!(
                        "{} (overlaps another region at {c})",
                        r.name
                    )));
                }
                grid[c.row][c.col] = letter;
            }
        }
        let mut text = grid
            .into_iter()
            .map(|row| row.into_iter().collect::<String>())
            .collect::<Vec<_>>()
            .join("\n");
        let labelled: Vec<String> = self
            .regions()
            .iter()
            .filter(|r| r.label != r.name)
            .map(|r| format!("{}: {}", r.name, r.label))
            .collect();
        if !labelled.is_empty() {
            text.push_str("\n\n");
            text.push_str(&labelled.join("\n"));
        }
        Ok(text)
    }
}

/// The labels given after the grid, `C: charger` per line (`first` is the 0-based index of
/// the blank line before them).
fn label_lines(lines: &[&str], first: usize) -> Result<BTreeMap<char, String>, MazeError> {
    let mut labels = BTreeMap::new();
    for (k, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let bad = || MazeError::BadLabelLine {
            line: first + k + 1,
            text: line.to_string(),
        };
        let (letter, label) = line.split_once(':').ok_or_else(bad)?;
        let mut chars = letter.trim().chars();
        let (Some(letter), None) = (chars.next(), chars.next()) else {
            return Err(bad());
        };
        let label = label.trim();
        if !letter.is_ascii_alphabetic() || label.is_empty() {
            return Err(bad());
        }
        labels.insert(letter, label.to_string());
    }
    Ok(labels)
}
