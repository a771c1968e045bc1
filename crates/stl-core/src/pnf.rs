//! Positive normal form: negations pushed down to the atoms and absorbed by them.

use crate::formula::{Atom, Formula};

/// The positive normal form of `f`: no `!` and no `->` remain; negated atoms are flipped
/// (`!(x > 1)` becomes `x <= 1`, `!in(A)` becomes `out(A)`), using
/// `!F = G!`, `!G = F!`, `!(p U q) = !p R !q`, `!(p R q) = !p U !q`, De Morgan and
/// `a -> b = !a | b`, and for the monitoring forms `!once = historically !`,
/// `!historically = once !` and `!G = F !`, `!F = G !` unbounded. The syntax has no dual of
/// `since`, so a negation over a `since` stays there (its operands in PNF). Robustness is
/// unchanged, exactly.
///
/// ```
/// use stl_core::{parse, pnf};
/// let f = parse("!(F[0,5] in(A) -> x > 1)").unwrap();
/// assert_eq!(pnf(&f).to_string(), "F[0,5] in(A) & x <= 1");
/// ```
pub fn pnf(f: &Formula) -> Formula {
    push(f, false)
}

/// Whether `f` is in positive normal form (a `!` only directly over a `since`).
pub fn is_pnf(f: &Formula) -> bool {
    let mut ok = true;
    f.visit(&mut |g| match g {
        Formula::Not(h) if !matches!(**h, Formula::Since(..)) => ok = false,
        Formula::Implies(..) => ok = false,
        _ => {}
    });
    ok
}

fn push(f: &Formula, negate: bool) -> Formula {
    match (f, negate) {
        (Formula::True, false) | (Formula::False, true) => Formula::True,
        (Formula::False, false) | (Formula::True, true) => Formula::False,
        (Formula::Atom(a), false) => Formula::Atom(a.clone()),
        (Formula::Atom(a), true) => Formula::Atom(Atom::negated(a)),
        (Formula::Not(g), n) => push(g, !n),
        (Formula::And(l, r), false) => Formula::and(push(l, false), push(r, false)),
        (Formula::And(l, r), true) => Formula::or(push(l, true), push(r, true)),
        (Formula::Or(l, r), false) => Formula::or(push(l, false), push(r, false)),
        (Formula::Or(l, r), true) => Formula::and(push(l, true), push(r, true)),
        (Formula::Implies(l, r), false) => Formula::or(push(l, true), push(r, false)),
        (Formula::Implies(l, r), true) => Formula::and(push(l, false), push(r, true)),
        (Formula::Eventually(i, g), false) => Formula::eventually(*i, push(g, false)),
        (Formula::Eventually(i, g), true) => Formula::always(*i, push(g, true)),
        (Formula::Always(i, g), false) => Formula::always(*i, push(g, false)),
        (Formula::Always(i, g), true) => Formula::eventually(*i, push(g, true)),
        (Formula::Until(i, l, r), false) => Formula::until(*i, push(l, false), push(r, false)),
        (Formula::Until(i, l, r), true) => Formula::release(*i, push(l, true), push(r, true)),
        (Formula::Release(i, l, r), false) => Formula::release(*i, push(l, false), push(r, false)),
        (Formula::Release(i, l, r), true) => Formula::until(*i, push(l, true), push(r, true)),
        (Formula::Once(i, g), false) => Formula::once(*i, push(g, false)),
        (Formula::Once(i, g), true) => Formula::historically(*i, push(g, true)),
        (Formula::Historically(i, g), false) => Formula::historically(*i, push(g, false)),
        (Formula::Historically(i, g), true) => Formula::once(*i, push(g, true)),
        (Formula::Since(i, l, r), n) => {
            let since = Formula::since(*i, push(l, false), push(r, false));
            if n { Formula::not(since) } else { since }
        }
        (Formula::AlwaysUnbounded(g), false) => Formula::AlwaysUnbounded(push(g, false).into()),
        (Formula::AlwaysUnbounded(g), true) => Formula::EventuallyUnbounded(push(g, true).into()),
        (Formula::EventuallyUnbounded(g), false) => {
            Formula::EventuallyUnbounded(push(g, false).into())
        }
        (Formula::EventuallyUnbounded(g), true) => Formula::AlwaysUnbounded(push(g, true).into()),
    }
}
