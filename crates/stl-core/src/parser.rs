//! Recursive-descent parser for STL text.
//!
//! Grammar, loosest binding first (`->` is right-associative, the binary operators below it are
//! left-associative):
//!
//! ```text
//! formula  := or ( ('->' | 'implies') formula )?
//! or       := and ( ('|' | 'or') and )*
//! and      := until ( ('&' | 'and') until )*
//! until    := unary ( ('U' | 'until' | 'R' | 'release') interval unary )*
//! unary    := ('!' | 'not') unary
//!           | ('F' | 'eventually' | 'G' | 'always') interval unary
//!           | primary
//! primary  := '(' formula ')' | 'true' | 'false' | 'in' '(' NAME ')' | 'out' '(' NAME ')'
//!           | linear CMP linear
//! linear   := ['-' | '+'] term (('+' | '-') term)*
//! term     := NUMBER ['*' NAME] | NAME
//! interval := '[' INT ',' INT ']'
//! ```
//!
//! The words `F G U R true false in out not and or implies eventually always until release`
//! are reserved and cannot name signal components.

use crate::error::ParseError;
use crate::formula::{Atom, Formula, LinearPredicate, RegionPredicate, Term};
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
];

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
    let tokens = tokenize(text)?;
    let mut p = Parser {
        tokens,
        pos: 0,
        depth: 0,
    };
    let f = p.formula()?;
    p.expect_end()?;
    Ok(f)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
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
            let release = if self.is_word(&["U", "until"]) {
                false
            } else if self.is_word(&["R", "release"]) {
                true
            } else {
                return Ok(lhs);
            };
            self.bump();
            let i = self.interval()?;
            let rhs = self.unary()?;
            lhs = if release {
                Formula::release(i, lhs, rhs)
            } else {
                Formula::until(i, lhs, rhs)
            };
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
                let i = p.interval()?;
                return Ok(Formula::eventually(i, p.unary()?));
            }
            if p.is_word(&["G", "always"]) {
                p.bump();
                let i = p.interval()?;
                return Ok(Formula::always(i, p.unary()?));
            }
            p.primary()
        })
    }

    fn interval(&mut self) -> Result<Interval, ParseError> {
        let open = self.expect(Tok::LBracket, "`[` opening a time interval")?;
        let a = self.step()?;
        self.expect(Tok::Comma, "`,` between the interval bounds")?;
        let b = self.step()?;
        let close = self.expect(Tok::RBracket, "`]` closing the time interval")?;
        Interval::new(a, b).map_err(|e| ParseError {
            span: open.span.start..close.span.end,
            expected: "an interval [a,b] with a <= b".into(),
            found: format!("[{},{}]", e.start, e.end),
        })
    }

    fn step(&mut self) -> Result<usize, ParseError> {
        match self.peek().clone() {
            Tok::Number(_, text) => match text.parse::<usize>() {
                Ok(v) => {
                    self.bump();
                    Ok(v)
                }
                Err(_) => Err(self.error("a whole number of steps")),
            },
            _ => Err(self.error("a whole number of steps")),
        }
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
                let name = self.name("a region name")?;
                self.expect(Tok::RParen, "`)` after the region name")?;
                Ok(Formula::Atom(Atom::Region(RegionPredicate {
                    region: name,
                    inside: w == "in",
                })))
            }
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
