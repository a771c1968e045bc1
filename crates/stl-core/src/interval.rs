//! Discrete time intervals `[a, b]` with `0 <= a <= b`.

use serde::{Deserialize, Serialize};

use crate::error::IntervalError;

/// A closed interval of discrete time steps `[a, b]` with `a <= b`.
///
/// The type cannot hold an empty or reversed interval: [`Interval::new`] and deserialisation both
/// check `a <= b`.
///
/// ```
/// use stl_core::Interval;
/// let i = Interval::new(2, 5).unwrap();
/// assert_eq!((i.start(), i.end(), i.width()), (2, 5, 3));
/// assert!(Interval::new(5, 2).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "RawInterval", into = "RawInterval")]
pub struct Interval {
    a: usize,
    b: usize,
}

#[derive(Serialize, Deserialize)]
struct RawInterval {
    a: usize,
    b: usize,
}

impl TryFrom<RawInterval> for Interval {
    type Error = IntervalError;
    fn try_from(raw: RawInterval) -> Result<Self, Self::Error> {
        Interval::new(raw.a, raw.b)
    }
}

impl From<Interval> for RawInterval {
    fn from(i: Interval) -> Self {
        RawInterval { a: i.a, b: i.b }
    }
}

impl Interval {
    /// The interval `[a, b]`; an error when `a > b`.
    pub fn new(a: usize, b: usize) -> Result<Self, IntervalError> {
        if a > b {
            Err(IntervalError { start: a, end: b })
        } else {
            Ok(Interval { a, b })
        }
    }

    /// The single step `[t, t]`.
    pub fn point(t: usize) -> Self {
        Interval { a: t, b: t }
    }

    /// First step `a`.
    pub fn start(&self) -> usize {
        self.a
    }

    /// Last step `b`.
    pub fn end(&self) -> usize {
        self.b
    }

    /// `b - a` (zero for a single step).
    pub fn width(&self) -> usize {
        self.b - self.a
    }

    /// Whether step `t` lies in `[a, b]`.
    pub fn contains(&self, t: usize) -> bool {
        self.a <= t && t <= self.b
    }

    /// The interval moved later by `offset` steps.
    pub fn shift(&self, offset: usize) -> Self {
        Interval {
            a: self.a + offset,
            b: self.b + offset,
        }
    }
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{},{}]", self.a, self.b)
    }
}
