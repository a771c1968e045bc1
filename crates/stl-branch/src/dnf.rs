//! Disjunctive normal form by the paper's rewrite rules (Sec. III-B).
//!
//! From a formula in positive normal form:
//! - `a | b` gives the branches of `a` and of `b` (exact);
//! - `a & b` gives every `a_i & b_j` (distribution, exact);
//! - `F(a | b) => F a | F b` (exact: max commutes with max);
//! - `G(a | b) => G a | G b` (a strengthening);
//! - `(a | b) U (c | d) => OR of a_i U c_j` (a strengthening when the left side has several
//!   branches; a disjunction on the right only is exact);
//! - the same for release, always a strengthening once either side has several branches;
//! - a response `G(out(R) | F psi)` (the PNF of `G(in(R) -> F psi)`) stays whole, one branch
//!   per branch of `F psi` (a strengthening when it has several): splitting it into
//!   `G out(R) | G F psi` would ask for `psi` all the time instead of after each visit of `R`;
//! - the monitoring forms (past operators, unbounded `G`/`F`) are leaves: the planner refuses
//!   them when it decomposes the branch.
//!
//! Branches are flattened (nested conjunctions become one left-nested chain, `true` conjuncts and
//! repeated conjuncts are dropped) and duplicate branches are removed.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use stl_core::{Formula, pnf};

use crate::error::BranchError;

/// One disjunction-free branch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Branch {
    /// The branch formula, in PNF, without `|`.
    pub formula: Formula,
    /// Whether only exact rewrites produced it.
    pub exact: bool,
}

/// The DNF of a formula: `phi_1 | ... | phi_K`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dnf {
    /// The branches, in the order the rules produce them.
    pub branches: Vec<Branch>,
}

impl Dnf {
    /// Whether every branch came from exact rewrites, so that `max_k rho(phi_k) = rho(phi)`.
    pub fn is_exact(&self) -> bool {
        self.branches.iter().all(|b| b.exact)
    }

    /// The disjunction of the branches, as one formula.
    pub fn to_formula(&self) -> Formula {
        Formula::disjunction(self.branches.iter().map(|b| b.formula.clone()))
    }

    /// Number of branches.
    pub fn len(&self) -> usize {
        self.branches.len()
    }

    /// Whether there are no branches (never, for a DNF built by [`dnf`]).
    pub fn is_empty(&self) -> bool {
        self.branches.is_empty()
    }
}

/// Branches of `f` before de-duplication; saturating. Used to refuse huge DNFs up front.
pub fn branch_count(f: &Formula) -> u64 {
    let f = pnf(f);
    count(&f)
}

fn count(f: &Formula) -> u64 {
    match f {
        Formula::True | Formula::False | Formula::Atom(_) => 1,
        Formula::Not(g) => count(g),
        Formula::Or(l, r) | Formula::Implies(l, r) => count(l).saturating_add(count(r)),
        Formula::And(l, r) | Formula::Until(_, l, r) | Formula::Release(_, l, r) => {
            count(l).saturating_mul(count(r))
        }
        Formula::Always(_, g) => match response(g) {
            Some((_, then)) => count(then),
            None => count(g),
        },
        Formula::Eventually(_, g) => count(g),
        Formula::Once(..)
        | Formula::Historically(..)
        | Formula::Since(..)
        | Formula::AlwaysUnbounded(_)
        | Formula::EventuallyUnbounded(_) => 1,
    }
}

/// The trigger region and the response of `out(R) | F psi` (either order) or
/// `in(R) -> F psi`: the body of a response `G(in(R) -> F psi)`.
pub(crate) fn response(body: &Formula) -> Option<(&str, &Node)> {
    fn region(f: &Formula, inside: bool) -> Option<&str> {
        match f {
            Formula::Atom(stl_core::Atom::Region(p)) if p.inside == inside => {
                Some(p.region.as_str())
            }
            _ => None,
        }
    }
    let is_eventually = |f: &Formula| matches!(f, Formula::Eventually(..));
    match body {
        Formula::Or(l, r) if is_eventually(r) => region(l, false).map(|a| (a, r)),
        Formula::Or(l, r) if is_eventually(l) => region(r, false).map(|a| (a, l)),
        Formula::Implies(l, r) if is_eventually(r) => region(l, true).map(|a| (a, r)),
        _ => None,
    }
}

/// The DNF of `f` (put in PNF first), refusing more than `max_branches` branches.
///
/// ```
/// use stl_branch::dnf;
/// use stl_core::parse;
/// let d = dnf(&parse("F[0,10] (in(A) | in(B)) & G[0,20] !in(C)").unwrap(), 16).unwrap();
/// let texts: Vec<String> = d.branches.iter().map(|b| b.formula.to_string()).collect();
/// assert_eq!(texts, ["F[0,10] in(A) & G[0,20] out(C)", "F[0,10] in(B) & G[0,20] out(C)"]);
/// assert!(d.is_exact());
/// ```
pub fn dnf(f: &Formula, max_branches: usize) -> Result<Dnf, BranchError> {
    let p = pnf(f);
    let n = count(&p);
    if n > max_branches as u64 {
        return Err(BranchError::TooManyBranches {
            count: n,
            limit: max_branches,
        });
    }
    let mut branches: Vec<Branch> = Vec::with_capacity(n as usize);
    for (formula, exact) in rewrite(&Arc::new(p)) {
        let formula = Arc::unwrap_or_clone(formula);
        match branches.iter_mut().find(|b| b.formula == formula) {
            Some(b) => b.exact &= exact,
            None => branches.push(Branch { formula, exact }),
        }
    }
    Ok(Dnf { branches })
}

// Sub-trees are shared `Arc`s: a rewrite allocates only the nodes it creates.
type Node = Arc<Formula>;
type Parts = Vec<(Node, bool)>;

/// The branches of `f`, each already flat (see [`flatten`]), by induction over the tree.
fn rewrite(f: &Node) -> Parts {
    match &**f {
        Formula::True
        | Formula::False
        | Formula::Atom(_)
        | Formula::Once(..)
        | Formula::Historically(..)
        | Formula::Since(..)
        | Formula::AlwaysUnbounded(_)
        | Formula::EventuallyUnbounded(_) => vec![(f.clone(), true)],
        // PNF has neither; map them through for robustness of the API.
        Formula::Not(_) | Formula::Implies(..) => rewrite(&Arc::new(pnf(f))),
        Formula::Or(l, r) => {
            let mut v = rewrite(l);
            v.extend(rewrite(r));
            v
        }
        Formula::And(l, r) => product(&rewrite(l), &rewrite(r), true, |a, b| {
            let mut parts: Vec<Node> = Vec::new();
            push_conjuncts(a, &mut parts);
            push_conjuncts(b, &mut parts);
            chain(parts)
        }),
        Formula::Eventually(i, g) => rewrite(g)
            .into_iter()
            .map(|(b, e)| (Arc::new(Formula::Eventually(*i, b)), e))
            .collect(),
        Formula::Always(i, g) if response(g).is_some() => {
            let (trigger, then) = response(g).expect("checked by the guard");
            let trigger = Arc::new(Formula::outside(trigger));
            let parts = rewrite(then);
            let exact = parts.len() == 1;
            parts
                .into_iter()
                .map(|(b, e)| {
                    let body = Arc::new(Formula::Or(trigger.clone(), b));
                    (Arc::new(Formula::Always(*i, body)), e && exact)
                })
                .collect()
        }
        Formula::Always(i, g) => {
            let parts = rewrite(g);
            let split = parts.len() > 1;
            parts
                .into_iter()
                .map(|(b, e)| (Arc::new(Formula::Always(*i, b)), e && !split))
                .collect()
        }
        Formula::Until(i, l, r) => {
            let (ls, rs) = (rewrite(l), rewrite(r));
            let exact = ls.len() == 1;
            product(&ls, &rs, exact, |a, b| {
                Arc::new(Formula::Until(*i, a.clone(), b.clone()))
            })
        }
        Formula::Release(i, l, r) => {
            let (ls, rs) = (rewrite(l), rewrite(r));
            let exact = ls.len() == 1 && rs.len() == 1;
            product(&ls, &rs, exact, |a, b| {
                Arc::new(Formula::Release(*i, a.clone(), b.clone()))
            })
        }
    }
}

fn product(ls: &Parts, rs: &Parts, exact: bool, make: impl Fn(&Node, &Node) -> Node) -> Parts {
    let mut out = Vec::with_capacity(ls.len() * rs.len());
    for (a, ea) in ls {
        for (b, eb) in rs {
            out.push((make(a, b), exact && *ea && *eb));
        }
    }
    out
}

/// Appends the conjuncts of a flat formula, skipping `true` and repeats.
fn push_conjuncts(f: &Node, parts: &mut Vec<Node>) {
    match &**f {
        Formula::And(l, r) => {
            push_conjuncts(l, parts);
            push_conjuncts(r, parts);
        }
        Formula::True => {}
        _ => {
            if !parts.contains(f) {
                parts.push(f.clone());
            }
        }
    }
}

/// The left-nested conjunction of `parts`; `true` when empty.
fn chain(parts: Vec<Node>) -> Node {
    parts
        .into_iter()
        .reduce(|l, r| Arc::new(Formula::And(l, r)))
        .unwrap_or_else(|| Arc::new(Formula::True))
}

/// The top-level conjuncts of `f` (nested `&` opened up), in order.
pub fn conjuncts(f: &Formula) -> Vec<&Formula> {
    let mut out = Vec::new();
    fn go<'a>(f: &'a Formula, out: &mut Vec<&'a Formula>) {
        match f {
            Formula::And(l, r) => {
                go(l, out);
                go(r, out);
            }
            g => out.push(g),
        }
    }
    go(f, &mut out);
    out
}

/// Flattens conjunctions everywhere in `f`: one left-nested chain per conjunction, `true`
/// conjuncts and repeats dropped (both exact for robustness).
pub fn flatten(f: &Formula) -> Formula {
    Arc::unwrap_or_clone(flat(&Arc::new(f.clone())))
}

fn flat(f: &Node) -> Node {
    let n = |g: &Node| flat(g);
    match &**f {
        Formula::And(..) => {
            let mut parts = Vec::new();
            for c in conjuncts(f) {
                push_conjuncts(&flat(&Arc::new(c.clone())), &mut parts);
            }
            chain(parts)
        }
        Formula::True | Formula::False | Formula::Atom(_) => f.clone(),
        Formula::Not(g) => Arc::new(Formula::Not(n(g))),
        Formula::Or(l, r) => Arc::new(Formula::Or(n(l), n(r))),
        Formula::Implies(l, r) => Arc::new(Formula::Implies(n(l), n(r))),
        Formula::Eventually(i, g) => Arc::new(Formula::Eventually(*i, n(g))),
        Formula::Always(i, g) => Arc::new(Formula::Always(*i, n(g))),
        Formula::Until(i, l, r) => Arc::new(Formula::Until(*i, n(l), n(r))),
        Formula::Release(i, l, r) => Arc::new(Formula::Release(*i, n(l), n(r))),
        Formula::Once(i, g) => Arc::new(Formula::Once(*i, n(g))),
        Formula::Historically(i, g) => Arc::new(Formula::Historically(*i, n(g))),
        Formula::Since(i, l, r) => Arc::new(Formula::Since(*i, n(l), n(r))),
        Formula::AlwaysUnbounded(g) => Arc::new(Formula::AlwaysUnbounded(n(g))),
        Formula::EventuallyUnbounded(g) => Arc::new(Formula::EventuallyUnbounded(n(g))),
    }
}
