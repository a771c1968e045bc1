//! # stl-verify
//!
//! An independent judge for stl-zero's tests: whether executed points meet a formula on a map,
//! read from the definitions alone. It shares nothing with the planner's monitor, trajectory
//! signal or scoring: Boolean semantics of the original formula, regions by cell, walls by
//! sampled segments, and for a changing map the map in force at each step.
//!
//! ```
//! use stl_maze::Maze;
//! use stl_verify::{Maps, judge};
//! let maze = Maze::from_text("#####\n#A..#\n#####", 12.0).unwrap();
//! let f = stl_core::parse("F[0,2] in(A) & G[0,2] speed <= 12").unwrap();
//! let v = judge(&f, &Maps::fixed(&maze), &[[42.0, 18.0], [30.0, 18.0], [18.0, 18.0]]).unwrap();
//! assert!(v.met() && v.satisfied && v.collision.is_none());
//! // Through the wall above: a collision in the first step.
//! let v = judge(&f, &Maps::fixed(&maze), &[[42.0, 18.0], [42.0, 40.0], [18.0, 18.0]]).unwrap();
//! assert_eq!(v.collision, Some(0));
//! ```

#![warn(missing_docs)]

use stl_core::{Atom, Cmp, Formula, Interval, LinearPredicate};
use stl_maze::{Cell, MapChange, Maze, MazeError};
use thiserror::Error;

/// Why a run cannot be judged.
#[derive(Debug, Error, PartialEq)]
pub enum VerifyError {
    /// The formula looks past the last point.
    #[error("the formula needs {needed} points, the run has {got}")]
    TooShort {
        /// Points needed: horizon + 1.
        needed: usize,
        /// Points given.
        got: usize,
    },
    /// A region the map in force does not have.
    #[error("no region `{region}` at step {step}")]
    UnknownRegion {
        /// The region.
        region: String,
        /// The step.
        step: usize,
    },
    /// A linear predicate over a column this judge does not know.
    #[error("no column `{0}` (x, y, vx, vy, speed, clearance)")]
    UnknownColumn(String),
    /// A map change that does not apply.
    #[error("map change at step {step}: {source}")]
    Change {
        /// Its step.
        step: usize,
        /// Why.
        source: MazeError,
    },
}

/// The maps of a run: the initial one, and each change from the step it was applied at.
#[derive(Clone, Debug)]
pub struct Maps {
    /// `(step, map)`, by step, the first at step 0.
    pieces: Vec<(usize, Maze)>,
}

impl Maps {
    /// One map for the whole run.
    pub fn fixed(maze: &Maze) -> Self {
        Maps {
            pieces: vec![(0, maze.clone())],
        }
    }

    /// The initial map with `changes` applied to clones at their steps (in step order; the
    /// steps a simulation reports, not the ones it was asked for).
    pub fn changing(initial: &Maze, changes: &[(usize, MapChange)]) -> Result<Self, VerifyError> {
        let mut pieces = vec![(0, initial.clone())];
        for (step, change) in changes {
            let mut next = pieces.last().expect("the initial map").1.clone();
            next.apply(change).map_err(|source| VerifyError::Change {
                step: *step,
                source,
            })?;
            pieces.push((*step, next));
        }
        Ok(Maps { pieces })
    }

    /// The map in force at `step`: the last change at or before it.
    pub fn at(&self, step: usize) -> &Maze {
        let mut map = &self.pieces[0].1;
        for (s, m) in &self.pieces {
            if *s <= step {
                map = m;
            }
        }
        map
    }

    /// The map before any change.
    pub fn initial(&self) -> &Maze {
        &self.pieces[0].1
    }
}

/// What the judge found.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// Whether the formula holds at step 0.
    pub satisfied: bool,
    /// The first step `k` whose motion to `k + 1` touches a wall of the map in force at `k + 1`.
    pub collision: Option<usize>,
    /// Steps at which the point lies in a cell free at the start and blocked by a change then.
    pub blocked_steps: Vec<usize>,
}

impl Verdict {
    /// Satisfied and collision-free: the specification is met.
    pub fn met(&self) -> bool {
        self.satisfied && self.collision.is_none()
    }
}

/// Judges `points` (one per step) against `formula` on `maps`.
pub fn judge(formula: &Formula, maps: &Maps, points: &[[f64; 2]]) -> Result<Verdict, VerifyError> {
    let needed = formula.horizon() + 1;
    if points.len() < needed {
        return Err(VerifyError::TooShort {
            needed,
            got: points.len(),
        });
    }
    let run = Run { maps, points };
    let satisfied = run.holds(formula, 0)?;
    let collision = (1..points.len())
        .find(|&k| !segment_clear(maps.at(k), points[k - 1], points[k]))
        .map(|k| k - 1);
    let blocked_steps = (0..points.len())
        .filter(|&k| {
            let cell = maps.initial().cell_of(points[k]);
            cell.is_some_and(|c| maps.initial().is_free(c) && maps.at(k).is_obstacle(c))
        })
        .collect();
    Ok(Verdict {
        satisfied,
        collision,
        blocked_steps,
    })
}

/// Whether the segment from `a` to `b`, sampled every twentieth of a cell (both ends
/// included), stays in free cells of `maze`.
pub fn segment_clear(maze: &Maze, a: [f64; 2], b: [f64; 2]) -> bool {
    let length = (b[0] - a[0]).hypot(b[1] - a[1]);
    let samples = ((length / (maze.cell_size() / 20.0)).ceil() as usize).max(1);
    (0..=samples).all(|i| {
        let u = i as f64 / samples as f64;
        let p = [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
        maze.cell_of(p).is_some_and(|c| maze.is_free(c))
    })
}

/// The distance from `p` to the nearest obstacle cell (a closed square) or the map's border,
/// by brute force.
pub fn clearance(maze: &Maze, p: [f64; 2]) -> f64 {
    let [w, h] = maze.extent();
    let border = p[0].min(w - p[0]).min(p[1]).min(h - p[1]).max(0.0);
    let s = maze.cell_size();
    let mut best = border;
    for i in 0..maze.rows() {
        for j in 0..maze.cols() {
            if maze.is_obstacle(Cell::new(i, j)) {
                let dx = (j as f64 * s - p[0])
                    .max(p[0] - (j + 1) as f64 * s)
                    .max(0.0);
                let dy = (i as f64 * s - p[1])
                    .max(p[1] - (i + 1) as f64 * s)
                    .max(0.0);
                best = best.min(dx.hypot(dy));
            }
        }
    }
    best
}

/// The steps of `[t - b, t - a]` at or after 0.
fn past(i: &Interval, t: usize) -> std::ops::RangeInclusive<usize> {
    match t.checked_sub(i.start()) {
        Some(hi) => t.saturating_sub(i.end())..=hi,
        #[allow(clippy::reversed_empty_ranges)]
        None => 1..=0,
    }
}

struct Run<'a> {
    maps: &'a Maps,
    points: &'a [[f64; 2]],
}

impl Run<'_> {
    fn holds(&self, f: &Formula, t: usize) -> Result<bool, VerifyError> {
        let window = |i: &Interval| (t + i.start())..=(t + i.end());
        Ok(match f {
            Formula::True => true,
            Formula::False => false,
            Formula::Atom(a) => self.atom(a, t)?,
            Formula::Not(g) => !self.holds(g, t)?,
            Formula::And(l, r) => self.holds(l, t)? && self.holds(r, t)?,
            Formula::Or(l, r) => self.holds(l, t)? || self.holds(r, t)?,
            Formula::Implies(l, r) => !self.holds(l, t)? || self.holds(r, t)?,
            Formula::Eventually(i, g) => {
                let mut any = false;
                for s in window(i) {
                    any = any || self.holds(g, s)?;
                }
                any
            }
            Formula::Always(i, g) => {
                let mut all = true;
                for s in window(i) {
                    all = all && self.holds(g, s)?;
                }
                all
            }
            Formula::Until(i, l, r) => {
                self.until(i, t, &|s| self.holds(l, s), &|s| self.holds(r, s))?
            }
            // l R r = !(!l U !r)
            Formula::Release(i, l, r) => !self.until(i, t, &|s| Ok(!self.holds(l, s)?), &|s| {
                Ok(!self.holds(r, s)?)
            })?,
            // rtamt's past: the steps of [t-b, t-a] that exist.
            Formula::Once(i, g) => {
                let mut any = false;
                for s in past(i, t) {
                    any = any || self.holds(g, s)?;
                }
                any
            }
            Formula::Historically(i, g) => {
                let mut all = true;
                for s in past(i, t) {
                    all = all && self.holds(g, s)?;
                }
                all
            }
            Formula::Since(i, l, r) => {
                let mut any = false;
                for s in past(i, t) {
                    if any {
                        break;
                    }
                    let mut held = self.holds(r, s)?;
                    for u in s + 1..=t {
                        held = held && self.holds(l, u)?;
                    }
                    any = held;
                }
                any
            }
            // Unbounded: to the last point.
            Formula::AlwaysUnbounded(g) => {
                let mut all = true;
                for s in t..self.points.len() {
                    all = all && self.holds(g, s)?;
                }
                all
            }
            Formula::EventuallyUnbounded(g) => {
                let mut any = false;
                for s in t..self.points.len() {
                    any = any || self.holds(g, s)?;
                }
                any
            }
        })
    }

    /// The paper's until: some `t'` in `[t+a, t+b]` where `r` holds and `l` holds on
    /// `[t+a, t']`.
    fn until(
        &self,
        i: &Interval,
        t: usize,
        l: &dyn Fn(usize) -> Result<bool, VerifyError>,
        r: &dyn Fn(usize) -> Result<bool, VerifyError>,
    ) -> Result<bool, VerifyError> {
        for end in (t + i.start())..=(t + i.end()) {
            if !l(end)? {
                // `l` fails at `end`: no later `t'` has `l` on `[t+a, t']`.
                return Ok(false);
            }
            if r(end)? {
                return Ok(true);
            }
        }
        Ok(false)
    }

    fn atom(&self, a: &Atom, t: usize) -> Result<bool, VerifyError> {
        match a {
            Atom::Region(r) if r.label().is_some() => {
                // A label: inside any region that carries it on the map in force.
                let maze = self.maps.at(t);
                let inside = maze.cell_of(self.points[t]).is_some_and(|c| {
                    maze.regions()
                        .iter()
                        .any(|g| Some(g.label.as_str()) == r.label() && g.rect.contains(c))
                });
                Ok(inside == r.inside)
            }
            Atom::Abs(p) => {
                let mut e = p.offset;
                for term in &p.terms {
                    e += term.coeff * self.column(&term.var, t)?;
                }
                let m = e.abs();
                Ok(match p.cmp {
                    Cmp::Gt => m > p.rhs,
                    Cmp::Ge => m >= p.rhs,
                    Cmp::Lt => m < p.rhs,
                    Cmp::Le => m <= p.rhs,
                })
            }
            Atom::Region(r) => {
                let maze = self.maps.at(t);
                let region = maze
                    .region(&r.region)
                    .ok_or_else(|| VerifyError::UnknownRegion {
                        region: r.region.clone(),
                        step: t,
                    })?;
                let inside = maze
                    .cell_of(self.points[t])
                    .is_some_and(|c| region.rect.contains(c));
                Ok(inside == r.inside)
            }
            Atom::Linear(p) => self.linear(p, t),
        }
    }

    fn linear(&self, p: &LinearPredicate, t: usize) -> Result<bool, VerifyError> {
        let mut lhs = 0.0;
        for term in &p.terms {
            lhs += term.coeff * self.column(&term.var, t)?;
        }
        Ok(match p.cmp {
            Cmp::Gt => lhs > p.rhs,
            Cmp::Ge => lhs >= p.rhs,
            Cmp::Lt => lhs < p.rhs,
            Cmp::Le => lhs <= p.rhs,
        })
    }

    /// The value of column `name` at step `t`.
    fn column(&self, name: &str, t: usize) -> Result<f64, VerifyError> {
        let pts = self.points;
        let last = pts.len() - 1;
        // Central differences, one-sided at the ends (a single point stands still).
        let (a, b) = (t.saturating_sub(1), (t + 1).min(last));
        let span = (b - a).max(1) as f64;
        let v = [
            (pts[b][0] - pts[a][0]) / span,
            (pts[b][1] - pts[a][1]) / span,
        ];
        Ok(match name {
            "x" => pts[t][0],
            "y" => pts[t][1],
            "vx" => v[0],
            "vy" => v[1],
            "speed" => v[0].hypot(v[1]),
            "clearance" => clearance(self.maps.at(t), pts[t]),
            other => return Err(VerifyError::UnknownColumn(other.to_string())),
        })
    }
}
