//! Robustness (quantitative) and Boolean semantics over discrete signals.
//!
//! A [`Monitor`] resolves a formula once against a region environment and then evaluates it on
//! any number of signals. Both semantics share one evaluator over a max/min lattice: robustness
//! uses real values, Boolean satisfaction the values `+1` / `-1` with the atoms compared exactly,
//! so the two agree in sign wherever the robustness is not zero.

use serde::{Deserialize, Serialize};

use crate::error::StlError;
use crate::formula::{Atom, Cmp, Formula};
use crate::regions::{Regions, Shape};
use crate::signal::Signal;
pub use crate::window::UntilSemantics;
use crate::window::{sliding_max, sliding_min, until};

/// Evaluation options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonitorOptions {
    /// Which until semantics to use; the paper's by default.
    pub until: UntilSemantics,
    /// Signal components holding the planar position that region predicates measure.
    pub position: [String; 2],
}

impl Default for MonitorOptions {
    fn default() -> Self {
        MonitorOptions {
            until: UntilSemantics::Paper,
            position: ["x".to_string(), "y".to_string()],
        }
    }
}

#[derive(Clone, Debug)]
enum Node {
    Const(bool),
    Linear {
        terms: Vec<(f64, String)>,
        cmp: Cmp,
        rhs: f64,
    },
    Region {
        shape: Shape,
        inside: bool,
    },
    Not(Box<Node>),
    And(Box<Node>, Box<Node>),
    Or(Box<Node>, Box<Node>),
    Eventually(usize, usize, Box<Node>),
    Always(usize, usize, Box<Node>),
    Until(usize, usize, Box<Node>, Box<Node>),
    Release(usize, usize, Box<Node>, Box<Node>),
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Robust,
    Boolean,
}

/// A formula resolved against a region environment, ready to evaluate.
///
/// ```
/// use stl_core::{Monitor, MonitorOptions, RegionMap, Shape, Signal, parse};
/// let mut env = RegionMap::default();
/// env.insert("A", Shape::Box { min: [2.0, -1.0], max: [4.0, 1.0] }).unwrap();
/// let m = Monitor::new(&parse("F[0,3] in(A)").unwrap(), &env, MonitorOptions::default()).unwrap();
/// let s = Signal::from_xy(&[[0.0, 0.0], [1.0, 0.0], [2.5, 0.0], [3.0, 0.0]]).unwrap();
/// assert_eq!(m.robustness(&s).unwrap(), 1.0);
/// assert!(m.satisfied(&s).unwrap());
/// ```
#[derive(Clone, Debug)]
pub struct Monitor {
    root: Node,
    horizon: usize,
    options: MonitorOptions,
}

impl Monitor {
    /// Resolves `formula`: every region must exist in `env` with a valid shape, every
    /// coefficient must be finite.
    pub fn new(
        formula: &Formula,
        env: &dyn Regions,
        options: MonitorOptions,
    ) -> Result<Self, StlError> {
        Ok(Monitor {
            root: compile(formula, env)?,
            horizon: formula.horizon(),
            options,
        })
    }

    /// The formula's horizon: a signal needs `horizon + 1` samples.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Robustness at `t = 0`.
    pub fn robustness(&self, signal: &Signal) -> Result<f64, StlError> {
        Ok(self.robustness_trace(signal)?[0])
    }

    /// Robustness at every `t` where it is defined: `t = 0 ..= len - 1 - horizon`.
    pub fn robustness_trace(&self, signal: &Signal) -> Result<Vec<f64>, StlError> {
        self.run(signal, Mode::Robust)
    }

    /// Boolean satisfaction at `t = 0`.
    pub fn satisfied(&self, signal: &Signal) -> Result<bool, StlError> {
        Ok(self.satisfaction_trace(signal)?[0])
    }

    /// Boolean satisfaction at every `t` where it is defined.
    pub fn satisfaction_trace(&self, signal: &Signal) -> Result<Vec<bool>, StlError> {
        Ok(self
            .run(signal, Mode::Boolean)?
            .into_iter()
            .map(|v| v > 0.0)
            .collect())
    }

    fn run(&self, signal: &Signal, mode: Mode) -> Result<Vec<f64>, StlError> {
        if signal.len() <= self.horizon {
            return Err(StlError::SignalTooShort {
                needed: self.horizon + 1,
                horizon: self.horizon,
                got: signal.len(),
            });
        }
        let ctx = Ctx {
            signal,
            mode,
            options: &self.options,
        };
        ctx.eval(&self.root)
    }
}

fn compile(f: &Formula, env: &dyn Regions) -> Result<Node, StlError> {
    let bx = |g: &Formula| compile(g, env).map(Box::new);
    Ok(match f {
        Formula::True => Node::Const(true),
        Formula::False => Node::Const(false),
        Formula::Atom(Atom::Linear(p)) => {
            if !(p.rhs.is_finite() && p.terms.iter().all(|t| t.coeff.is_finite())) {
                return Err(StlError::NonFinitePredicate(p.to_string()));
            }
            Node::Linear {
                terms: p.terms.iter().map(|t| (t.coeff, t.var.clone())).collect(),
                cmp: p.cmp,
                rhs: p.rhs,
            }
        }
        Formula::Atom(Atom::Region(r)) => {
            let shape = env
                .shape(&r.region)
                .ok_or_else(|| StlError::UnknownRegion(r.region.clone()))?;
            shape.validate(&r.region)?;
            Node::Region {
                shape,
                inside: r.inside,
            }
        }
        Formula::Not(g) => Node::Not(bx(g)?),
        Formula::And(l, r) => Node::And(bx(l)?, bx(r)?),
        Formula::Or(l, r) => Node::Or(bx(l)?, bx(r)?),
        Formula::Implies(l, r) => Node::Or(Box::new(Node::Not(bx(l)?)), bx(r)?),
        Formula::Eventually(i, g) => Node::Eventually(i.start(), i.end(), bx(g)?),
        Formula::Always(i, g) => Node::Always(i.start(), i.end(), bx(g)?),
        Formula::Until(i, l, r) => Node::Until(i.start(), i.end(), bx(l)?, bx(r)?),
        Formula::Release(i, l, r) => Node::Release(i.start(), i.end(), bx(l)?, bx(r)?),
    })
}

struct Ctx<'a> {
    signal: &'a Signal,
    mode: Mode,
    options: &'a MonitorOptions,
}

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { -1.0 }
}

impl Ctx<'_> {
    fn eval(&self, node: &Node) -> Result<Vec<f64>, StlError> {
        let n = self.signal.len();
        Ok(match node {
            Node::Const(b) => {
                let v = match (self.mode, b) {
                    (Mode::Robust, true) => f64::INFINITY,
                    (Mode::Robust, false) => f64::NEG_INFINITY,
                    (Mode::Boolean, b) => truth(*b),
                };
                vec![v; n]
            }
            Node::Linear { terms, cmp, rhs } => {
                let mut lhs = vec![0.0; n];
                for (coeff, var) in terms {
                    let col = self.signal.require(var)?;
                    for (acc, x) in lhs.iter_mut().zip(col) {
                        *acc += coeff * x;
                    }
                }
                // In place: one pass over the buffer the terms were summed into.
                for l in lhs.iter_mut() {
                    *l = match self.mode {
                        Mode::Robust => match cmp {
                            Cmp::Gt | Cmp::Ge => *l - rhs,
                            Cmp::Lt | Cmp::Le => rhs - *l,
                        },
                        Mode::Boolean => truth(match cmp {
                            Cmp::Gt => *l > *rhs,
                            Cmp::Ge => *l >= *rhs,
                            Cmp::Lt => *l < *rhs,
                            Cmp::Le => *l <= *rhs,
                        }),
                    };
                }
                lhs
            }
            Node::Region { shape, inside } => {
                let xs = self.signal.require(&self.options.position[0])?;
                let ys = self.signal.require(&self.options.position[1])?;
                xs.iter()
                    .zip(ys)
                    .map(|(&x, &y)| {
                        let d = shape.signed_distance([x, y]);
                        match (self.mode, inside) {
                            (Mode::Robust, true) => d,
                            (Mode::Robust, false) => -d,
                            (Mode::Boolean, true) => truth(d >= 0.0),
                            (Mode::Boolean, false) => truth(d < 0.0),
                        }
                    })
                    .collect()
            }
            Node::Not(g) => self.eval(g)?.into_iter().map(|v| -v).collect(),
            Node::And(l, r) => zip_with(self.eval(l)?, &self.eval(r)?, f64::min),
            Node::Or(l, r) => zip_with(self.eval(l)?, &self.eval(r)?, f64::max),
            Node::Eventually(a, b, g) => sliding_max(&self.eval(g)?, *a, *b),
            Node::Always(a, b, g) => sliding_min(&self.eval(g)?, *a, *b),
            Node::Until(a, b, l, r) => {
                until(&self.eval(l)?, &self.eval(r)?, *a, *b, self.options.until)
            }
            Node::Release(a, b, l, r) => {
                let nl: Vec<f64> = self.eval(l)?.into_iter().map(|v| -v).collect();
                let nr: Vec<f64> = self.eval(r)?.into_iter().map(|v| -v).collect();
                until(&nl, &nr, *a, *b, self.options.until)
                    .into_iter()
                    .map(|v| -v)
                    .collect()
            }
        })
    }
}

fn zip_with(mut a: Vec<f64>, b: &[f64], f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    a.truncate(b.len());
    for (x, y) in a.iter_mut().zip(b) {
        *x = f(*x, *y);
    }
    a
}

/// Robustness of `formula` on `signal` at `t = 0`, with default options.
///
/// ```
/// use stl_core::{NoRegions, Signal, parse, robustness};
/// let s = Signal::new(vec!["x".into()], vec![vec![0.0, 2.0, 1.0]]).unwrap();
/// assert_eq!(robustness(&parse("F[0,2] x > 1.5").unwrap(), &s, &NoRegions).unwrap(), 0.5);
/// ```
pub fn robustness(formula: &Formula, signal: &Signal, env: &dyn Regions) -> Result<f64, StlError> {
    Monitor::new(formula, env, MonitorOptions::default())?.robustness(signal)
}

/// Boolean satisfaction of `formula` on `signal` at `t = 0`, with default options.
pub fn satisfied(formula: &Formula, signal: &Signal, env: &dyn Regions) -> Result<bool, StlError> {
    Monitor::new(formula, env, MonitorOptions::default())?.satisfied(signal)
}
