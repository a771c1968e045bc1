//! Tokens of the formula text, with their byte spans.

use std::ops::Range;

use crate::error::ParseError;

#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Tok {
    Ident(String),
    /// A number literal and its text (interval bounds must be whole numbers).
    Number(f64, String),
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
    Colon,
    /// `@name`: a region label.
    Label(String),
    Not,
    And,
    Or,
    Implies,
    Cmp(crate::formula::Cmp),
    Plus,
    Minus,
    Star,
    End,
}

impl Tok {
    pub(crate) fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("`{s}`"),
            Tok::Number(_, s) => format!("number `{s}`"),
            Tok::LParen => "`(`".into(),
            Tok::RParen => "`)`".into(),
            Tok::LBracket => "`[`".into(),
            Tok::RBracket => "`]`".into(),
            Tok::Comma => "`,`".into(),
            Tok::Colon => "`:`".into(),
            Tok::Label(s) => format!("label `@{s}`"),
            Tok::Not => "`!`".into(),
            Tok::And => "`&`".into(),
            Tok::Or => "`|`".into(),
            Tok::Implies => "`->`".into(),
            Tok::Cmp(c) => format!("`{}`", c.symbol()),
            Tok::Plus => "`+`".into(),
            Tok::Minus => "`-`".into(),
            Tok::Star => "`*`".into(),
            Tok::End => "end of input".into(),
        }
    }
}

#[derive(Clone, Debug)]
pub(crate) struct Token {
    pub tok: Tok,
    pub span: Range<usize>,
}

pub(crate) fn tokenize(text: &str) -> Result<Vec<Token>, ParseError> {
    use crate::formula::Cmp;
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let start = i;
        let two = |s: &[u8]| bytes[i..].starts_with(s);
        let (tok, len) = if two(b"->") || two(b"=>") {
            (Tok::Implies, 2)
        } else if two(b"&&") || two(b"/\\") {
            (Tok::And, 2)
        } else if two(b"||") || two(b"\\/") {
            (Tok::Or, 2)
        } else if two(b">=") {
            (Tok::Cmp(Cmp::Ge), 2)
        } else if two(b"<=") {
            (Tok::Cmp(Cmp::Le), 2)
        } else {
            match c {
                b'(' => (Tok::LParen, 1),
                b')' => (Tok::RParen, 1),
                b'[' => (Tok::LBracket, 1),
                b']' => (Tok::RBracket, 1),
                b',' => (Tok::Comma, 1),
                b':' => (Tok::Colon, 1),
                b'@' => {
                    let len = bytes[i + 1..]
                        .iter()
                        .take_while(|b| b.is_ascii_alphanumeric() || **b == b'_')
                        .count();
                    if len == 0 {
                        return Err(ParseError {
                            span: i..i + 1,
                            expected: "a label name after `@`".into(),
                            found: "`@`".into(),
                        });
                    }
                    (Tok::Label(text[i + 1..i + 1 + len].to_string()), len + 1)
                }
                b'!' | b'~' => (Tok::Not, 1),
                b'&' => (Tok::And, 1),
                b'|' => (Tok::Or, 1),
                b'>' => (Tok::Cmp(Cmp::Gt), 1),
                b'<' => (Tok::Cmp(Cmp::Lt), 1),
                b'+' => (Tok::Plus, 1),
                b'-' => (Tok::Minus, 1),
                b'*' => (Tok::Star, 1),
                b'0'..=b'9' | b'.' => {
                    let len = number_len(&bytes[i..]);
                    let s = &text[i..i + len];
                    match s.parse::<f64>() {
                        Ok(v) if v.is_finite() => (Tok::Number(v, s.to_string()), len),
                        _ => {
                            return Err(ParseError {
                                span: i..i + len,
                                expected: "a finite number".into(),
                                found: format!("`{s}`"),
                            });
                        }
                    }
                }
                c if c.is_ascii_alphabetic() || c == b'_' => {
                    let len = bytes[i..]
                        .iter()
                        .take_while(|b| b.is_ascii_alphanumeric() || **b == b'_')
                        .count();
                    (Tok::Ident(text[i..i + len].to_string()), len)
                }
                _ => {
                    let ch = text[i..].chars().next().unwrap_or('?');
                    return Err(ParseError {
                        span: i..i + ch.len_utf8(),
                        expected: "a formula".into(),
                        found: format!("unexpected character `{ch}`"),
                    });
                }
            }
        };
        i += len;
        out.push(Token {
            tok,
            span: start..i,
        });
    }
    out.push(Token {
        tok: Tok::End,
        span: text.len()..text.len(),
    });
    Ok(out)
}

/// Length of the number literal at the start of `b`: digits, an optional fraction and exponent.
fn number_len(b: &[u8]) -> usize {
    let digits = |from: usize| b[from..].iter().take_while(|c| c.is_ascii_digit()).count();
    let mut n = digits(0);
    if b.get(n) == Some(&b'.') {
        n += 1 + digits(n + 1);
    }
    if matches!(b.get(n), Some(b'e' | b'E')) {
        let mut m = n + 1;
        if matches!(b.get(m), Some(b'+' | b'-')) {
            m += 1;
        }
        let d = digits(m);
        if d > 0 {
            n = m + d;
        }
    }
    n
}
