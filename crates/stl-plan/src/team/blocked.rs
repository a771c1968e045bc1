//! The steps at which each cell's centre is too close to a reserved robot, as intervals: what a
//! space-time search asks of a cell in one look-up instead of a scan of every reserved robot.

use stl_maze::Maze;

use super::reservations::Reservations;

/// For every cell of a map, the steps at which a robot standing at its centre would come
/// closer than [`Reservations::keep`] to some reserved robot (slack included), as sorted,
/// disjoint, inclusive intervals; an interval ending at `usize::MAX` lasts for ever.
///
/// The verdict for a centre at a step is the same as [`Reservations::clear_at`]'s.
#[derive(Clone, Debug)]
pub(crate) struct BlockedSteps {
    per_cell: Vec<Vec<(usize, usize)>>,
}

/// Adds the inclusive run `[lo, hi]` to `runs`, merged into the last run when it overlaps or
/// touches it: runs added in order of their starts stay sorted and disjoint.
pub(crate) fn add_run(runs: &mut Vec<(usize, usize)>, lo: usize, hi: usize) {
    match runs.last_mut() {
        Some(last) if last.0 <= lo && lo <= last.1.saturating_add(1) => last.1 = last.1.max(hi),
        _ => runs.push((lo, hi)),
    }
}

impl BlockedSteps {
    /// The blocked steps of every cell of `maze` under `reservations`.
    pub(crate) fn new(maze: &Maze, reservations: &Reservations) -> Self {
        let (rows, cols, size) = (maze.rows(), maze.cols(), maze.cell_size());
        let keep = reservations.keep();
        let slack = reservations.slack();
        let mut per_cell: Vec<Vec<(usize, usize)>> = vec![Vec::new(); rows * cols];
        let mut block = |p: [f64; 2], lo: usize, hi: usize| {
            // Cell centres lie at (k + 0.5) * size: those within `keep` of `p`.
            let span = |x: f64, n: usize| {
                let a = ((x - keep) / size - 0.5).ceil().max(0.0) as usize;
                let b = ((x + keep) / size - 0.5).floor();
                (b >= 0.0).then(|| (a, (b as usize).min(n.saturating_sub(1))))
            };
            let (Some((r0, r1)), Some((c0, c1))) = (span(p[1], rows), span(p[0], cols)) else {
                return;
            };
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let (dx, dy) = (
                        (c as f64 + 0.5) * size - p[0],
                        (r as f64 + 0.5) * size - p[1],
                    );
                    if dx * dx + dy * dy >= keep * keep {
                        continue;
                    }
                    add_run(&mut per_cell[r * cols + c], lo, hi);
                }
            }
        };
        for (points, until) in reservations.tracks() {
            let last = points.len() - 1;
            match until {
                // Standing at one point until `u`.
                Some(u) => block(points[0], 0, u.saturating_add(slack)),
                None => {
                    // One call per run of steps at the same point: a robot that stands still
                    // (waiting, parked) blocks the same cells throughout.
                    let mut s = 0;
                    while s <= last {
                        let p = points[s];
                        let mut e = s;
                        while e < last && points[e + 1] == p {
                            e += 1;
                        }
                        let hi = if e == last { usize::MAX } else { e + slack };
                        block(p, s.saturating_sub(slack), hi);
                        s = e + 1;
                    }
                }
            }
        }
        for (rect, steps) in reservations.occupied() {
            for c in rect.cells() {
                if c.row < rows && c.col < cols {
                    per_cell[c.row * cols + c.col].extend_from_slice(steps);
                }
            }
        }
        for cell in &mut per_cell {
            cell.sort_unstable();
            let mut merged: Vec<(usize, usize)> = Vec::with_capacity(cell.len());
            for &(lo, hi) in cell.iter() {
                add_run(&mut merged, lo, hi);
            }
            *cell = merged;
        }
        BlockedSteps { per_cell }
    }

    /// The blocked interval of cell `index` that contains `step`, or the first one after it.
    fn at_or_after(&self, index: usize, step: usize) -> Option<(usize, usize)> {
        let cell = &self.per_cell[index];
        let k = cell.partition_point(|&(_, hi)| hi < step);
        cell.get(k).copied()
    }

    /// Whether the centre of cell `index` is clear at `step`.
    pub(crate) fn clear(&self, index: usize, step: usize) -> bool {
        self.at_or_after(index, step)
            .is_none_or(|(lo, _)| lo > step)
    }

    /// The first step from `step` on at which the centre of cell `index` is clear; `None` when
    /// it is blocked from `step` for ever.
    pub(crate) fn next_clear(&self, index: usize, step: usize) -> Option<usize> {
        match self.at_or_after(index, step) {
            Some((lo, hi)) if lo <= step => hi.checked_add(1),
            _ => Some(step),
        }
    }

    /// The step after the first blocked run that ends at or after `step`; `None` when that run
    /// lasts for ever or there is none.
    pub(crate) fn after_block(&self, index: usize, step: usize) -> Option<usize> {
        self.at_or_after(index, step)?.1.checked_add(1)
    }

    /// The last step of the clear run that contains `step` (`usize::MAX`: clear for ever);
    /// `None` when the centre is blocked at `step`.
    pub(crate) fn clear_until(&self, index: usize, step: usize) -> Option<usize> {
        match self.at_or_after(index, step) {
            Some((lo, _)) if lo <= step => None,
            Some((lo, _)) => Some(lo - 1),
            None => Some(usize::MAX),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every cell's verdict at every step matches the reservations' own.
    #[test]
    fn agrees_with_clear_at() {
        let maze = Maze::from_text("......\n......\n......", 12.0).unwrap();
        let mut r = Reservations::new(13.0, 1);
        r.reserve(0, (0..20).map(|s| [6.0 + 3.0 * s as f64, 18.0]).collect());
        r.reserve_until(1, [66.0, 6.0], 7);
        let b = BlockedSteps::new(&maze, &r);
        for c in maze.cells() {
            for s in 0..40 {
                let i = c.row * maze.cols() + c.col;
                assert_eq!(b.clear(i, s), r.clear_at(maze.centre_of(c), s), "{c:?} {s}");
            }
        }
    }

    /// Hand-worked intervals for one cell: a robot passes its centre around step 3, another
    /// stands beside it until step 10.
    #[test]
    fn intervals_by_hand() {
        let maze = Maze::from_text("...", 12.0).unwrap();
        let mut r = Reservations::new(5.0, 1);
        // At (18, 6), the centre of cell 1, at step 3 only; far away otherwise.
        let mut pass = vec![[100.0, 100.0]; 10];
        pass[3] = [18.0, 6.0];
        r.reserve(0, pass);
        r.reserve_until(1, [20.0, 6.0], 10);
        let b = BlockedSteps::new(&maze, &r);
        let i = 1;
        // Steps 2..=4 from the pass, 0..=11 from the one standing: one run 0..=11.
        assert_eq!(b.clear_until(i, 12), Some(usize::MAX));
        assert_eq!(b.next_clear(i, 0), Some(12));
        assert!(!b.clear(i, 11));
        assert!(b.clear(i, 12));
        // Cell 0's centre (6, 6) is 14 m from (20, 6): never blocked.
        assert_eq!(b.clear_until(0, 0), Some(usize::MAX));
    }
}
