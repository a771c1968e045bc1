//! `Display` for formulas: text that [`crate::parse`] reads back to the same tree.
//!
//! Parentheses are written only where precedence and associativity need them, so printing is
//! also a readable pretty-printer.

use std::fmt;

use crate::formula::{AbsPredicate, Atom, Formula, LinearPredicate, Term};

// Binding strength, loosest first, matching the parser.
const IMPLIES: u8 = 1;
const OR: u8 = 2;
const AND: u8 = 3;
const UNTIL: u8 = 4;
const UNARY: u8 = 5;
const PRIMARY: u8 = 6;

fn precedence(f: &Formula) -> u8 {
    match f {
        Formula::Implies(..) => IMPLIES,
        Formula::Or(..) => OR,
        Formula::And(..) => AND,
        Formula::Until(..) | Formula::Release(..) | Formula::Since(..) => UNTIL,
        Formula::Not(_)
        | Formula::Eventually(..)
        | Formula::Always(..)
        | Formula::Once(..)
        | Formula::Historically(..)
        | Formula::AlwaysUnbounded(_)
        | Formula::EventuallyUnbounded(_) => UNARY,
        Formula::True | Formula::False | Formula::Atom(_) => PRIMARY,
    }
}

fn write_at(f: &Formula, min: u8, out: &mut fmt::Formatter<'_>) -> fmt::Result {
    if precedence(f) < min {
        write!(out, "(")?;
        write_node(f, out)?;
        write!(out, ")")
    } else {
        write_node(f, out)
    }
}

fn write_node(f: &Formula, out: &mut fmt::Formatter<'_>) -> fmt::Result {
    match f {
        Formula::True => write!(out, "true"),
        Formula::False => write!(out, "false"),
        Formula::Atom(a) => write!(out, "{a}"),
        Formula::Not(g) => {
            write!(out, "!")?;
            write_at(g, UNARY, out)
        }
        Formula::Eventually(i, g) => {
            write!(out, "F{i} ")?;
            write_at(g, UNARY, out)
        }
        Formula::Always(i, g) => {
            write!(out, "G{i} ")?;
            write_at(g, UNARY, out)
        }
        Formula::Implies(l, r) => {
            write_at(l, OR, out)?;
            write!(out, " -> ")?;
            write_at(r, IMPLIES, out)
        }
        Formula::Or(l, r) => {
            write_at(l, OR, out)?;
            write!(out, " | ")?;
            write_at(r, AND, out)
        }
        Formula::And(l, r) => {
            write_at(l, AND, out)?;
            write!(out, " & ")?;
            write_at(r, UNTIL, out)
        }
        Formula::Until(i, l, r) => {
            write_at(l, UNTIL, out)?;
            write!(out, " U{i} ")?;
            write_at(r, UNARY, out)
        }
        Formula::Release(i, l, r) => {
            write_at(l, UNTIL, out)?;
            write!(out, " R{i} ")?;
            write_at(r, UNARY, out)
        }
        Formula::Since(i, l, r) => {
            write_at(l, UNTIL, out)?;
            write!(out, " since{i} ")?;
            write_at(r, UNARY, out)
        }
        Formula::Once(i, g) => {
            write!(out, "once{i} ")?;
            write_at(g, UNARY, out)
        }
        Formula::Historically(i, g) => {
            write!(out, "historically{i} ")?;
            write_at(g, UNARY, out)
        }
        Formula::AlwaysUnbounded(g) => {
            write!(out, "G ")?;
            write_at(g, UNARY, out)
        }
        Formula::EventuallyUnbounded(g) => {
            write!(out, "F ")?;
            write_at(g, UNARY, out)
        }
    }
}

impl fmt::Display for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_node(self, f)
    }
}

impl fmt::Display for Atom {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Atom::Linear(p) => write!(f, "{p}"),
            Atom::Region(r) if r.inside => write!(f, "in({})", r.region),
            Atom::Region(r) => write!(f, "out({})", r.region),
            Atom::Abs(p) => write!(f, "{p}"),
        }
    }
}

/// Writes `terms` as a sum (`2*x - y`), `0` when there are none and `constant` is zero.
fn write_sum(terms: &[Term], constant: f64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    if terms.is_empty() {
        return write!(f, "{constant}");
    }
    for (k, term) in terms.iter().enumerate() {
        let negative = term.coeff.is_sign_negative();
        let magnitude = term.coeff.abs();
        match (k, negative) {
            (0, false) => {}
            (0, true) => write!(f, "-")?,
            (_, false) => write!(f, " + ")?,
            (_, true) => write!(f, " - ")?,
        }
        if magnitude == 1.0 {
            write!(f, "{}", term.var)?;
        } else {
            write!(f, "{magnitude}*{}", term.var)?;
        }
    }
    if constant != 0.0 {
        let sign = if constant < 0.0 { '-' } else { '+' };
        write!(f, " {sign} {}", constant.abs())?;
    }
    Ok(())
}

impl fmt::Display for AbsPredicate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "abs(")?;
        write_sum(&self.terms, self.offset, f)?;
        write!(f, ") {} {}", self.cmp.symbol(), self.rhs)
    }
}

impl fmt::Display for LinearPredicate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_sum(&self.terms, 0.0, f)?;
        write!(f, " {} {}", self.cmp.symbol(), self.rhs)
    }
}
