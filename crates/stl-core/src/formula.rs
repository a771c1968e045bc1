//! The STL syntax tree.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::interval::Interval;

/// Comparison of a linear predicate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cmp {
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `<`
    Lt,
    /// `<=`
    Le,
}

impl Cmp {
    /// The comparison that holds exactly when this one does not: `>` and `<=`, `>=` and `<`.
    pub fn negated(self) -> Cmp {
        match self {
            Cmp::Gt => Cmp::Le,
            Cmp::Ge => Cmp::Lt,
            Cmp::Lt => Cmp::Ge,
            Cmp::Le => Cmp::Gt,
        }
    }

    /// The operator's text.
    pub fn symbol(self) -> &'static str {
        match self {
            Cmp::Gt => ">",
            Cmp::Ge => ">=",
            Cmp::Lt => "<",
            Cmp::Le => "<=",
        }
    }
}

/// One term `coeff * var` of a linear predicate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The coefficient.
    pub coeff: f64,
    /// The signal component.
    pub var: String,
}

/// A linear predicate `sum_i coeff_i * var_i  cmp  rhs`.
///
/// Its robustness is `lhs - rhs` for `>`/`>=` and `rhs - lhs` for `<`/`<=`; its Boolean value
/// honours strictness exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearPredicate {
    /// The terms of the left-hand side, in the order written.
    pub terms: Vec<Term>,
    /// The comparison.
    pub cmp: Cmp,
    /// The constant on the right-hand side.
    pub rhs: f64,
}

/// A region predicate: `in(A)` (inside) or `out(A)` (outside, the negation of `in(A)`).
///
/// Robustness of `in(A)` is the signed distance of the position to region `A`, positive inside;
/// `out(A)` is its negation.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RegionPredicate {
    /// The region's name, resolved through a [`crate::Regions`] environment.
    pub region: String,
    /// `true` for `in(A)`, `false` for `out(A)`.
    pub inside: bool,
}

impl RegionPredicate {
    /// The label of a label atom: `in(@charger)` names every region labelled `charger`.
    ///
    /// ```
    /// let f = stl_core::parse("F[0,9] in(@charger)").unwrap();
    /// let stl_core::Formula::Eventually(_, g) = f else { panic!() };
    /// let stl_core::Formula::Atom(stl_core::Atom::Region(r)) = &*g else { panic!() };
    /// assert_eq!(r.label(), Some("charger"));
    /// ```
    pub fn label(&self) -> Option<&str> {
        self.region.strip_prefix(LABEL_SIGIL)
    }
}

/// What starts a label in a region atom: `in(@charger)`.
pub const LABEL_SIGIL: char = '@';

/// An absolute-value predicate `|sum_i coeff_i * var_i + offset|  cmp  rhs` (rtamt's `abs`).
///
/// Its robustness is `|e| - rhs` for `>`/`>=` and `rhs - |e|` for `<`/`<=`, as rtamt computes a
/// comparison of the signal `abs(e)` with a constant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AbsPredicate {
    /// The terms inside `abs(..)`, in the order written.
    pub terms: Vec<Term>,
    /// The constant inside `abs(..)`.
    pub offset: f64,
    /// The comparison.
    pub cmp: Cmp,
    /// The constant on the right-hand side.
    pub rhs: f64,
}

impl AbsPredicate {
    /// `|e|` at one sample, the components looked up by `value`.
    pub fn magnitude(&self, value: impl Fn(&str) -> f64) -> f64 {
        (self
            .terms
            .iter()
            .map(|t| t.coeff * value(&t.var))
            .sum::<f64>()
            + self.offset)
            .abs()
    }
}

/// An atomic predicate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Atom {
    /// A linear predicate over signal components.
    Linear(LinearPredicate),
    /// A named region, or every region of a label (`in(@charger)`).
    Region(RegionPredicate),
    /// An absolute value compared with a constant.
    Abs(AbsPredicate),
}

impl Atom {
    /// The atom that holds exactly when this one does not (robustness negated).
    pub fn negated(&self) -> Atom {
        match self {
            Atom::Linear(p) => Atom::Linear(LinearPredicate {
                terms: p.terms.clone(),
                cmp: p.cmp.negated(),
                rhs: p.rhs,
            }),
            Atom::Region(r) => Atom::Region(RegionPredicate {
                region: r.region.clone(),
                inside: !r.inside,
            }),
            Atom::Abs(p) => Atom::Abs(AbsPredicate {
                cmp: p.cmp.negated(),
                ..p.clone()
            }),
        }
    }
}

/// An STL formula.
///
/// Intervals are in discrete steps. Beside the planner's future operators the tree holds
/// rtamt's monitoring forms: the past operators (`once`, `historically`, `since`, bounded) and
/// `always`/`eventually` without a bound (over the rest of the signal); the planner refuses
/// those with a typed error. Build one by parsing ([`crate::parse`]) or with the
/// constructors below. Sub-formulas are shared (`Arc`), so cloning a tree, as DNF rewriting
/// does all the time, copies no nodes.
///
/// ```
/// use stl_core::{Formula, Interval, parse};
/// let f = Formula::eventually(Interval::new(0, 10).unwrap(), Formula::inside("A"));
/// assert_eq!(f, parse("F[0,10] in(A)").unwrap());
/// assert_eq!(f.to_string(), "F[0,10] in(A)");
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "FormulaRepr", into = "FormulaRepr")]
pub enum Formula {
    /// Always true (robustness `+inf`).
    True,
    /// Always false (robustness `-inf`).
    False,
    /// An atomic predicate.
    Atom(Atom),
    /// Negation.
    Not(Arc<Formula>),
    /// Conjunction.
    And(Arc<Formula>, Arc<Formula>),
    /// Disjunction.
    Or(Arc<Formula>, Arc<Formula>),
    /// Implication `lhs -> rhs`.
    Implies(Arc<Formula>, Arc<Formula>),
    /// `F[a,b] body`: at some step of the window.
    Eventually(Interval, Arc<Formula>),
    /// `G[a,b] body`: at every step of the window.
    Always(Interval, Arc<Formula>),
    /// `lhs U[a,b] rhs`.
    Until(Interval, Arc<Formula>, Arc<Formula>),
    /// `lhs R[a,b] rhs`, the dual of until: `!(!lhs U[a,b] !rhs)`.
    Release(Interval, Arc<Formula>, Arc<Formula>),
    /// `once[a,b] body`: at some step of `[t-b, t-a]` the signal has.
    Once(Interval, Arc<Formula>),
    /// `historically[a,b] body`: at every step of `[t-b, t-a]` the signal has.
    Historically(Interval, Arc<Formula>),
    /// `lhs since[a,b] rhs`: `rhs` at some `t'` in `[t-b, t-a]`, `lhs` on every step of
    /// `(t', t]` (rtamt's definition).
    Since(Interval, Arc<Formula>, Arc<Formula>),
    /// `G body` with no bound: at every step from `t` to the end of the signal.
    AlwaysUnbounded(Arc<Formula>),
    /// `F body` with no bound: at some step from `t` to the end of the signal.
    EventuallyUnbounded(Arc<Formula>),
}

/// The serialised form: plain boxes, so that serde needs no `rc` feature.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum FormulaRepr {
    True,
    False,
    Atom(Atom),
    Not(Box<FormulaRepr>),
    And(Box<FormulaRepr>, Box<FormulaRepr>),
    Or(Box<FormulaRepr>, Box<FormulaRepr>),
    Implies(Box<FormulaRepr>, Box<FormulaRepr>),
    Eventually(Interval, Box<FormulaRepr>),
    Always(Interval, Box<FormulaRepr>),
    Until(Interval, Box<FormulaRepr>, Box<FormulaRepr>),
    Release(Interval, Box<FormulaRepr>, Box<FormulaRepr>),
    Once(Interval, Box<FormulaRepr>),
    Historically(Interval, Box<FormulaRepr>),
    Since(Interval, Box<FormulaRepr>, Box<FormulaRepr>),
    AlwaysUnbounded(Box<FormulaRepr>),
    EventuallyUnbounded(Box<FormulaRepr>),
}

impl From<FormulaRepr> for Formula {
    fn from(r: FormulaRepr) -> Self {
        let b = |x: Box<FormulaRepr>| Arc::new(Formula::from(*x));
        match r {
            FormulaRepr::True => Formula::True,
            FormulaRepr::False => Formula::False,
            FormulaRepr::Atom(a) => Formula::Atom(a),
            FormulaRepr::Not(g) => Formula::Not(b(g)),
            FormulaRepr::And(l, r) => Formula::And(b(l), b(r)),
            FormulaRepr::Or(l, r) => Formula::Or(b(l), b(r)),
            FormulaRepr::Implies(l, r) => Formula::Implies(b(l), b(r)),
            FormulaRepr::Eventually(i, g) => Formula::Eventually(i, b(g)),
            FormulaRepr::Always(i, g) => Formula::Always(i, b(g)),
            FormulaRepr::Until(i, l, r) => Formula::Until(i, b(l), b(r)),
            FormulaRepr::Release(i, l, r) => Formula::Release(i, b(l), b(r)),
            FormulaRepr::Once(i, g) => Formula::Once(i, b(g)),
            FormulaRepr::Historically(i, g) => Formula::Historically(i, b(g)),
            FormulaRepr::Since(i, l, r) => Formula::Since(i, b(l), b(r)),
            FormulaRepr::AlwaysUnbounded(g) => Formula::AlwaysUnbounded(b(g)),
            FormulaRepr::EventuallyUnbounded(g) => Formula::EventuallyUnbounded(b(g)),
        }
    }
}

impl From<Formula> for FormulaRepr {
    fn from(f: Formula) -> Self {
        let b = |x: Arc<Formula>| Box::new(FormulaRepr::from(Arc::unwrap_or_clone(x)));
        match f {
            Formula::True => FormulaRepr::True,
            Formula::False => FormulaRepr::False,
            Formula::Atom(a) => FormulaRepr::Atom(a),
            Formula::Not(g) => FormulaRepr::Not(b(g)),
            Formula::And(l, r) => FormulaRepr::And(b(l), b(r)),
            Formula::Or(l, r) => FormulaRepr::Or(b(l), b(r)),
            Formula::Implies(l, r) => FormulaRepr::Implies(b(l), b(r)),
            Formula::Eventually(i, g) => FormulaRepr::Eventually(i, b(g)),
            Formula::Always(i, g) => FormulaRepr::Always(i, b(g)),
            Formula::Until(i, l, r) => FormulaRepr::Until(i, b(l), b(r)),
            Formula::Release(i, l, r) => FormulaRepr::Release(i, b(l), b(r)),
            Formula::Once(i, g) => FormulaRepr::Once(i, b(g)),
            Formula::Historically(i, g) => FormulaRepr::Historically(i, b(g)),
            Formula::Since(i, l, r) => FormulaRepr::Since(i, b(l), b(r)),
            Formula::AlwaysUnbounded(g) => FormulaRepr::AlwaysUnbounded(b(g)),
            Formula::EventuallyUnbounded(g) => FormulaRepr::EventuallyUnbounded(b(g)),
        }
    }
}

/// How many temporal sub-formulas of each kind a formula has.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OperatorCounts {
    /// `F` sub-formulas.
    pub eventually: usize,
    /// `G` sub-formulas.
    pub always: usize,
    /// `U` sub-formulas.
    pub until: usize,
    /// `R` sub-formulas.
    pub release: usize,
}

impl Formula {
    /// An atom `in(name)`.
    pub fn inside(name: impl Into<String>) -> Formula {
        Formula::Atom(Atom::Region(RegionPredicate {
            region: name.into(),
            inside: true,
        }))
    }

    /// An atom `out(name)`.
    pub fn outside(name: impl Into<String>) -> Formula {
        Formula::Atom(Atom::Region(RegionPredicate {
            region: name.into(),
            inside: false,
        }))
    }

    /// An atom `var cmp rhs`.
    pub fn compare(var: impl Into<String>, cmp: Cmp, rhs: f64) -> Formula {
        Formula::Atom(Atom::Linear(LinearPredicate {
            terms: vec![Term {
                coeff: 1.0,
                var: var.into(),
            }],
            cmp,
            rhs,
        }))
    }

    /// `!f`
    #[allow(clippy::should_implement_trait)]
    pub fn not(f: Formula) -> Formula {
        Formula::Not(Arc::new(f))
    }

    /// `l & r`
    pub fn and(l: Formula, r: Formula) -> Formula {
        Formula::And(Arc::new(l), Arc::new(r))
    }

    /// `l | r`
    pub fn or(l: Formula, r: Formula) -> Formula {
        Formula::Or(Arc::new(l), Arc::new(r))
    }

    /// `l -> r`
    pub fn implies(l: Formula, r: Formula) -> Formula {
        Formula::Implies(Arc::new(l), Arc::new(r))
    }

    /// `F[a,b] f`
    pub fn eventually(i: Interval, f: Formula) -> Formula {
        Formula::Eventually(i, Arc::new(f))
    }

    /// `G[a,b] f`
    pub fn always(i: Interval, f: Formula) -> Formula {
        Formula::Always(i, Arc::new(f))
    }

    /// `l U[a,b] r`
    pub fn until(i: Interval, l: Formula, r: Formula) -> Formula {
        Formula::Until(i, Arc::new(l), Arc::new(r))
    }

    /// `once[a,b] f`
    pub fn once(i: Interval, f: Formula) -> Formula {
        Formula::Once(i, Arc::new(f))
    }

    /// `historically[a,b] f`
    pub fn historically(i: Interval, f: Formula) -> Formula {
        Formula::Historically(i, Arc::new(f))
    }

    /// `l since[a,b] r`
    pub fn since(i: Interval, l: Formula, r: Formula) -> Formula {
        Formula::Since(i, Arc::new(l), Arc::new(r))
    }

    /// `l R[a,b] r`
    pub fn release(i: Interval, l: Formula, r: Formula) -> Formula {
        Formula::Release(i, Arc::new(l), Arc::new(r))
    }

    /// The conjunction of `parts`, left-nested; `True` when empty.
    pub fn conjunction(parts: impl IntoIterator<Item = Formula>) -> Formula {
        parts
            .into_iter()
            .reduce(Formula::and)
            .unwrap_or(Formula::True)
    }

    /// The disjunction of `parts`, left-nested; `False` when empty.
    pub fn disjunction(parts: impl IntoIterator<Item = Formula>) -> Formula {
        parts
            .into_iter()
            .reduce(Formula::or)
            .unwrap_or(Formula::False)
    }

    /// The number of future steps the formula looks at beyond the current one: a signal needs
    /// `horizon + 1` samples for the robustness at `t = 0`.
    ///
    /// ```
    /// let f = stl_core::parse("F[0,10] (p > 0 U[2,5] G[0,3] q > 0)").unwrap();
    /// assert_eq!(f.horizon(), 10 + 5 + 3);
    /// ```
    pub fn horizon(&self) -> usize {
        match self {
            Formula::True | Formula::False | Formula::Atom(_) => 0,
            Formula::Not(f) => f.horizon(),
            Formula::And(l, r) | Formula::Or(l, r) | Formula::Implies(l, r) => {
                l.horizon().max(r.horizon())
            }
            Formula::Eventually(i, f) | Formula::Always(i, f) => i.end() + f.horizon(),
            Formula::Until(i, l, r) | Formula::Release(i, l, r) => {
                i.end() + l.horizon().max(r.horizon())
            }
            // The past looks back, an unbounded operator as far ahead as the signal goes.
            Formula::Once(_, f)
            | Formula::Historically(_, f)
            | Formula::AlwaysUnbounded(f)
            | Formula::EventuallyUnbounded(f) => f.horizon(),
            Formula::Since(_, l, r) => l.horizon().max(r.horizon()),
        }
    }

    /// Counts of `F`, `G`, `U` and `R` sub-formulas.
    pub fn operator_counts(&self) -> OperatorCounts {
        let mut c = OperatorCounts::default();
        self.visit(&mut |f| match f {
            Formula::Eventually(..) | Formula::EventuallyUnbounded(_) => c.eventually += 1,
            Formula::Always(..) | Formula::AlwaysUnbounded(_) => c.always += 1,
            Formula::Until(..) => c.until += 1,
            Formula::Release(..) => c.release += 1,
            _ => {}
        });
        c
    }

    /// Calls `f` on this node and every sub-formula, parents first.
    pub fn visit<'a>(&'a self, f: &mut impl FnMut(&'a Formula)) {
        f(self);
        match self {
            Formula::True | Formula::False | Formula::Atom(_) => {}
            Formula::Not(g)
            | Formula::Eventually(_, g)
            | Formula::Always(_, g)
            | Formula::Once(_, g)
            | Formula::Historically(_, g)
            | Formula::AlwaysUnbounded(g)
            | Formula::EventuallyUnbounded(g) => g.visit(f),
            Formula::And(l, r)
            | Formula::Or(l, r)
            | Formula::Implies(l, r)
            | Formula::Until(_, l, r)
            | Formula::Release(_, l, r)
            | Formula::Since(_, l, r) => {
                l.visit(f);
                r.visit(f);
            }
        }
    }

    /// The names of the regions the formula mentions, sorted, without repeats.
    pub fn regions(&self) -> Vec<String> {
        let mut names = Vec::new();
        self.visit(&mut |f| {
            if let Formula::Atom(Atom::Region(r)) = f {
                names.push(r.region.clone());
            }
        });
        names.sort();
        names.dedup();
        names
    }

    /// The names of the signal components the linear predicates mention, sorted, without repeats.
    pub fn components(&self) -> Vec<String> {
        let mut names = Vec::new();
        self.visit(&mut |f| {
            if let Formula::Atom(Atom::Linear(p)) = f {
                names.extend(p.terms.iter().map(|t| t.var.clone()));
            }
        });
        names.sort();
        names.dedup();
        names
    }

    /// Number of nodes in the tree.
    pub fn size(&self) -> usize {
        let mut n = 0;
        self.visit(&mut |_| n += 1);
        n
    }

    /// The same tree with every atom replaced by `f(atom)`; intervals and operators unchanged.
    ///
    /// ```
    /// use stl_core::{Atom, parse};
    /// let f = parse("F[0,5] in(A) & G[0,5] x > 1").unwrap();
    /// let g = f.map_atoms(&mut |a| a.negated());
    /// assert_eq!(g.to_string(), "F[0,5] out(A) & G[0,5] x <= 1");
    /// ```
    pub fn map_atoms(&self, f: &mut impl FnMut(&Atom) -> Atom) -> Formula {
        self.map_subformulas(&mut |g| match g {
            Formula::Atom(a) => Some(Formula::Atom(f(a))),
            _ => None,
        })
    }

    /// The same tree with every label atom replaced by the regions that carry the label in
    /// `env`: `in(@L)` by the disjunction of their `in` atoms (`false` when none has it),
    /// `out(@L)` by the conjunction of their `out` atoms (`true` when none has it).
    ///
    /// ```
    /// use stl_core::{RegionMap, Shape, parse};
    /// let mut env = RegionMap::default();
    /// let square = Shape::Box { min: [0.0, 0.0], max: [1.0, 1.0] };
    /// env.insert_labelled("C1", "charger", square.clone()).unwrap();
    /// env.insert_labelled("C2", "charger", square).unwrap();
    /// let f = parse("F[0,9] in(@charger) & G[0,9] out(@dock)").unwrap();
    /// assert_eq!(f.expand_labels(&env).to_string(), "F[0,9] (in(C1) | in(C2)) & G[0,9] true");
    /// ```
    pub fn expand_labels(&self, env: &dyn crate::Regions) -> Formula {
        if !self.has_labels() {
            return self.clone();
        }
        self.map_subformulas(&mut |f| match f {
            Formula::Atom(Atom::Region(r)) => r.label().map(|label| {
                let names = env.labelled(label);
                if r.inside {
                    Formula::disjunction(names.into_iter().map(Formula::inside))
                } else {
                    Formula::conjunction(names.into_iter().map(Formula::outside))
                }
            }),
            _ => None,
        })
    }

    /// Whether an atom names a label (`in(@L)`, `out(@L)`).
    pub fn has_labels(&self) -> bool {
        let mut found = false;
        self.visit(&mut |f| {
            if let Formula::Atom(Atom::Region(r)) = f {
                found |= r.label().is_some();
            }
        });
        found
    }

    /// The tree with each sub-formula for which `f` answers `Some` replaced by the answer,
    /// the others rebuilt from their replaced children.
    fn map_subformulas(&self, f: &mut impl FnMut(&Formula) -> Option<Formula>) -> Formula {
        if let Some(g) = f(self) {
            return g;
        }
        let mut sub = |g: &Arc<Formula>| Arc::new(g.map_subformulas(f));
        match self {
            Formula::True | Formula::False | Formula::Atom(_) => self.clone(),
            Formula::Not(g) => Formula::Not(sub(g)),
            Formula::Eventually(i, g) => Formula::Eventually(*i, sub(g)),
            Formula::Always(i, g) => Formula::Always(*i, sub(g)),
            Formula::Once(i, g) => Formula::Once(*i, sub(g)),
            Formula::Historically(i, g) => Formula::Historically(*i, sub(g)),
            Formula::AlwaysUnbounded(g) => Formula::AlwaysUnbounded(sub(g)),
            Formula::EventuallyUnbounded(g) => Formula::EventuallyUnbounded(sub(g)),
            Formula::And(l, r) => {
                let l = sub(l);
                Formula::And(l, sub(r))
            }
            Formula::Or(l, r) => {
                let l = sub(l);
                Formula::Or(l, sub(r))
            }
            Formula::Implies(l, r) => {
                let l = sub(l);
                Formula::Implies(l, sub(r))
            }
            Formula::Until(i, l, r) => {
                let l = sub(l);
                Formula::Until(*i, l, sub(r))
            }
            Formula::Release(i, l, r) => {
                let l = sub(l);
                Formula::Release(*i, l, sub(r))
            }
            Formula::Since(i, l, r) => {
                let l = sub(l);
                Formula::Since(*i, l, sub(r))
            }
        }
    }

    /// The first sub-formula (parents first) that only a monitor can evaluate: a past
    /// operator or an operator without a bound. A planner plans bounded future obligations.
    ///
    /// ```
    /// let f = stl_core::parse("F[0,5] in(A) & G (x > 0)").unwrap();
    /// assert_eq!(f.monitor_only().unwrap().to_string(), "G x > 0");
    /// assert!(stl_core::parse("F[0,5] in(A)").unwrap().monitor_only().is_none());
    /// ```
    pub fn monitor_only(&self) -> Option<&Formula> {
        let mut found = None;
        self.visit(&mut |f| {
            if found.is_none()
                && matches!(
                    f,
                    Formula::Once(..)
                        | Formula::Historically(..)
                        | Formula::Since(..)
                        | Formula::AlwaysUnbounded(_)
                        | Formula::EventuallyUnbounded(_)
                )
            {
                found = Some(f);
            }
        });
        found
    }

    /// Whether the formula contains a disjunction (`|`, or `->`, which is one in disguise).
    pub fn has_disjunction(&self) -> bool {
        let mut found = false;
        self.visit(&mut |f| {
            if matches!(f, Formula::Or(..) | Formula::Implies(..)) {
                found = true;
            }
        });
        found
    }
}
