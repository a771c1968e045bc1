//! Progression: what a formula still asks of a signal once a prefix of it has happened.
//!
//! [`progress`] rewrites `phi` through the first `k` samples of a signal into a formula over the
//! rest, such that for every continuation `rest`, the concatenation `prefix ++ rest` satisfies
//! `phi` exactly when `rest` satisfies the progressed formula (Boolean semantics, the monitor's
//! until semantics). Obligations the prefix met become `true`, those it broke `false`, windows
//! shift by `k`, and obligations in progress carry over: an ongoing `G` keeps its remaining
//! window, an until whose left side must keep holding keeps it, conditioned on the prefix.
//!
//! Atoms are evaluated on the prefix with the given regions, so a map that changed between
//! prefixes is progressed piece by piece, each piece with the regions it had.

use std::collections::HashMap;
use std::sync::Arc;

use crate::error::StlError;
use crate::formula::{Atom, Formula};
use crate::interval::Interval;
use crate::monitor::{Monitor, MonitorOptions};
use crate::regions::Regions;
use crate::signal::Signal;
use crate::window::UntilSemantics;

/// Sub-formulas a progression may build before it gives up (a deeply nested formula over a
/// long prefix can grow without bound).
pub const MAX_PROGRESSION_NODES: usize = 200_000;

/// The formula that the samples after the first `steps` of `prefix` must satisfy for `prefix`'s
/// first `steps` samples followed by them to satisfy `formula`. `prefix` needs at least `steps`
/// samples (later ones are ignored); every region an atom names must exist in `env`.
///
/// ```
/// use stl_core::{MonitorOptions, NoRegions, Signal, parse, progress};
/// let phi = parse("F[0,10] x > 5 & G[0,10] x < 9").unwrap();
/// // Three samples, one of them above 5: the eventually is met, the always carries over.
/// let prefix = Signal::new(vec!["x".into()], vec![vec![1.0, 6.0, 2.0]]).unwrap();
/// let rest = progress(&phi, &prefix, 3, &NoRegions, &MonitorOptions::default()).unwrap();
/// assert_eq!(rest.to_string(), "G[0,7] x < 9");
/// // An eventually the prefix did not meet keeps what is left of its window.
/// let phi = parse("F[2,10] x > 7").unwrap();
/// let rest = progress(&phi, &prefix, 3, &NoRegions, &MonitorOptions::default()).unwrap();
/// assert_eq!(rest.to_string(), "F[0,7] x > 7");
/// ```
pub fn progress(
    formula: &Formula,
    prefix: &Signal,
    steps: usize,
    env: &dyn Regions,
    options: &MonitorOptions,
) -> Result<Formula, StlError> {
    if steps == 0 {
        return Ok(formula.clone());
    }
    if prefix.len() < steps {
        return Err(StlError::SignalTooShort {
            needed: steps,
            horizon: steps.saturating_sub(1),
            got: prefix.len(),
        });
    }
    let mut p = Progression {
        k: steps,
        prefix,
        env,
        options,
        truth: HashMap::new(),
        nodes: 0,
    };
    p.at(formula, 0)
}

struct Progression<'a> {
    k: usize,
    prefix: &'a Signal,
    env: &'a dyn Regions,
    options: &'a MonitorOptions,
    /// Each atom's satisfaction at every prefix sample, keyed by its text.
    truth: HashMap<String, Vec<bool>>,
    nodes: usize,
}

fn and(a: Formula, b: Formula) -> Formula {
    match (a, b) {
        (Formula::False, _) | (_, Formula::False) => Formula::False,
        (Formula::True, x) | (x, Formula::True) => x,
        (a, b) => Formula::And(Arc::new(a), Arc::new(b)),
    }
}

fn or(a: Formula, b: Formula) -> Formula {
    match (a, b) {
        (Formula::True, _) | (_, Formula::True) => Formula::True,
        (Formula::False, x) | (x, Formula::False) => x,
        (a, b) => Formula::Or(Arc::new(a), Arc::new(b)),
    }
}

fn not(a: Formula) -> Formula {
    match a {
        Formula::True => Formula::False,
        Formula::False => Formula::True,
        a => Formula::Not(Arc::new(a)),
    }
}

fn window(a: usize, b: usize) -> Interval {
    Interval::new(a, b).expect("callers keep a <= b")
}

impl Progression<'_> {
    fn count(&mut self, f: Formula) -> Result<Formula, StlError> {
        self.nodes += 1;
        if self.nodes > MAX_PROGRESSION_NODES {
            return Err(StlError::ProgressionTooLarge {
                limit: MAX_PROGRESSION_NODES,
            });
        }
        Ok(f)
    }

    fn atom(&mut self, a: &Atom, t: usize) -> Result<bool, StlError> {
        let f = Formula::Atom(a.clone());
        let key = f.to_string();
        if !self.truth.contains_key(&key) {
            let trace = Monitor::new(&f, self.env, self.options.clone())?
                .satisfaction_trace(self.prefix)?;
            self.truth.insert(key.clone(), trace);
        }
        Ok(self.truth[&key][t])
    }

    /// `f` at absolute step `t` (< k), as a formula over the rest (its step 0 is step k).
    fn at(&mut self, f: &Formula, t: usize) -> Result<Formula, StlError> {
        let out = match f {
            Formula::True => Formula::True,
            Formula::False => Formula::False,
            Formula::Atom(a) => {
                if self.atom(a, t)? {
                    Formula::True
                } else {
                    Formula::False
                }
            }
            Formula::Not(g) => not(self.at(g, t)?),
            Formula::And(l, r) => {
                let l = self.at(l, t)?;
                if l == Formula::False {
                    return Ok(l);
                }
                and(l, self.at(r, t)?)
            }
            Formula::Or(l, r) => {
                let l = self.at(l, t)?;
                if l == Formula::True {
                    return Ok(l);
                }
                or(l, self.at(r, t)?)
            }
            Formula::Implies(l, r) => {
                let l = not(self.at(l, t)?);
                if l == Formula::True {
                    return Ok(l);
                }
                or(l, self.at(r, t)?)
            }
            Formula::Eventually(i, g) => self.windowed(t, *i, g, Windowed::Eventually)?,
            Formula::Always(i, g) => self.windowed(t, *i, g, Windowed::Always)?,
            Formula::Until(i, l, r) => self.bounded(t, *i, l, r, Bounded::Until)?,
            Formula::Release(i, l, r) => self.bounded(t, *i, l, r, Bounded::Release)?,
            Formula::AlwaysUnbounded(g) | Formula::EventuallyUnbounded(g) => {
                let always = matches!(f, Formula::AlwaysUnbounded(_));
                let (combine, zero): (Operation, Formula) = if always {
                    (and, Formula::False)
                } else {
                    (or, Formula::True)
                };
                let mut acc = f.clone();
                for s in t..self.k {
                    acc = combine(self.at(g, s)?, acc);
                    if acc == zero {
                        break;
                    }
                }
                acc
            }
            Formula::Once(..) | Formula::Historically(..) | Formula::Since(..) => {
                return Err(StlError::PastNotProgressed(f.to_string()));
            }
        };
        self.count(out)
    }

    /// `F[a,b] g` (or, dually, `G[a,b] g`) at `t`: `g` at each prefix step of the window
    /// combined with `|` (`&`), and the rest of the window, shifted, on the rest.
    fn windowed(
        &mut self,
        t: usize,
        i: Interval,
        g: &Arc<Formula>,
        op: Windowed,
    ) -> Result<Formula, StlError> {
        let k = self.k;
        let (lo, hi) = (t + i.start(), t + i.end());
        let (combine, unit, zero): (Operation, Formula, Formula) = match op {
            Windowed::Eventually => (or, Formula::False, Formula::True),
            Windowed::Always => (and, Formula::True, Formula::False),
        };
        let mut acc = unit;
        for s in lo..=hi.min(k - 1) {
            acc = combine(acc, self.at(g, s)?);
            if acc == zero {
                return Ok(acc);
            }
        }
        if hi >= k {
            let window = window(lo.max(k) - k, hi - k);
            let rest = match op {
                Windowed::Eventually => Formula::Eventually(window, g.clone()),
                Windowed::Always => Formula::Always(window, g.clone()),
            };
            acc = combine(acc, rest);
        }
        Ok(acc)
    }

    /// Where the left operand must hold before a witness at `t'`: from `t + a` (the paper's)
    /// or from `t` (rtamt's), up to `t'` included (paper) or excluded (rtamt).
    fn lhs_from(&self, t: usize, lo: usize) -> usize {
        match self.options.until {
            UntilSemantics::Paper => lo,
            UntilSemantics::Rtamt => t,
        }
    }

    /// `l U[a,b] r` at `t`: a witness `t'` in the prefix (with `l` on its stretch), or `l` on
    /// the rest of the prefix and the until, shifted, on the rest. `l R[a,b] r` is its dual
    /// (every `t'` has `r` or an earlier `l` on its stretch): the same walk with `&` and `|`
    /// swapped.
    fn bounded(
        &mut self,
        t: usize,
        i: Interval,
        l: &Arc<Formula>,
        r: &Arc<Formula>,
        op: Bounded,
    ) -> Result<Formula, StlError> {
        let k = self.k;
        let paper = self.options.until == UntilSemantics::Paper;
        let (lo, hi) = (t + i.start(), t + i.end());
        let from = self.lhs_from(t, lo);
        // `held`: `l` combined (inner operation) over the stretch seen so far: [from, s)
        // (rtamt) or [from, s] (paper); `acc`: the witnesses so far (outer operation).
        let (inner, outer) = op.operations();
        let (inner_zero, outer_zero) = (op.inner_zero(), op.outer_zero());
        let mut held = outer_zero.clone();
        for s in from..lo.min(k) {
            held = inner(held, self.at(l, s)?);
        }
        let mut acc = inner_zero.clone();
        for s in lo..=hi.min(k - 1) {
            if paper {
                held = inner(held, self.at(l, s)?);
            }
            if held == inner_zero {
                return Ok(acc);
            }
            acc = outer(acc, inner(held.clone(), self.at(r, s)?));
            if acc == outer_zero {
                return Ok(acc);
            }
            if !paper {
                held = inner(held, self.at(l, s)?);
            }
        }
        if hi >= k && held != inner_zero {
            let window = window(lo.max(k) - k, hi - k);
            let rest = match op {
                Bounded::Until => Formula::Until(window, l.clone(), r.clone()),
                Bounded::Release => Formula::Release(window, l.clone(), r.clone()),
            };
            acc = outer(acc, inner(held, rest));
        }
        Ok(acc)
    }
}

/// The two windowed unary operators, duals of each other.
#[derive(Clone, Copy)]
enum Windowed {
    Eventually,
    Always,
}

/// The two bounded binary operators, duals of each other.
#[derive(Clone, Copy)]
enum Bounded {
    Until,
    Release,
}

type Operation = fn(Formula, Formula) -> Formula;

impl Bounded {
    /// The operation over the left operand's stretch, and the one over witnesses.
    fn operations(self) -> (Operation, Operation) {
        match self {
            Bounded::Until => (and, or),
            Bounded::Release => (or, and),
        }
    }

    /// The inner operation's absorbing constant (the outer one's unit).
    fn inner_zero(self) -> Formula {
        match self {
            Bounded::Until => Formula::False,
            Bounded::Release => Formula::True,
        }
    }

    /// The outer operation's absorbing constant (the inner one's unit).
    fn outer_zero(self) -> Formula {
        match self {
            Bounded::Until => Formula::True,
            Bounded::Release => Formula::False,
        }
    }
}
