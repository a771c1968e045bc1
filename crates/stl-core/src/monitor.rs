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
use crate::window::{sliding_max_into, sliding_min_into, until_into};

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
    Abs {
        terms: Vec<(f64, String)>,
        offset: f64,
        cmp: Cmp,
        rhs: f64,
    },
    Not(Box<Node>),
    And(Box<Node>, Box<Node>),
    Or(Box<Node>, Box<Node>),
    Eventually(usize, usize, Box<Node>),
    Always(usize, usize, Box<Node>),
    Until(usize, usize, Box<Node>, Box<Node>),
    Release(usize, usize, Box<Node>, Box<Node>),
    Once(usize, usize, Box<Node>),
    Historically(usize, usize, Box<Node>),
    Since(usize, usize, Box<Node>, Box<Node>),
    AlwaysUnbounded(Box<Node>),
    EventuallyUnbounded(Box<Node>),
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
        let mut ws = Workspace::default();
        self.run(signal, Mode::Robust, &mut ws)
    }

    /// [`Monitor::robustness_trace`] with the buffers of `ws`: the trace lives in the workspace
    /// until its next use, and nothing is allocated once it has grown to the signal.
    pub fn robustness_trace_with<'w>(
        &self,
        signal: &Signal,
        ws: &'w mut Workspace,
    ) -> Result<&'w [f64], StlError> {
        let trace = self.run(signal, Mode::Robust, ws)?;
        let old = std::mem::replace(&mut ws.out, trace);
        ws.give(old);
        Ok(&ws.out)
    }

    /// Robustness at `t = 0` of each signal, sharing one workspace: the batch form for many
    /// candidate trajectories checked against one formula.
    pub fn robustness_batch(&self, signals: &[Signal]) -> Result<Vec<f64>, StlError> {
        let mut ws = Workspace::default();
        signals
            .iter()
            .map(|s| Ok(self.robustness_trace_with(s, &mut ws)?[0]))
            .collect()
    }

    /// Boolean satisfaction at `t = 0`.
    pub fn satisfied(&self, signal: &Signal) -> Result<bool, StlError> {
        Ok(self.satisfaction_trace(signal)?[0])
    }

    /// Boolean satisfaction at every `t` where it is defined.
    pub fn satisfaction_trace(&self, signal: &Signal) -> Result<Vec<bool>, StlError> {
        let mut ws = Workspace::default();
        Ok(self
            .run(signal, Mode::Boolean, &mut ws)?
            .into_iter()
            .map(|v| v > 0.0)
            .collect())
    }

    fn run(&self, signal: &Signal, mode: Mode, ws: &mut Workspace) -> Result<Vec<f64>, StlError> {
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
        ctx.eval(&self.root, ws)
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
        Formula::Atom(Atom::Region(r)) if r.label().is_some() => {
            // `in(@L)` is the disjunction over the regions labelled L, `out(@L)` the
            // conjunction of their `out`; `false` / `true` when none carries it.
            compile(&f.expand_labels(env), env)?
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
        Formula::Atom(Atom::Abs(p)) => {
            if !(p.rhs.is_finite()
                && p.offset.is_finite()
                && p.terms.iter().all(|t| t.coeff.is_finite()))
            {
                return Err(StlError::NonFinitePredicate(p.to_string()));
            }
            Node::Abs {
                terms: p.terms.iter().map(|t| (t.coeff, t.var.clone())).collect(),
                offset: p.offset,
                cmp: p.cmp,
                rhs: p.rhs,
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
        Formula::Once(i, g) => Node::Once(i.start(), i.end(), bx(g)?),
        Formula::Historically(i, g) => Node::Historically(i.start(), i.end(), bx(g)?),
        Formula::Since(i, l, r) => Node::Since(i.start(), i.end(), bx(l)?, bx(r)?),
        Formula::AlwaysUnbounded(g) => Node::AlwaysUnbounded(bx(g)?),
        Formula::EventuallyUnbounded(g) => Node::EventuallyUnbounded(bx(g)?),
    })
}

/// Reusable buffers for evaluating monitors: evaluating many signals (a planner's candidate
/// trajectories) with one workspace allocates nothing once the buffers have grown to the
/// longest signal, and keeps their memory warm.
///
/// ```
/// use stl_core::{Monitor, MonitorOptions, NoRegions, Signal, Workspace, parse};
/// let m = Monitor::new(&parse("G[0,1] x > 0").unwrap(), &NoRegions, MonitorOptions::default())
///     .unwrap();
/// let mut ws = Workspace::default();
/// for xs in [[1.0, 2.0, 3.0], [1.0, -1.0, 3.0]] {
///     let s = Signal::new(vec!["x".into()], vec![xs.to_vec()]).unwrap();
///     let trace = m.robustness_trace_with(&s, &mut ws).unwrap();
///     assert_eq!(trace.len(), 2);
/// }
/// assert_eq!(m.robustness_trace_with(&Signal::new(vec!["x".into()], vec![vec![1.0, -1.0, 3.0]]).unwrap(), &mut ws).unwrap(), &[-1.0, -1.0]);
/// ```
#[derive(Debug, Default)]
pub struct Workspace {
    free: Vec<Vec<f64>>,
    out: Vec<f64>,
}

impl Workspace {
    /// A buffer with stale contents: every user overwrites what it keeps.
    fn take(&mut self) -> Vec<f64> {
        self.free.pop().unwrap_or_default()
    }

    fn give(&mut self, v: Vec<f64>) {
        self.free.push(v);
    }
}

struct Ctx<'a> {
    signal: &'a Signal,
    mode: Mode,
    options: &'a MonitorOptions,
}

fn truth(b: bool) -> f64 {
    if b { 1.0 } else { -1.0 }
}

/// `true` and `false` in `mode`: the values an empty window of `G` and `F` take.
fn top_bottom(mode: Mode) -> (f64, f64) {
    match mode {
        Mode::Robust => (f64::INFINITY, f64::NEG_INFINITY),
        Mode::Boolean => (1.0, -1.0),
    }
}

/// `out[t] = pick(child[t-b ..= t-a])`, the steps before 0 taking `empty` (the unit of `pick`):
/// the window of a past operator, by the forward sliding extremum over the child padded with
/// `b` samples in front.
fn past_window_into(
    child: &[f64],
    a: usize,
    b: usize,
    max: bool,
    empty: f64,
    padded: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    padded.clear();
    padded.resize(b, empty);
    padded.extend_from_slice(child);
    if max {
        sliding_max_into(padded, 0, b - a, out);
    } else {
        sliding_min_into(padded, 0, b - a, out);
    }
    out.truncate(child.len());
}

/// `out[t] = pick(child[t ..])`: the window of an unbounded operator, a backward running
/// extremum.
fn suffix_into(child: &[f64], max: bool, out: &mut Vec<f64>) {
    out.clear();
    out.extend_from_slice(child);
    for t in (0..out.len().saturating_sub(1)).rev() {
        out[t] = if max {
            out[t].max(out[t + 1])
        } else {
            out[t].min(out[t + 1])
        };
    }
}

impl Ctx<'_> {
    /// The node's trace in a buffer of the workspace; children's buffers go back to it.
    fn eval(&self, node: &Node, ws: &mut Workspace) -> Result<Vec<f64>, StlError> {
        let mut buf = ws.take();
        match node {
            Node::Const(_) | Node::Linear { .. } | Node::Region { .. } | Node::Abs { .. } => {
                self.atom_into(node, &mut buf)?;
            }
            Node::Once(..)
            | Node::Historically(..)
            | Node::Since(..)
            | Node::AlwaysUnbounded(_)
            | Node::EventuallyUnbounded(_) => {
                self.monitoring_into(node, ws, &mut buf)?;
            }
            Node::Not(g) => {
                ws.give(buf);
                let mut v = self.eval(g, ws)?;
                v.iter_mut().for_each(|x| *x = -*x);
                return Ok(v);
            }
            Node::And(l, r) | Node::Or(l, r) => {
                ws.give(buf);
                let mut lv = self.eval(l, ws)?;
                let rv = self.eval(r, ws)?;
                lv.truncate(rv.len());
                if matches!(node, Node::And(..)) {
                    lv.iter_mut().zip(&rv).for_each(|(x, y)| *x = x.min(*y));
                } else {
                    lv.iter_mut().zip(&rv).for_each(|(x, y)| *x = x.max(*y));
                }
                ws.give(rv);
                return Ok(lv);
            }
            Node::Eventually(a, b, g) | Node::Always(a, b, g) => {
                let child = self.eval(g, ws)?;
                if matches!(node, Node::Eventually(..)) {
                    sliding_max_into(&child, *a, *b, &mut buf);
                } else {
                    sliding_min_into(&child, *a, *b, &mut buf);
                }
                ws.give(child);
            }
            Node::Until(a, b, l, r) | Node::Release(a, b, l, r) => {
                let release = matches!(node, Node::Release(..));
                let mut lv = self.eval(l, ws)?;
                let mut rv = self.eval(r, ws)?;
                // Release is the dual: -((-l) U (-r)).
                if release {
                    lv.iter_mut().for_each(|x| *x = -*x);
                    rv.iter_mut().for_each(|x| *x = -*x);
                }
                let mut scratch = ws.take();
                until_into(&lv, &rv, *a, *b, self.options.until, &mut buf, &mut scratch);
                if release {
                    buf.iter_mut().for_each(|x| *x = -*x);
                }
                ws.give(scratch);
                ws.give(lv);
                ws.give(rv);
            }
        }
        Ok(buf)
    }

    /// The trace of an atom (or a constant) into `buf`.
    fn atom_into(&self, node: &Node, buf: &mut Vec<f64>) -> Result<(), StlError> {
        let n = self.signal.len();
        match node {
            Node::Const(b) => {
                let (top, bottom) = top_bottom(self.mode);
                let v = if *b { top } else { bottom };
                buf.resize(n, v);
                buf.fill(v);
            }
            Node::Linear { terms, cmp, rhs } => {
                // The first term written, the others added, the comparison in place; a
                // one-term predicate (the common case) in a single pass.
                buf.resize(n, 0.0);
                let robust_sign = match cmp {
                    Cmp::Gt | Cmp::Ge => 1.0,
                    Cmp::Lt | Cmp::Le => -1.0,
                };
                match terms.as_slice() {
                    [(coeff, var)] if self.mode == Mode::Robust => {
                        let col = self.signal.require(var)?;
                        let (c, r) = (robust_sign * coeff, robust_sign * rhs);
                        for (acc, x) in buf.iter_mut().zip(col) {
                            *acc = c * x - r;
                        }
                        return Ok(());
                    }
                    [] => buf.fill(0.0),
                    [(coeff, var), rest @ ..] => {
                        let col = self.signal.require(var)?;
                        for (acc, x) in buf.iter_mut().zip(col) {
                            *acc = coeff * x;
                        }
                        for (coeff, var) in rest {
                            let col = self.signal.require(var)?;
                            for (acc, x) in buf.iter_mut().zip(col) {
                                *acc += coeff * x;
                            }
                        }
                    }
                }
                match (self.mode, cmp) {
                    (Mode::Robust, Cmp::Gt | Cmp::Ge) => buf.iter_mut().for_each(|l| *l -= rhs),
                    (Mode::Robust, Cmp::Lt | Cmp::Le) => buf.iter_mut().for_each(|l| *l = rhs - *l),
                    (Mode::Boolean, cmp) => buf.iter_mut().for_each(|l| {
                        *l = truth(match cmp {
                            Cmp::Gt => *l > *rhs,
                            Cmp::Ge => *l >= *rhs,
                            Cmp::Lt => *l < *rhs,
                            Cmp::Le => *l <= *rhs,
                        })
                    }),
                }
            }
            Node::Region { shape, inside } => {
                let xs = self.signal.require(&self.options.position[0])?;
                let ys = self.signal.require(&self.options.position[1])?;
                buf.resize(n, 0.0);
                for ((o, &x), &y) in buf.iter_mut().zip(xs).zip(ys) {
                    let d = shape.signed_distance([x, y]);
                    *o = match (self.mode, inside) {
                        (Mode::Robust, true) => d,
                        (Mode::Robust, false) => -d,
                        (Mode::Boolean, true) => truth(d >= 0.0),
                        (Mode::Boolean, false) => truth(d < 0.0),
                    };
                }
            }
            Node::Abs {
                terms,
                offset,
                cmp,
                rhs,
            } => {
                buf.resize(n, 0.0);
                buf.fill(0.0);
                for (coeff, var) in terms {
                    let col = self.signal.require(var)?;
                    for (acc, x) in buf.iter_mut().zip(col) {
                        *acc += coeff * x;
                    }
                }
                buf.iter_mut().for_each(|e| {
                    let m = (*e + offset).abs();
                    *e = match (self.mode, cmp) {
                        (Mode::Robust, Cmp::Gt | Cmp::Ge) => m - rhs,
                        (Mode::Robust, Cmp::Lt | Cmp::Le) => rhs - m,
                        (Mode::Boolean, Cmp::Gt) => truth(m > *rhs),
                        (Mode::Boolean, Cmp::Ge) => truth(m >= *rhs),
                        (Mode::Boolean, Cmp::Lt) => truth(m < *rhs),
                        (Mode::Boolean, Cmp::Le) => truth(m <= *rhs),
                    }
                });
            }
            _ => unreachable!("atom_into takes atoms and constants"),
        }
        Ok(())
    }

    /// The trace of a past operator or an unbounded one into `buf`, its children's buffers
    /// back to `ws`.
    fn monitoring_into(
        &self,
        node: &Node,
        ws: &mut Workspace,
        buf: &mut Vec<f64>,
    ) -> Result<(), StlError> {
        match node {
            Node::Once(a, b, g) | Node::Historically(a, b, g) => {
                let once = matches!(node, Node::Once(..));
                let child = self.eval(g, ws)?;
                let (top, bottom) = top_bottom(self.mode);
                let mut padded = ws.take();
                let empty = if once { bottom } else { top };
                past_window_into(&child, *a, *b, once, empty, &mut padded, buf);
                ws.give(padded);
                ws.give(child);
            }
            Node::Since(a, b, l, r) => {
                // The mirror image of rtamt's until: reversed in time, `rhs` at `t'` in
                // `[t-b, t-a]` with `lhs` on `(t', t]` is `rhs` at `s'` in `[s+a, s+b]` with
                // `lhs` on `[s, s')`. Padding of `b` samples stands for the steps before 0.
                let lv = self.eval(l, ws)?;
                let rv = self.eval(r, ws)?;
                let m = lv.len().min(rv.len());
                let (top, bottom) = top_bottom(self.mode);
                let mut rl = ws.take();
                let mut rr = ws.take();
                rl.clear();
                rl.extend(lv[..m].iter().rev().copied());
                rl.resize(m + b, top);
                rr.clear();
                rr.extend(rv[..m].iter().rev().copied());
                rr.resize(m + b, bottom);
                let mut scratch = ws.take();
                until_into(&rl, &rr, *a, *b, UntilSemantics::Rtamt, buf, &mut scratch);
                buf.truncate(m);
                buf.reverse();
                for v in [lv, rv, rl, rr, scratch] {
                    ws.give(v);
                }
            }
            Node::AlwaysUnbounded(g) | Node::EventuallyUnbounded(g) => {
                let child = self.eval(g, ws)?;
                suffix_into(&child, matches!(node, Node::EventuallyUnbounded(_)), buf);
                ws.give(child);
            }
            _ => unreachable!("monitoring_into takes the past and unbounded operators"),
        }
        Ok(())
    }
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
