//! Recursive-descent parser for STL text.
//!
//! Grammar, loosest binding first (`->` is right-associative, the binary operators below it are
//! left-associative):
//!
//! ```text
//! formula  := or ( ('->' | 'implies') formula )?
//! or       := and ( ('|' | 'or') and )*
//! and      := until ( ('&' | 'and') until )*
//! until    := unary ( ('U' | 'until' | 'R' | 'release' | 'since') interval unary )*
//! unary    := ('!' | 'not') unary
//!           | ('F' | 'eventually' | 'G' | 'always') [interval] unary
//!           | ('once' | 'historically') interval unary
//!           | primary
//! primary  := '(' formula ')' | 'true' | 'false' | ('in' | 'out') '(' (NAME | '@' NAME) ')'
//!           | linear CMP linear | 'abs' '(' linear ')' CMP NUMBER
//! linear   := ['-' | '+'] term (('+' | '-') term)*
//! term     := NUMBER ['*' NAME] | NAME
//! interval := '[' BOUND (',' | ':') BOUND ']'
//! ```
//!
//! `F`/`G` without an interval are unbounded (over the rest of the signal); `once`,
//! `historically` and `since` look back and need a bound. Bounds are whole steps, or seconds
//! with [`ParseOptions::seconds`] (each bound must be a whole number of sampling periods).
//! `@NAME` is a label: `in(@charger)` holds in every region labelled `charger`.
//!
//! The words `F G U R true false in out not and or implies eventually always until release
//! once historically since abs` are reserved and cannot name signal components.

use crate::error::ParseError;
use crate::formula::{
    AbsPredicate, Atom, Formula, LABEL_SIGIL, LinearPredicate, RegionPredicate, Term,
};
use crate::interval::Interval;
use crate::lexer::{Tok, Token, tokenize};

/// Words that cannot be used as component or region names.
pub const RESERVED: &[&str] = &[
    "F",
    "G",
    "U",
    "R",
    "true",
    "false",
    "in",
    "out",
    "not",
    "and",
    "or",
    "implies",
    "eventually",
    "always",
    "until",
    "release",
    "once",
    "historically",
    "since",
    "abs",
];

/// How interval bounds are read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Bounds {
    /// Whole numbers of steps (`F[0,10]`).
    #[default]
    Steps,
    /// Seconds, with this sampling period in seconds: `F[0.5:1.5]` at a period of 0.5 is
    /// `F[1,3]`. A bound that is not a whole number of periods is refused.
    Seconds(f64),
}

/// Options of [`parse_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ParseOptions {
    /// How interval bounds are read.
    pub bounds: Bounds,
}

impl ParseOptions {
    /// Bounds in seconds at sampling period `period` (seconds, positive and finite).
    pub fn seconds(period: f64) -> ParseOptions {
        ParseOptions {
            bounds: Bounds::Seconds(period),
        }
    }
}

/// How close to a whole number of periods a bound in seconds must be (relative).
const PERIOD_TOLERANCE: f64 = 1e-9;

/// Nesting deeper than this is refused, so that hostile input cannot overflow the stack.
const MAX_DEPTH: usize = 256;

/// Parses STL text in the symbolic or the keyword form.
///
/// ```
/// use stl_core::parse;
/// let f = parse("F[0,10] (in(A) | in(B)) & G[0,20] !in(C)").unwrap();
/// assert_eq!(f.horizon(), 20);
/// let g = parse("eventually[0,10] (in(A) or in(B)) and always[0,20] not in(C)").unwrap();
/// assert_eq!(f, g);
/// let err = parse("F[5,2] in(A)").unwrap_err();
/// assert_eq!(err.span, 1..6);
/// ```
pub fn parse(text: &str) -> Result<Formula, ParseError> {
    parse_with(text, &ParseOptions::default())
}

/// Parses STL text with its interval bounds read as `options` says.
///
/// ```
/// use stl_core::{ParseOptions, parse, parse_with};
/// // rtamt's form: bounds in seconds, sampled every 0.5 s.
/// let f = parse_with("eventually[0.5:1.5] (x >= 1)", &ParseOptions::seconds(0.5)).unwrap();
/// assert_eq!(f, parse("F[1,3] x >= 1").unwrap());
/// let e = parse_with("F[0:0.7] x > 0", &ParseOptions::seconds(0.5)).unwrap_err();
/// assert!(e.expected.contains("multiple of the sampling period 0.5"), "{e}");
/// ```
pub fn parse_with(text: &str, options: &ParseOptions) -> Result<Formula, ParseError> {
    if let Bounds::Seconds(period) = options.bounds
        && !(period.is_finite() && period > 0.0)
    {
        return Err(ParseError {
            span: 0..0,
            expected: "a positive, finite sampling period".into(),
            found: format!("{period}"),
        });
    }
    let tokens = tokenize(text)?;
    let mut p = Parser {
        tokens,
        pos: 0,
        depth: 0,
        bounds: options.bounds,
    };
    let f = p.formula()?;
    p.expect_end()?;
    Ok(f)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
    bounds: Bounds,
}

impl Parser {
    fn peek(&self) -> &Tok {
        &self.tokens[self.pos].tok
    }

    fn bump(&mut self) -> Token {
        let t = self.tokens[self.pos].clone();
        if self.pos + 1 < self.tokens.len() {
            self.pos += 1;
        }
        t
    }

    fn error(&self, expected: &str) -> ParseError {
        let t = &self.tokens[self.pos];
        ParseError {
            span: t.span.clone(),
            expected: expected.to_string(),
            found: t.tok.describe(),
        }
    }

    fn is_word(&self, words: &[&str]) -> bool {
        matches!(self.peek(), Tok::Ident(s) if words.contains(&s.as_str()))
    }

    fn expect(&mut self, tok: Tok, what: &str) -> Result<Token, ParseError> {
        if *self.peek() == tok {
            Ok(self.bump())
        } else {
            Err(self.error(what))
        }
    }

    fn expect_end(&self) -> Result<(), ParseError> {
        if *self.peek() == Tok::End {
            Ok(())
        } else {
            Err(self.error("an operator or end of input"))
        }
    }

    fn nested<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, ParseError>,
    ) -> Result<T, ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(&format!("at most {MAX_DEPTH} levels of nesting")));
        }
        let r = f(self);
        self.depth -= 1;
        r
    }

    fn formula(&mut self) -> Result<Formula, ParseError> {
        self.nested(|p| {
            let lhs = p.or()?;
            if *p.peek() == Tok::Implies || p.is_word(&["implies"]) {
                p.bump();
                let rhs = p.formula()?;
                Ok(Formula::implies(lhs, rhs))
            } else {
                Ok(lhs)
            }
        })
    }

    fn or(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.and()?;
        while *self.peek() == Tok::Or || self.is_word(&["or"]) {
            self.bump();
            let rhs = self.and()?;
            lhs = Formula::or(lhs, rhs);
        }
        Ok(lhs)
    }

    fn and(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.until()?;
        while *self.peek() == Tok::And || self.is_word(&["and"]) {
            self.bump();
            let rhs = self.until()?;
            lhs = Formula::and(lhs, rhs);
        }
        Ok(lhs)
    }

    fn until(&mut self) -> Result<Formula, ParseError> {
        let mut lhs = self.unary()?;
        loop {
            let make: fn(Interval, Formula, Formula) -> Formula = if self.is_word(&["U", "until"]) {
                Formula::until
            } else if self.is_word(&["R", "release"]) {
                Formula::release
            } else if self.is_word(&["since"]) {
                Formula::since
            } else {
                return Ok(lhs);
            };
            self.bump();
            let i = self.interval()?;
            let rhs = self.unary()?;
            lhs = make(i, lhs, rhs);
        }
    }

    fn unary(&mut self) -> Result<Formula, ParseError> {
        self.nested(|p| {
            if *p.peek() == Tok::Not || p.is_word(&["not"]) {
                p.bump();
                return Ok(Formula::not(p.unary()?));
            }
            if p.is_word(&["F", "eventually"]) {
                p.bump();
                if *p.peek() != Tok::LBracket {
                    return Ok(Formula::EventuallyUnbounded(p.unary()?.into()));
                }
                let i = p.interval()?;
                return Ok(Formula::eventually(i, p.unary()?));
            }
            if p.is_word(&["G", "always"]) {
                p.bump();
                if *p.peek() != Tok::LBracket {
                    return Ok(Formula::AlwaysUnbounded(p.unary()?.into()));
                }
                let i = p.interval()?;
                return Ok(Formula::always(i, p.unary()?));
            }
            if p.is_word(&["once", "historically"]) {
                let once = p.is_word(&["once"]);
                p.bump();
                if *p.peek() != Tok::LBracket {
                    return Err(
                        p.error("`[` opening the bound of a past operator (they are bounded)")
                    );
                }
                let i = p.interval()?;
                let body = p.unary()?;
                return Ok(if once {
                    Formula::once(i, body)
                } else {
                    Formula::historically(i, body)
                });
            }
            p.primary()
        })
    }

    fn interval(&mut self) -> Result<Interval, ParseError> {
        let open = self.expect(Tok::LBracket, "`[` opening a time interval")?;
        let a = self.step()?;
        if matches!(self.peek(), Tok::Comma | Tok::Colon) {
            self.bump();
        } else {
            return Err(self.error("`,` or `:` between the interval bounds"));
        }
        let b = self.step()?;
        let close = self.expect(Tok::RBracket, "`]` closing the time interval")?;
        Interval::new(a, b).map_err(|e| ParseError {
            span: open.span.start..close.span.end,
            expected: "an interval [a,b] with a <= b".into(),
            found: format!("[{},{}]", e.start, e.end),
        })
    }

    fn step(&mut self) -> Result<usize, ParseError> {
        let Tok::Number(value, text) = self.peek().clone() else {
            return Err(self.error(match self.bounds {
                Bounds::Steps => "a whole number of steps",
                Bounds::Seconds(_) => "a time bound in seconds",
            }));
        };
        let steps = match self.bounds {
            Bounds::Steps => text.parse::<usize>().map_err(|_| {
                self.error("a whole number of steps (bounds in seconds need a sampling period)")
            })?,
            Bounds::Seconds(period) => {
                let ratio = value / period;
                let steps = ratio.round();
                if (ratio - steps).abs() > PERIOD_TOLERANCE * ratio.abs().max(1.0)
                    || steps > usize::MAX as f64 / 2.0
                {
                    return Err(self.error(&format!(
                        "a bound that is a whole multiple of the sampling period {period} s"
                    )));
                }
                steps as usize
            }
        };
        self.bump();
        Ok(steps)
    }

    fn primary(&mut self) -> Result<Formula, ParseError> {
        match self.peek().clone() {
            Tok::LParen => {
                self.bump();
                let f = self.formula()?;
                self.expect(Tok::RParen, "`)`")?;
                Ok(f)
            }
            Tok::Ident(w) if w == "true" => {
                self.bump();
                Ok(Formula::True)
            }
            Tok::Ident(w) if w == "false" => {
                self.bump();
                Ok(Formula::False)
            }
            Tok::Ident(w) if w == "in" || w == "out" => {
                self.bump();
                self.expect(Tok::LParen, "`(` after `in`/`out`")?;
                let name = match self.peek().clone() {
                    Tok::Label(label) => {
                        self.bump();
                        format!("{LABEL_SIGIL}{label}")
                    }
                    _ => self.name("a region name or `@label`")?,
                };
                self.expect(Tok::RParen, "`)` after the region name")?;
                Ok(Formula::Atom(Atom::Region(RegionPredicate {
                    region: name,
                    inside: w == "in",
                })))
            }
            Tok::Ident(w) if w == "abs" => self.abs_comparison(),
            Tok::Ident(w) if RESERVED.contains(&w.as_str()) => {
                Err(self.error("a formula (reserved word in this position)"))
            }
            Tok::Ident(_) | Tok::Number(..) | Tok::Minus | Tok::Plus => self.comparison(),
            _ => Err(self.error("a formula")),
        }
    }

    fn name(&mut self, what: &str) -> Result<String, ParseError> {
        match self.peek().clone() {
            Tok::Ident(s) if !RESERVED.contains(&s.as_str()) => {
                self.bump();
                Ok(s)
            }
            _ => Err(self.error(what)),
        }
    }

    fn comparison(&mut self) -> Result<Formula, ParseError> {
        let (mut terms, lhs_const) = self.linear()?;
        let cmp = match self.peek() {
            Tok::Cmp(c) => *c,
            _ => return Err(self.error("a comparison `>`, `>=`, `<` or `<=`")),
        };
        self.bump();
        let (rhs_terms, rhs_const) = self.linear()?;
        terms.extend(rhs_terms.into_iter().map(|t| Term {
            coeff: -t.coeff,
            var: t.var,
        }));
        let rhs = if lhs_const == 0.0 {
            rhs_const
        } else {
            rhs_const - lhs_const
        };
        Ok(Formula::Atom(Atom::Linear(LinearPredicate {
            terms,
            cmp,
            rhs,
        })))
    }

    /// `abs(linear) CMP NUMBER`.
    fn abs_comparison(&mut self) -> Result<Formula, ParseError> {
        self.bump();
        self.expect(Tok::LParen, "`(` after `abs`")?;
        let (terms, offset) = self.linear()?;
        self.expect(Tok::RParen, "`)` closing `abs(..)`")?;
        let cmp = match self.peek() {
            Tok::Cmp(c) => *c,
            _ => return Err(self.error("a comparison `>`, `>=`, `<` or `<=` after `abs(..)`")),
        };
        self.bump();
        let (rhs_terms, rhs) = self.linear()?;
        if !rhs_terms.is_empty() {
            return Err(self.error("a number on the other side of a comparison with `abs(..)`"));
        }
        Ok(Formula::Atom(Atom::Abs(AbsPredicate {
            terms,
            offset,
            cmp,
            rhs,
        })))
    }

    /// A sum of terms: the variable terms in order, and the sum of the constants.
    fn linear(&mut self) -> Result<(Vec<Term>, f64), ParseError> {
        let mut terms = Vec::new();
        let mut constant = 0.0;
        let mut sign = match self.peek() {
            Tok::Minus => {
                self.bump();
                -1.0
            }
            Tok::Plus => {
                self.bump();
                1.0
            }
            _ => 1.0,
        };
        loop {
            match self.peek().clone() {
                Tok::Number(v, _) => {
                    self.bump();
                    if *self.peek() == Tok::Star {
                        self.bump();
                        let var = self.name("a signal component after `*`")?;
                        terms.push(Term {
                            coeff: sign * v,
                            var,
                        });
                    } else {
                        constant += sign * v;
                    }
                }
                Tok::Ident(s) if !RESERVED.contains(&s.as_str()) => {
                    self.bump();
                    terms.push(Term {
                        coeff: sign,
                        var: s,
                    });
                }
                _ => return Err(self.error("a number or a signal component")),
            }
            sign = match self.peek() {
                Tok::Plus => 1.0,
                Tok::Minus => -1.0,
                _ => return Ok((terms, constant)),
            };
            self.bump();
        }
    }
}

/// Whether `name` can name a signal component or region (an identifier that is not reserved).
pub fn is_valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !RESERVED.contains(&name)
}

impl std::str::FromStr for Formula {
    type Err = ParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formula::Cmp;

    #[test]
    fn negative_literal_is_minus_two() {
        let f = parse("x > -2.0").unwrap();
        assert_eq!(f, Formula::compare("x", Cmp::Gt, -2.0));
    }

    #[test]
    fn constants_move_to_the_right() {
        let f = parse("2*x - y + 1 <= 3").unwrap();
        let Formula::Atom(Atom::Linear(p)) = f else {
            panic!("not linear")
        };
        assert_eq!(p.rhs, 2.0);
        assert_eq!(p.terms[0].coeff, 2.0);
        assert_eq!(p.terms[1].coeff, -1.0);
    }
}
