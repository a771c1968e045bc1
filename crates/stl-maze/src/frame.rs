//! Where a planning grid lies in map coordinates.

use serde::{Deserialize, Serialize};
use stl_core::{AbsPredicate, Atom, Formula, LinearPredicate, Term};

use crate::error::MazeError;

/// The placement of a [`crate::Maze`] in map coordinates (metres, as the user's other tools
/// see them): `local = (map - origin) * scale`. `origin` is the map position of the corner of
/// cell `(0, 0)`; `scale` says how many of the planner's metres make one map metre (a real
/// map's 1 m cells planned as the planner's 12 m cells have scale 12). The planner works in the
/// grid's frame; positions, formulas, robustness and trajectories cross between the two here.
///
/// ```
/// use stl_maze::MapFrame;
/// let frame = MapFrame::new([-10.0, 5.0]).unwrap();
/// assert_eq!(frame.to_local([-4.0, 7.5]), [6.0, 2.5]);
/// assert_eq!(frame.to_world([6.0, 2.5]), [-4.0, 7.5]);
/// let f = stl_core::parse("G[0,9] x > -8").unwrap();
/// assert_eq!(frame.localise(&f).to_string(), "G[0,9] x > 2");
/// assert_eq!(frame.globalise(&frame.localise(&f)), f);
///
/// // 1 m map cells planned as 12 m cells: positions and thresholds grow twelvefold.
/// let frame = MapFrame::with_scale([-10.0, 5.0], 12.0).unwrap();
/// assert_eq!(frame.to_local([-9.0, 5.5]), [12.0, 6.0]);
/// assert_eq!(frame.localise(&f).to_string(), "G[0,9] x > 24");
/// assert_eq!(frame.to_world_distance(6.0), 0.5);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapFrame {
    origin: [f64; 2],
    scale: f64,
}

impl Default for MapFrame {
    /// The grid's own frame: origin 0, scale 1.
    fn default() -> Self {
        MapFrame {
            origin: [0.0; 2],
            scale: 1.0,
        }
    }
}

impl MapFrame {
    /// The frame whose grid corner lies at `origin`, at scale 1; errors for a non-finite origin.
    pub fn new(origin: [f64; 2]) -> Result<Self, MazeError> {
        MapFrame::with_scale(origin, 1.0)
    }

    /// The frame whose grid corner lies at `origin`, `scale` planner metres to the map metre;
    /// errors for a non-finite origin or a scale that is not positive and finite.
    pub fn with_scale(origin: [f64; 2], scale: f64) -> Result<Self, MazeError> {
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(MazeError::BadOrigin(origin));
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(MazeError::BadCellSize(scale));
        }
        Ok(MapFrame { origin, scale })
    }

    /// Map coordinates of the grid's corner.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// Planner metres per map metre.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// A map position in the grid's frame.
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] - self.origin[0]) * self.scale,
            (p[1] - self.origin[1]) * self.scale,
        ]
    }

    /// A grid position in map coordinates.
    pub fn to_world(&self, p: [f64; 2]) -> [f64; 2] {
        [
            p[0] / self.scale + self.origin[0],
            p[1] / self.scale + self.origin[1],
        ]
    }

    /// A length of the grid's frame (a robustness, a clearance) in map metres.
    pub fn to_world_distance(&self, d: f64) -> f64 {
        d / self.scale
    }

    /// Every position of a trajectory in map coordinates.
    pub fn trajectory_to_world(&self, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
        points.iter().map(|p| self.to_world(*p)).collect()
    }

    /// A formula written in map coordinates as the planner reads it in the grid's frame: every
    /// linear predicate `sum c_v v  cmp  rhs` over the trajectory's columns (positions, speeds
    /// and clearance, all lengths) becomes `sum c_v v  cmp  scale * (rhs - c_x ox - c_y oy)`.
    /// Truth is the same at every step; robustness is `scale` times the map's. An
    /// `abs(sum c_v v + offset)  cmp  rhs` becomes `abs(sum c_v v + scale * (offset + c_x ox +
    /// c_y oy))  cmp  scale * rhs`.
    pub fn localise(&self, formula: &Formula) -> Formula {
        let s = self.scale;
        map_constants(
            formula,
            |p| s * (p.rhs - self.shift(&p.terms)),
            |p| (s * (p.offset + self.shift(&p.terms)), s * p.rhs),
        )
    }

    /// What a sum of terms over `x` and `y` adds at the grid's corner: `c_x ox + c_y oy`.
    fn shift(&self, terms: &[Term]) -> f64 {
        weight(terms, "x") * self.origin[0] + weight(terms, "y") * self.origin[1]
    }

    /// The inverse of [`MapFrame::localise`]: a formula of the grid's frame in map coordinates.
    pub fn globalise(&self, formula: &Formula) -> Formula {
        let s = self.scale;
        map_constants(
            formula,
            |p| p.rhs / s + self.shift(&p.terms),
            |p| (p.offset / s - self.shift(&p.terms), p.rhs / s),
        )
    }
}

/// The sum of the coefficients of `var` in `terms`.
fn weight(terms: &[Term], var: &str) -> f64 {
    terms.iter().filter(|t| t.var == var).map(|t| t.coeff).sum()
}

/// `formula` with the right-hand side of every linear predicate replaced by `rhs(p)` and the
/// offset and right-hand side of every `abs` predicate by `abs(p)`.
fn map_constants(
    formula: &Formula,
    rhs: impl Fn(&LinearPredicate) -> f64,
    abs: impl Fn(&AbsPredicate) -> (f64, f64),
) -> Formula {
    formula.map_atoms(&mut |a| match a {
        Atom::Linear(p) => Atom::Linear(LinearPredicate {
            terms: p.terms.clone(),
            cmp: p.cmp,
            rhs: rhs(p),
        }),
        Atom::Abs(p) => {
            let (offset, rhs) = abs(p);
            Atom::Abs(AbsPredicate {
                terms: p.terms.clone(),
                offset,
                cmp: p.cmp,
                rhs,
            })
        }
        Atom::Region(_) => a.clone(),
    })
}
