//! Collision checks: points, segments (exact grid traversal) and clearance.
//!
//! Cells are closed squares for segments: a segment that touches an obstacle cell, even only at
//! its corner or along its edge, collides. That is the conservative reading of "passes through";
//! it never lets a segment slip diagonally between two obstacles that share a corner, and the
//! exact test is never more permissive than sampling points along the segment.

use crate::grid::{Cell, Maze};

/// Slack in grid units, so that rounding never hides a touched cell.
const EPS: f64 = 1e-9;

impl Maze {
    /// Every cell whose closed square the segment `p`-`q` touches, column by column. Cells
    /// outside the grid are included (with indices as `i64`), so the caller can treat them as
    /// obstacles.
    pub fn cells_touched(&self, p: [f64; 2], q: [f64; 2]) -> Vec<(i64, i64)> {
        let s = self.cell_size();
        let (px, py, qx, qy) = (p[0] / s, p[1] / s, q[0] / s, q[1] / s);
        let (x0, x1) = (px.min(qx), px.max(qx));
        let mut out = Vec::new();
        if !(x0.is_finite() && x1.is_finite() && py.is_finite() && qy.is_finite()) {
            return out;
        }
        let j_first = (x0 - EPS).floor() as i64;
        let j_last = (x1 + EPS).floor() as i64;
        let dx = qx - px;
        let y_at = |x: f64| {
            if dx == 0.0 {
                None
            } else {
                Some(py + (x - px) * (qy - py) / dx)
            }
        };
        for j in j_first..=j_last {
            let (ylo, yhi) = {
                let a = x0.max(j as f64);
                let b = x1.min((j + 1) as f64);
                match (y_at(a), y_at(b)) {
                    (Some(ya), Some(yb)) => (ya.min(yb), ya.max(yb)),
                    _ => (py.min(qy), py.max(qy)),
                }
            };
            let i_first = (ylo - EPS).floor() as i64;
            let i_last = (yhi + EPS).floor() as i64;
            for i in i_first..=i_last {
                out.push((i, j));
            }
        }
        out
    }

    /// Whether the segment from `p` to `q` stays in free cells (closed squares, see the module
    /// docs) and inside the map.
    ///
    /// ```
    /// use stl_maze::Maze;
    /// // Obstacles at (0,1) and (1,0) share a corner with the free cells (0,0) and (1,1).
    /// let m = Maze::from_text(".#\n#.", 1.0).unwrap();
    /// assert!(!m.segment_free([0.5, 0.5], [1.5, 1.5]));
    /// let open = Maze::from_text("...\n...", 1.0).unwrap();
    /// assert!(open.segment_free([0.5, 0.5], [2.5, 1.5]));
    /// ```
    pub fn segment_free(&self, p: [f64; 2], q: [f64; 2]) -> bool {
        if !self.is_free_point(p) || !self.is_free_point(q) {
            return false;
        }
        self.cells_touched(p, q)
            .into_iter()
            .all(|(i, j)| i >= 0 && j >= 0 && self.is_free(Cell::new(i as usize, j as usize)))
    }

    /// Whether every segment of a polyline is free.
    pub fn path_free(&self, points: &[[f64; 2]]) -> bool {
        match points {
            [] => true,
            [p] => self.is_free_point(*p),
            _ => points.windows(2).all(|w| self.segment_free(w[0], w[1])),
        }
    }

    /// Index of the first segment `k` (from `points[k]` to `points[k+1]`) that collides, or of the
    /// single point when the polyline has one.
    pub fn first_collision(&self, points: &[[f64; 2]]) -> Option<usize> {
        if points.len() == 1 {
            return (!self.is_free_point(points[0])).then_some(0);
        }
        points
            .windows(2)
            .position(|w| !self.segment_free(w[0], w[1]))
    }

    /// Euclidean distance from `p` to the nearest obstacle cell or to the map's outer boundary;
    /// zero inside an obstacle or out of bounds.
    pub fn obstacle_distance(&self, p: [f64; 2]) -> f64 {
        if !self.is_free_point(p) {
            return 0.0;
        }
        let [w, h] = self.extent();
        let mut best = p[0].min(w - p[0]).min(p[1]).min(h - p[1]);
        let s = self.cell_size();
        let Some(here) = self.cell_of(p) else {
            return 0.0;
        };
        // The nearer of `best` and cell `c`'s distance. `hypot` is at least the larger of its
        // two legs and is that leg exactly when the other is 0, so it is called only for a
        // cell diagonally off that may be nearer (the same minimum, a fraction of the calls).
        let nearer = |best: f64, c: Cell| {
            let (xmin, ymin) = (c.col as f64 * s, c.row as f64 * s);
            let dx = (xmin - p[0]).max(0.0).max(p[0] - (xmin + s));
            let dy = (ymin - p[1]).max(0.0).max(p[1] - (ymin + s));
            if dx.max(dy) >= best {
                best
            } else if dx == 0.0 || dy == 0.0 {
                best.min(dx.max(dy))
            } else {
                best.min(dx.hypot(dy))
            }
        };
        // Rings of cells around p's cell, nearest first: a cell r rings out lies at least
        // (r - 1) cells away, so the search stops once that reaches the best distance found
        // (the same minimum as a scan over every obstacle, at the cost of the cells within it).
        let (rows, cols) = (self.rows() as isize, self.cols() as isize);
        let (r0, c0) = (here.row as isize, here.col as isize);
        let mut r = 1isize;
        while ((r - 1) as f64) * s < best && (r <= rows || r <= cols) {
            for dr in -r..=r {
                let row = r0 + dr;
                if row < 0 || row >= rows {
                    continue;
                }
                // The ring's cells in this row: both ends, or the whole row on its top and
                // bottom edges.
                let step = if dr.abs() == r { 1 } else { 2 * r };
                let mut dc = -r;
                while dc <= r {
                    let col = c0 + dc;
                    if col >= 0 && col < cols {
                        let c = Cell::new(row as usize, col as usize);
                        if self.is_obstacle(c) {
                            best = nearer(best, c);
                        }
                    }
                    dc += step;
                }
            }
            r += 1;
        }
        best
    }
}
