//! Serialising values by their text (formulas as they print, errors as their message), so that JSON output stays readable.

use serde::Serializer;

/// Serialises `v` as its `Display` text.
pub(crate) fn display<T: std::fmt::Display, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

/// Serialises a ranking with its branches as text: `{order: [...], ruled_out: [...]}`, each
/// entry `{index, branch, exact, score}` and, when ruled out, `reason`.
pub(crate) fn ranking<S: Serializer>(r: &stl_branch::Ranking, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeStruct;

    #[derive(serde::Serialize)]
    struct Entry<'a> {
        index: usize,
        branch: String,
        exact: bool,
        score: &'a stl_branch::BranchScore,
        #[serde(skip_serializing_if = "Option::is_none")]
        reason: Option<&'a stl_branch::RuleOut>,
    }
    let order: Vec<Entry<'_>> = r
        .order
        .iter()
        .map(|b| Entry {
            index: b.index,
            branch: b.branch.formula.to_string(),
            exact: b.branch.exact,
            score: &b.score,
            reason: None,
        })
        .collect();
    let ruled_out: Vec<Entry<'_>> = r
        .ruled_out
        .iter()
        .map(|(b, why)| Entry {
            index: b.index,
            branch: b.branch.formula.to_string(),
            exact: b.branch.exact,
            score: &b.score,
            reason: Some(why),
        })
        .collect();
    let mut st = s.serialize_struct("Ranking", 2)?;
    st.serialize_field("order", &order)?;
    st.serialize_field("ruled_out", &ruled_out)?;
    st.end()
}
