//! Decomposition of a disjunction-free branch into timed sub-tasks.
//!
//! Understood shapes (intervals in steps; `in`/`out` are region atoms):
//!
//! | shape | sub-task |
//! |---|---|
//! | `F[a,b] in(R)` | reach `R` at some `t` in `[a,b]` |
//! | `G[a,b] in(R)` | stay in `R` during `[a,b]` |
//! | `F[a,b] G[c,d] in(R)` | reach `R` at `t` in `[a,b]`, then stay during `[t+c, t+d]` |
//! | `G[a,b] out(R)` | avoid `R` during `[a,b]` |
//! | `out(R) U[a,b] in(S)`, `in(R) U[a,b] in(S)` | keep out of (inside) `R` until reaching `S` in `[a,b]` |
//! | `F[a,b] (in(A) & T1 & T2 ...)` | reach `A` at `t`, then the sub-tasks `Ti` relative to `t` (sequences; a further `in(B)` is a stay at `t`) |
//! | `G[a,b] F[c,d] in(R)` | recurrence: reach `R` again and again, no more than `d - c + 1` steps apart ([`Pattern`]) |
//! | `G[a,b] (in(A) -> F[c,d] in(B))` | response: after each visit of `A` that may fall in `[a,b]`, reach `B` in `[c,d]` of it; with no visit of `A`, avoid `A` during `[a,b]` ([`Pattern`]) |
//!
//! A recurrence `G[a,b] F[c,d] in(R)` asks, for every `t'` in `[a+c, b+c]`, a visit of `R` in
//! `[t', t'+k]` with `k = d - c`. It becomes visits `tau_1 <= ... <= tau_m` with `tau_1 <= a+c+k`,
//! `tau_m >= b+c` and consecutive visits at most `k + 1` apart, which is exactly sufficient; `m`
//! is one more than the fewest that can cover the window, so that visits have slack (two of
//! them may share a step). Recurrences and responses stand at the top level of a branch (DNF
//! and the branch heuristic see them as written: one `G` and one `F` each).
//!
//! Exact rewrites widen the set: a reach `F[a,b] in(R)` implied by a reach of `R` in a
//! narrower window is dropped, `G[a,b] (p & q)` splits into `G[a,b] p & G[a,b] q`,
//! `F[a,b] F[c,d] p` is `F[a+c,b+d] p`, `G[a,b] G[c,d] p` is `G[a+c,b+d] p`, a bare `in(R)` is
//! `G[0,0] in(R)`, and `true` adds nothing. Conjuncts over linear predicates only (no regions)
//! are kept as constraints for the final robustness check. Anything else is an
//! [`BranchError::UnsupportedShape`] naming the sub-formula.

use serde::{Deserialize, Serialize};
use stl_core::{Atom, Formula, Interval, RegionPredicate};

use crate::dnf::{conjuncts, flatten, response};
use crate::error::BranchError;

/// What a sub-task asks of its region.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SubTaskKind {
    /// Be in the region at some step of the window.
    Reach,
    /// Be in the region at every step of the window.
    Stay,
    /// Reach at `t` in the window, then stay during `[t + stay.a, t + stay.b]`.
    ReachStay {
        /// Stay interval, relative to the reach time.
        stay: Interval,
    },
    /// Be outside the region at every step of the window.
    Avoid,
    /// Keep inside (`inside`) or outside the `hold` region until the target is reached in the
    /// window.
    Until {
        /// The region of the left operand.
        hold: String,
        /// `true` for `in(hold) U ...`, `false` for `out(hold) U ...`.
        inside: bool,
    },
}

/// The dependency of a sub-task on an earlier reach (sequences).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct After {
    /// Id of the reach sub-task whose time `t` this one is relative to.
    pub parent: usize,
    /// The interval relative to `t`.
    pub offset: Interval,
}

/// One timed sub-task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubTask {
    /// Position in [`Decomposition::tasks`].
    pub id: usize,
    /// What to do.
    pub kind: SubTaskKind,
    /// The target region.
    pub region: String,
    /// Absolute time window (for a sequence step: every time it can take).
    pub window: Interval,
    /// Set for a step of a sequence.
    pub after: Option<After>,
}

impl SubTask {
    /// The regions this sub-task names: its target and, for until, the hold region.
    pub fn regions(&self) -> Vec<&str> {
        match &self.kind {
            SubTaskKind::Until { hold, .. } => vec![self.region.as_str(), hold.as_str()],
            _ => vec![self.region.as_str()],
        }
    }

    /// The interval as written: relative to the parent for a sequence step, else absolute.
    pub fn local_interval(&self) -> Interval {
        self.after.map_or(self.window, |a| a.offset)
    }
}

/// A conjunct of the branch that became several sub-tasks: a recurrence or a response.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pattern {
    /// The conjunct as written.
    pub formula: Formula,
    /// Which pattern it is.
    pub kind: PatternKind,
    /// Ids of the sub-tasks it became, in order.
    pub tasks: Vec<usize>,
}

/// The kinds of [`Pattern`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PatternKind {
    /// Reaches of one region whose consecutive times are at most `max_gap` steps apart.
    Recurrence {
        /// Most steps between consecutive visits.
        max_gap: usize,
    },
    /// Reaches of the response region after each reach of the trigger (or an avoid of the
    /// trigger when nothing visits it).
    Response,
}

/// A branch as sub-tasks plus the constraints that the final check evaluates.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Decomposition {
    /// The sub-tasks; a sequence step comes after its parent.
    pub tasks: Vec<SubTask>,
    /// Conjuncts over linear predicates only.
    pub constraints: Vec<Formula>,
    /// Recurrences and responses, with the sub-tasks each became.
    #[serde(default)]
    pub patterns: Vec<Pattern>,
}

impl Decomposition {
    /// The sub-tasks whose parent is `id`.
    pub fn children(&self, id: usize) -> impl Iterator<Item = &SubTask> {
        self.tasks
            .iter()
            .filter(move |t| t.after.is_some_and(|a| a.parent == id))
    }

    /// Whether sub-task `id` came from a recurrence or a response.
    pub fn in_pattern(&self, id: usize) -> bool {
        self.patterns.iter().any(|p| p.tasks.contains(&id))
    }

    /// The most steps between consecutive visits of recurring sub-task `id` and the one
    /// before it: `(previous id, max gap)`.
    pub fn recurs_after(&self, id: usize) -> Option<(usize, usize)> {
        self.patterns.iter().find_map(|p| match p.kind {
            PatternKind::Recurrence { max_gap } => {
                let k = p.tasks.iter().position(|&t| t == id)?;
                (k > 0).then(|| (p.tasks[k - 1], max_gap))
            }
            PatternKind::Response => None,
        })
    }

    /// The branch rebuilt from the sub-tasks: the conjunction of each top-level sub-task's
    /// formula (sequences nested as written) and the constraints. It has the same robustness as
    /// the decomposed branch on every signal.
    pub fn to_formula(&self) -> Formula {
        let mut parts: Vec<Formula> = self
            .tasks
            .iter()
            .filter(|t| t.after.is_none() && !self.in_pattern(t.id))
            .map(|t| self.task_formula(t))
            .collect();
        parts.extend(self.patterns.iter().map(|p| p.formula.clone()));
        parts.extend(self.constraints.iter().cloned());
        Formula::conjunction(parts)
    }

    fn task_formula(&self, t: &SubTask) -> Formula {
        let i = t.local_interval();
        let target = Formula::inside(t.region.clone());
        match &t.kind {
            SubTaskKind::Reach => {
                let body = Formula::conjunction(
                    std::iter::once(target).chain(
                        self.children(t.id)
                            .filter(|c| !self.in_pattern(c.id))
                            .map(|c| self.task_formula(c)),
                    ),
                );
                Formula::eventually(i, body)
            }
            SubTaskKind::Stay => Formula::always(i, target),
            SubTaskKind::ReachStay { stay } => {
                Formula::eventually(i, Formula::always(*stay, target))
            }
            SubTaskKind::Avoid => Formula::always(i, Formula::outside(t.region.clone())),
            SubTaskKind::Until { hold, inside } => {
                let lhs = if *inside {
                    Formula::inside(hold.clone())
                } else {
                    Formula::outside(hold.clone())
                };
                Formula::until(i, lhs, target)
            }
        }
    }

    /// The latest step any sub-task's window reaches (stays and until included).
    pub fn horizon(&self) -> usize {
        self.tasks
            .iter()
            .map(|t| match &t.kind {
                SubTaskKind::ReachStay { stay } => t.window.end() + stay.end(),
                _ => t.window.end(),
            })
            .max()
            .unwrap_or(0)
    }
}

/// Decomposes a disjunction-free branch (PNF) into sub-tasks.
///
/// ```
/// use stl_branch::{SubTaskKind, decompose};
/// use stl_core::parse;
/// let d = decompose(&parse("F[0,10] (in(A) & F[5,8] in(B)) & G[0,30] out(C)").unwrap()).unwrap();
/// assert_eq!(d.tasks.len(), 3);
/// assert_eq!(d.tasks[1].region, "B");
/// assert_eq!((d.tasks[1].window.start(), d.tasks[1].window.end()), (5, 18));
/// assert_eq!(d.tasks[2].kind, SubTaskKind::Avoid);
/// ```
pub fn decompose(branch: &Formula) -> Result<Decomposition, BranchError> {
    let mut d = Decomposition::default();
    let f = flatten(branch);
    plannable(&f)?;
    let parts = conjuncts(&f);
    for (k, c) in parts.iter().enumerate() {
        if implied_reach(&parts, k) {
            continue;
        }
        task(c, None, &mut d)?;
    }
    let responses: Vec<usize> = (0..d.patterns.len())
        .filter(|&k| d.patterns[k].kind == PatternKind::Response)
        .collect();
    for k in responses {
        respond(k, &mut d)?;
    }
    Ok(d)
}

/// `F[a,b] in(R)`'s window and region.
fn plain_reach(f: &Formula) -> Option<(Interval, &str)> {
    match f {
        Formula::Eventually(i, g) => region_atom(g)
            .filter(|r| r.inside)
            .map(|r| (*i, r.region.as_str())),
        _ => None,
    }
}

/// Whether conjunct `k` is a reach `F[a,b] in(R)` that another conjunct's reach of `R` within a
/// narrower window implies: dropping it keeps the branch's robustness (the narrower window's
/// maximum is the smaller, so the minimum over both is the narrower one's). Progressing a
/// recurrence leaves many such reaches behind.
fn implied_reach(parts: &[&Formula], k: usize) -> bool {
    let Some((w, region)) = plain_reach(parts[k]) else {
        return false;
    };
    parts.iter().enumerate().any(|(j, other)| {
        j != k
            && plain_reach(other).is_some_and(|(v, r)| {
                r == region && v != w && w.start() <= v.start() && v.end() <= w.end()
            })
    })
}

/// Refuses what only a monitor can evaluate: past operators and operators without a bound
/// ([`Formula::monitor_only`]), naming the sub-formula.
///
/// ```
/// let f = stl_core::parse("F[0,9] in(A) & historically[0,3] out(B)").unwrap();
/// let e = stl_branch::plannable(&f).unwrap_err();
/// assert!(e.to_string().contains("historically[0,3] out(B)"), "{e}");
/// ```
pub fn plannable(f: &Formula) -> Result<(), BranchError> {
    let Some(g) = f.monitor_only() else {
        return Ok(());
    };
    let reason = if matches!(
        g,
        Formula::AlwaysUnbounded(_) | Formula::EventuallyUnbounded(_)
    ) {
        "an unbounded operator has no horizon to plan to: give it a bound"
    } else {
        "a past operator constrains steps before the plan starts: only a monitor evaluates it"
    };
    Err(unsupported(g, reason))
}

/// The sub-tasks of recurrence `f` = `G[i] F[j] in(region)`: see the module's rustdoc.
fn recur(f: &Formula, i: Interval, j: Interval, region: &str, d: &mut Decomposition) {
    let (first, last, k) = (i.start() + j.start(), i.end() + j.start(), j.width());
    if k == 0 {
        push(
            d,
            SubTaskKind::Stay,
            region,
            Interval::new(first, last).expect("a <= b"),
            None,
        );
        return;
    }
    let span = last - first;
    let fewest = if span <= k {
        1
    } else {
        (span - k).div_ceil(k + 1) + 1
    };
    let m = fewest + 1;
    let mut tasks = Vec::with_capacity(m);
    for v in 0..m {
        let lo = first.max(last.saturating_sub((m - 1 - v) * (k + 1)));
        let hi = (first + k + v * (k + 1)).min(last + k);
        let window = Interval::new(lo, hi.max(lo)).expect("lo <= max(lo, hi)");
        tasks.push(push(d, SubTaskKind::Reach, region, window, None));
    }
    d.patterns.push(Pattern {
        formula: f.clone(),
        kind: PatternKind::Recurrence { max_gap: k + 1 },
        tasks,
    });
}

/// Fills in response pattern `k`: a reach of the response region after each reach of the
/// trigger whose window meets the response's, or an avoid of the trigger when there is none.
fn respond(k: usize, d: &mut Decomposition) -> Result<(), BranchError> {
    let f = d.patterns[k].formula.clone();
    let bad = |reason: &str| unsupported(&f, reason);
    let Formula::Always(i, body) = &f else {
        return Err(bad("a response is G[a,b] (in(A) -> F[c,d] in(B))"));
    };
    let (trigger, then) =
        response(body).ok_or_else(|| bad("a response is G[a,b] (in(A) -> F[c,d] in(B))"))?;
    let trigger = trigger.to_string();
    let Formula::Eventually(within, target) = &**then else {
        return Err(bad("the response must be F[c,d] in(B)"));
    };
    let target = region_atom(target)
        .filter(|r| r.inside)
        .ok_or_else(|| bad("the response must be F[c,d] in(B)"))?
        .region
        .clone();
    let meets = |w: Interval| w.start() <= i.end() && i.start() <= w.end();
    let mut visits = Vec::new();
    for t in &d.tasks {
        if t.region != trigger || !meets(t.window) {
            continue;
        }
        match t.kind {
            SubTaskKind::Reach | SubTaskKind::Until { .. } => visits.push((t.id, t.window)),
            SubTaskKind::Avoid => {}
            SubTaskKind::Stay | SubTaskKind::ReachStay { .. } => {
                return Err(bad(
                    "the trigger region is also a stay in the response's window",
                ));
            }
        }
    }
    let mut tasks = Vec::new();
    if visits.is_empty() {
        tasks.push(push(d, SubTaskKind::Avoid, &trigger, *i, None));
    }
    for (id, window) in visits {
        tasks.push(push(
            d,
            SubTaskKind::Reach,
            &target,
            *within,
            Some((id, window)),
        ));
    }
    d.patterns[k].tasks = tasks;
    Ok(())
}

fn unsupported(f: &Formula, reason: &str) -> BranchError {
    BranchError::UnsupportedShape {
        formula: f.to_string(),
        reason: reason.to_string(),
    }
}

fn region_atom(f: &Formula) -> Option<&RegionPredicate> {
    match f {
        Formula::Atom(Atom::Region(r)) => Some(r),
        _ => None,
    }
}

fn has_region(f: &Formula) -> bool {
    let mut found = false;
    f.visit(&mut |g| found |= region_atom(g).is_some());
    found
}

/// Parent: its id and absolute window.
type Parent = Option<(usize, Interval)>;

fn absolute(i: Interval, parent: Parent) -> (Interval, Option<After>) {
    match parent {
        None => (i, None),
        Some((id, w)) => (
            Interval::new(w.start() + i.start(), w.end() + i.end()).expect("a <= b"),
            Some(After {
                parent: id,
                offset: i,
            }),
        ),
    }
}

fn push(
    d: &mut Decomposition,
    kind: SubTaskKind,
    region: &str,
    i: Interval,
    parent: Parent,
) -> usize {
    let (window, after) = absolute(i, parent);
    let id = d.tasks.len();
    d.tasks.push(SubTask {
        id,
        kind,
        region: region.to_string(),
        window,
        after,
    });
    id
}

fn merged(a: Interval, b: Interval) -> Interval {
    Interval::new(a.start() + b.start(), a.end() + b.end()).expect("a <= b")
}

fn task(f: &Formula, parent: Parent, d: &mut Decomposition) -> Result<(), BranchError> {
    if !has_region(f) && !matches!(f, Formula::True) {
        if parent.is_some() {
            return Err(unsupported(
                f,
                "a constraint without regions inside a sequence step",
            ));
        }
        if *f == Formula::False {
            return Err(unsupported(f, "`false` cannot be satisfied"));
        }
        d.constraints.push(f.clone());
        return Ok(());
    }
    match f {
        Formula::True => Ok(()),
        Formula::And(..) => {
            for c in conjuncts(f) {
                task(c, parent, d)?;
            }
            Ok(())
        }
        Formula::Atom(Atom::Region(r)) => {
            let kind = if r.inside {
                SubTaskKind::Stay
            } else {
                SubTaskKind::Avoid
            };
            push(d, kind, &r.region, Interval::point(0), parent);
            Ok(())
        }
        Formula::Eventually(i, body) => eventually(f, *i, body, parent, d),
        Formula::Always(_, body) if response(body).is_some() => {
            if parent.is_some() {
                return Err(unsupported(f, "a response inside a sequence step"));
            }
            d.patterns.push(Pattern {
                formula: f.clone(),
                kind: PatternKind::Response,
                tasks: Vec::new(),
            });
            Ok(())
        }
        Formula::Always(i, body) => always(f, *i, body, parent, d),
        Formula::Until(i, l, r) => {
            let target = region_atom(r)
                .filter(|t| t.inside)
                .ok_or_else(|| unsupported(f, "the right side of an until must be in(R)"))?;
            match &**l {
                Formula::True => {
                    push(d, SubTaskKind::Reach, &target.region, *i, parent);
                    Ok(())
                }
                Formula::Atom(Atom::Region(h)) => {
                    let kind = SubTaskKind::Until {
                        hold: h.region.clone(),
                        inside: h.inside,
                    };
                    push(d, kind, &target.region, *i, parent);
                    Ok(())
                }
                _ => Err(unsupported(
                    f,
                    "the left side of an until must be in(R), out(R) or true",
                )),
            }
        }
        _ => Err(unsupported(
            f,
            "expected F[a,b] in(R), G[a,b] in(R)/out(R), F[a,b] G[c,d] in(R), \
             in(R)/out(R) U[a,b] in(S), or a sequence F[a,b] (in(A) & ...)",
        )),
    }
}

/// `f` = `G[i] body`: a stay or an avoid, a conjunction split, nested `G`s merged, or a
/// recurrence.
fn always(
    f: &Formula,
    i: Interval,
    body: &Formula,
    parent: Parent,
    d: &mut Decomposition,
) -> Result<(), BranchError> {
    let parts = conjuncts(body);
    if parts.len() > 1 {
        for p in parts {
            task(&Formula::always(i, p.clone()), parent, d)?;
        }
        return Ok(());
    }
    match body {
        Formula::Atom(Atom::Region(r)) => {
            let kind = if r.inside {
                SubTaskKind::Stay
            } else {
                SubTaskKind::Avoid
            };
            push(d, kind, &r.region, i, parent);
            Ok(())
        }
        Formula::Always(j, inner) => task(
            &Formula::always(merged(i, *j), (**inner).clone()),
            parent,
            d,
        ),
        Formula::Eventually(j, inner) => {
            let Some(r) = region_atom(inner).filter(|r| r.inside) else {
                return Err(unsupported(
                    f,
                    "a recurrence G[a,b] F[c,d] takes in(R) (or a disjunction of those)",
                ));
            };
            if parent.is_some() {
                return Err(unsupported(f, "a recurrence inside a sequence step"));
            }
            recur(f, i, *j, &r.region, d);
            Ok(())
        }
        _ => Err(unsupported(
            f,
            "G[a,b] takes in(R), out(R), a conjunction of those, another G, \
             F[c,d] in(R) (a recurrence) or in(A) -> F[c,d] in(B) (a response)",
        )),
    }
}

fn eventually(
    f: &Formula,
    i: Interval,
    body: &Formula,
    parent: Parent,
    d: &mut Decomposition,
) -> Result<(), BranchError> {
    let parts = conjuncts(body);
    if let [only] = parts.as_slice() {
        match only {
            Formula::Atom(Atom::Region(r)) if r.inside => {
                push(d, SubTaskKind::Reach, &r.region, i, parent);
                return Ok(());
            }
            Formula::Always(j, inner) => {
                if let Some(r) = region_atom(inner).filter(|r| r.inside) {
                    push(d, SubTaskKind::ReachStay { stay: *j }, &r.region, i, parent);
                    return Ok(());
                }
            }
            Formula::Eventually(j, inner) => {
                return task(
                    &Formula::eventually(merged(i, *j), (**inner).clone()),
                    parent,
                    d,
                );
            }
            _ => {}
        }
    }
    // A sequence: the first in(A) is the anchor reached at `t`; everything else, further
    // in(B) atoms included (a stay at `t`), is a sub-task relative to `t`.
    let Some(anchor) = parts
        .iter()
        .position(|p| region_atom(p).is_some_and(|r| r.inside))
    else {
        return Err(unsupported(
            f,
            "F[a,b] takes in(R), G[c,d] in(R), another F, or a conjunction with an in(R) anchor",
        ));
    };
    let region = region_atom(parts[anchor])
        .map(|r| r.region.clone())
        .unwrap_or_default();
    let id = push(d, SubTaskKind::Reach, &region, i, parent);
    let window = d.tasks[id].window;
    for (k, p) in parts.iter().enumerate() {
        if k != anchor {
            task(p, Some((id, window)), d)?;
        }
    }
    Ok(())
}
