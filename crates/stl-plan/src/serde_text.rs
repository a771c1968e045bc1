//! Serialising values by their text (formulas as they print, errors as their message), so that JSON output stays readable.

use serde::Serializer;

/// Serialises `v` as its `Display` text.
pub(crate) fn display<T: std::fmt::Display, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}
