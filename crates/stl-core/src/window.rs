//! Sliding-window extrema and the linear-time bounded until.
//!
//! `F[a,b]` and `G[a,b]` are a sliding max / min over a window of `b - a + 1` samples, computed
//! with a monotone deque (Lemire's algorithm): each sample enters and leaves the deque once, so
//! the cost is linear in the signal and independent of the window.
//!
//! Bounded until uses the lattice identity (for any horizon `K >= w`)
//!
//! ```text
//! max_{k<=w} min(r2[s+k], min_{j<=k} r1[s+j])  =  min( U_K(s), max_{k<=w} r2[s+k] )
//! ```
//!
//! where `U_K` is the until unbounded up to the end of the signal, itself a one-pass backward
//! recursion. Proof sketch: `<=` is immediate; for `>=`, if the unbounded optimum `k*` is within
//! `w` it is a candidate of the left side, and otherwise the running min of `r1` at `k* > w`
//! bounds it at every `k <= w`, in particular at the argmax of `r2` over the window. This gives
//! `O(n)` until and release, without the `O(n w^2)` nested loops.

use std::collections::VecDeque;

/// `out[t] = max(r[t+a ..= t+b])` for every `t` with `t + b < r.len()`.
pub fn sliding_max(r: &[f64], a: usize, b: usize) -> Vec<f64> {
    sliding(r, a, b, |new, old| new >= old)
}

/// `out[t] = min(r[t+a ..= t+b])` for every `t` with `t + b < r.len()`.
pub fn sliding_min(r: &[f64], a: usize, b: usize) -> Vec<f64> {
    sliding(r, a, b, |new, old| new <= old)
}

/// `dominates(new, old)`: `old` can never again be the window's extremum once `new` is in.
fn sliding(r: &[f64], a: usize, b: usize, dominates: impl Fn(f64, f64) -> bool) -> Vec<f64> {
    if r.len() <= b {
        return Vec::new();
    }
    let out_len = r.len() - b;
    let width = b - a + 1;
    let mut out = Vec::with_capacity(out_len);
    let mut deque: VecDeque<usize> = VecDeque::with_capacity(width.min(r.len()) + 1);
    // The window for output t covers r[t+a ..= t+b]; push samples in order of index.
    for (i, &v) in r.iter().enumerate().skip(a).take(out_len + width - 1) {
        while let Some(&back) = deque.back() {
            if dominates(v, r[back]) {
                deque.pop_back();
            } else {
                break;
            }
        }
        deque.push_back(i);
        if i + 1 >= a + width {
            let t = i + 1 - a - width;
            while let Some(&front) = deque.front() {
                if front < t + a {
                    deque.pop_front();
                } else {
                    break;
                }
            }
            out.push(r[deque[0]]);
        }
    }
    out
}

/// Which samples of the left operand an until constrains.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UntilSemantics {
    /// The paper's (Sec. III-A): `exists t' in [t+a, t+b]` with `rhs` at `t'` and `lhs` on
    /// every step of `[t+a, t']`.
    #[default]
    Paper,
    /// rtamt's discrete-time until: `lhs` on every step of `[t, t')` instead.
    Rtamt,
}

/// Robustness trace of `lhs U[a,b] rhs` from the traces `r1` (lhs) and `r2` (rhs).
///
/// The output has one value per `t` with `t + b` inside both traces.
pub fn until(r1: &[f64], r2: &[f64], a: usize, b: usize, semantics: UntilSemantics) -> Vec<f64> {
    let m = r1.len().min(r2.len());
    if m <= b {
        return Vec::new();
    }
    let (r1, r2) = (&r1[..m], &r2[..m]);
    let w = b - a;
    let window_rhs = sliding_max(&r2[a..], 0, w);
    let mut unbounded = vec![0.0; m];
    match semantics {
        UntilSemantics::Paper => {
            // U(s) = min(r1[s], max(r2[s], U(s+1))).
            unbounded[m - 1] = r1[m - 1].min(r2[m - 1]);
            for s in (0..m - 1).rev() {
                unbounded[s] = r1[s].min(r2[s].max(unbounded[s + 1]));
            }
        }
        UntilSemantics::Rtamt => {
            // U(s) = max(r2[s], min(r1[s], U(s+1))).
            unbounded[m - 1] = r2[m - 1];
            for s in (0..m - 1).rev() {
                unbounded[s] = r2[s].max(r1[s].min(unbounded[s + 1]));
            }
        }
    }
    let out_len = m - b;
    let mut out: Vec<f64> = (0..out_len)
        .map(|t| unbounded[t + a].min(window_rhs[t]))
        .collect();
    if semantics == UntilSemantics::Rtamt && a > 0 {
        // lhs must also hold on [t, t+a).
        let before = sliding_min(r1, 0, a - 1);
        for (o, g) in out.iter_mut().zip(before) {
            *o = o.min(g);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_max_by_hand() {
        let r = [1.0, 3.0, 2.0, 5.0, 4.0, 0.0];
        assert_eq!(sliding_max(&r, 0, 1), vec![3.0, 3.0, 5.0, 5.0, 4.0]);
        assert_eq!(sliding_max(&r, 1, 2), vec![3.0, 5.0, 5.0, 4.0]);
        assert_eq!(sliding_min(&r, 2, 4), vec![2.0, 0.0]);
        assert_eq!(sliding_max(&r, 0, 6), Vec::<f64>::new());
    }
}
