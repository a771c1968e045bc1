//! The error types of `stl-core`.

use std::ops::Range;

use thiserror::Error;

/// A reversed interval `[a, b]` with `a > b`.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("empty interval [{start},{end}]: the start must not exceed the end")]
pub struct IntervalError {
    /// The requested start.
    pub start: usize,
    /// The requested end.
    pub end: usize,
}

/// A formula text that does not parse, with the byte span where it went wrong.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("parse error at bytes {}..{}: expected {expected}, found {found}", span.start, span.end)]
pub struct ParseError {
    /// Byte range of the offending token in the input.
    pub span: Range<usize>,
    /// What the parser expected there.
    pub expected: String,
    /// What it found instead.
    pub found: String,
}

impl ParseError {
    /// The input's line that holds the error with a caret line under the offending part, for
    /// a command line to print beneath the message.
    ///
    /// ```
    /// let text = "F[0,5] in(A) & & G[0,2] x > 1";
    /// let e = stl_core::parse(text).unwrap_err();
    /// assert_eq!(e.caret(text), "F[0,5] in(A) & & G[0,2] x > 1\n               ^");
    /// ```
    pub fn caret(&self, input: &str) -> String {
        let start = self.span.start.min(input.len());
        let line_start = input[..start].rfind('\n').map_or(0, |k| k + 1);
        let line_end = input[start..].find('\n').map_or(input.len(), |k| start + k);
        let line = &input[line_start..line_end];
        let end = self.span.end.clamp(start, line_end);
        let pad = input[line_start..start].chars().count();
        let width = input[start..end].chars().count().max(1);
        format!("{line}\n{}{}", " ".repeat(pad), "^".repeat(width))
    }
}

/// Every error that `stl-core` reports.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum StlError {
    /// The formula text does not parse.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// A reversed interval.
    #[error(transparent)]
    Interval(#[from] IntervalError),
    /// `in(NAME)` names a region the environment does not know.
    #[error("unknown region `{0}`")]
    UnknownRegion(String),
    /// A region shape that has no meaning (a box with min > max, a negative radius, NaN).
    #[error("invalid shape for region `{name}`: {reason}")]
    InvalidShape {
        /// The region's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A predicate names a signal component the signal does not have.
    #[error("the signal has no component `{name}` (it has: {available})")]
    MissingComponent {
        /// The component the formula asks for.
        name: String,
        /// The components that the signal has, comma separated.
        available: String,
    },
    /// A signal value that is NaN or infinite.
    #[error("signal component `{component}` is {value} at sample {index}")]
    NonFiniteSample {
        /// The component.
        component: String,
        /// The sample index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A coefficient or constant of a linear predicate that is NaN or infinite.
    #[error("linear predicate `{0}` has a non-finite coefficient or constant")]
    NonFinitePredicate(String),
    /// Columns of different lengths, no samples, or a repeated component name.
    #[error("malformed signal: {0}")]
    MalformedSignal(String),
    /// The signal is shorter than the formula needs.
    #[error(
        "the formula needs at least {needed} samples (horizon {horizon}), the signal has {got}"
    )]
    SignalTooShort {
        /// Samples needed: horizon + 1.
        needed: usize,
        /// The formula's horizon.
        horizon: usize,
        /// Samples in the signal.
        got: usize,
    },
    /// Progression of a past operator (what it asks depends on steps before the prefix's
    /// start as well); a monitor evaluates it on the whole signal.
    #[error("cannot progress `{0}`: past operators are monitored over the whole signal")]
    PastNotProgressed(String),
    /// Progressing a formula through a prefix built more sub-formulas than allowed.
    #[error("progressing the formula through the prefix built more than {limit} sub-formulas")]
    ProgressionTooLarge {
        /// The limit ([`crate::MAX_PROGRESSION_NODES`]).
        limit: usize,
    },
}
