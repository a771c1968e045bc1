//! Sliding-window extrema and the linear-time bounded until.
//!
//! `F[a,b]` and `G[a,b]` are a sliding max / min over a window of `b - a + 1` samples, computed
//! by van Herk / Gil-Werman in blocks of the window's width: two branch-free passes per block
//! while it is in cache, so the cost is linear in the signal and independent of the window. The
//! `_into` forms write into a caller's buffer, for evaluations that reuse their memory.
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

/// `out[t] = max(r[t+a ..= t+b])` for every `t` with `t + b < r.len()`.
pub fn sliding_max(r: &[f64], a: usize, b: usize) -> Vec<f64> {
    let mut out = Vec::new();
    sliding_max_into(r, a, b, &mut out);
    out
}

/// `out[t] = min(r[t+a ..= t+b])` for every `t` with `t + b < r.len()`.
pub fn sliding_min(r: &[f64], a: usize, b: usize) -> Vec<f64> {
    let mut out = Vec::new();
    sliding_min_into(r, a, b, &mut out);
    out
}

/// [`sliding_max`] into `out` (overwritten; its memory is reused).
pub fn sliding_max_into(r: &[f64], a: usize, b: usize, out: &mut Vec<f64>) {
    van_herk(r, a, b, out, |x, y| if x >= y { x } else { y });
}

/// [`sliding_min`] into `out` (overwritten; its memory is reused).
pub fn sliding_min_into(r: &[f64], a: usize, b: usize, out: &mut Vec<f64>) {
    van_herk(r, a, b, out, |x, y| if x <= y { x } else { y });
}

/// The sliding extremum under `pick` by van Herk / Gil-Werman, block by block: cut the shifted
/// signal `u = r[a..]` into blocks of the window's width `w`; the window starting at `t = k w + i`
/// is the rest of block `k` from `i` (a backward running extremum, written into `out`) and the
/// first `i` samples of block `k + 1` (a forward running extremum in a register). Two passes over
/// each block while it is in cache, no branch on the data and no division in the loops: about
/// two comparisons per sample whatever the window.
fn van_herk(r: &[f64], a: usize, b: usize, out: &mut Vec<f64>, pick: impl Fn(f64, f64) -> f64) {
    if r.len() <= b {
        out.clear();
        return;
    }
    let u = &r[a..];
    let w = b - a + 1;
    let out_len = r.len() - b;
    // Every entry is written below: a reused buffer of the right length is not touched twice.
    out.resize(out_len, 0.0);
    if w == 1 {
        out.copy_from_slice(&u[..out_len]);
        return;
    }
    let mut k0 = 0;
    while k0 < out_len {
        let end = (k0 + w).min(out_len);
        // Backward over block k: the samples past `out_len` (the last block's tail, inside
        // the signal) only feed the running extremum.
        let mut run = u[k0 + w - 1];
        for &v in u[end.min(k0 + w - 1)..k0 + w - 1].iter().rev() {
            run = pick(run, v);
        }
        for (o, &v) in out[k0..end].iter_mut().zip(&u[k0..end]).rev() {
            run = pick(run, v);
            *o = run;
        }
        // Forward over block k + 1: window t = k0 + 1 + i also covers u[k0 + w ..= k0 + w + i].
        if end > k0 + 1 {
            let next = &u[k0 + w..];
            let mut fwd = next[0];
            for (o, &v) in out[k0 + 1..end].iter_mut().zip(next) {
                fwd = pick(fwd, v);
                *o = pick(*o, fwd);
            }
        }
        k0 += w;
    }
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
    let (mut out, mut scratch) = (Vec::new(), Vec::new());
    until_into(r1, r2, a, b, semantics, &mut out, &mut scratch);
    out
}

/// [`until`] into `out`, with `scratch` for rtamt's extra window (both overwritten; their
/// memory is reused). The unbounded until runs backward in a register and is folded into the
/// window of the right side as it goes: two passes over memory.
pub fn until_into(
    r1: &[f64],
    r2: &[f64],
    a: usize,
    b: usize,
    semantics: UntilSemantics,
    out: &mut Vec<f64>,
    scratch: &mut Vec<f64>,
) {
    let m = r1.len().min(r2.len());
    if m <= b {
        out.clear();
        return;
    }
    let (r1, r2) = (&r1[..m], &r2[..m]);
    sliding_max_into(r2, a, b, out);
    let out_len = m - b;
    // U(s) for s from m - 1 down to a; out[t] takes U(t + a).
    let step: fn(f64, f64, f64) -> f64 = match semantics {
        // U(s) = min(r1[s], max(r2[s], U(s+1))).
        UntilSemantics::Paper => |l, r, next| l.min(r.max(next)),
        // U(s) = max(r2[s], min(r1[s], U(s+1))).
        UntilSemantics::Rtamt => |l, r, next| r.max(l.min(next)),
    };
    let mut run = match semantics {
        UntilSemantics::Paper => r1[m - 1].min(r2[m - 1]),
        UntilSemantics::Rtamt => r2[m - 1],
    };
    let first_out = out_len - 1 + a; // the largest s whose U is an output
    for s in (first_out + 1..m - 1).rev() {
        run = step(r1[s], r2[s], run);
    }
    if first_out < m - 1 {
        run = step(r1[first_out], r2[first_out], run);
    }
    out[out_len - 1] = out[out_len - 1].min(run);
    for ((o, &l), &r) in out[..out_len - 1]
        .iter_mut()
        .zip(&r1[a..first_out])
        .zip(&r2[a..first_out])
        .rev()
    {
        run = step(l, r, run);
        *o = o.min(run);
    }
    if semantics == UntilSemantics::Rtamt && a > 0 {
        // lhs must also hold on [t, t+a).
        sliding_min_into(r1, 0, a - 1, scratch);
        for (o, g) in out.iter_mut().zip(scratch.iter()) {
            *o = o.min(*g);
        }
    }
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
