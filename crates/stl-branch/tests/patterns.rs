//! Recurrences and responses: the sub-tasks they become, and that a recurrence's visits are
//! exactly what `G F` asks when they keep their gap.

use proptest::prelude::*;
use stl_branch::{PatternKind, SubTaskKind, decompose, dnf};
use stl_core::{Interval, parse};

#[test]
fn a_recurrence_becomes_visits_with_windows_that_chain() {
    // For every t' in [144, 279] a visit in [t', t' + 45]: visits at most 46 apart, the first
    // by 189, the last from 279 on. Three cover it; one more gives slack. Visit v (from 0) of
    // four: no earlier than 279 - (3 - v) 46, no later than 189 + 46 v.
    let d = decompose(&parse("G[144,279] F[0,45] in(A)").unwrap()).unwrap();
    let windows: Vec<(usize, usize)> = d
        .tasks
        .iter()
        .map(|t| (t.window.start(), t.window.end()))
        .collect();
    assert_eq!(windows, [(144, 189), (187, 235), (233, 281), (279, 324)]);
    assert!(d.tasks.iter().all(|t| t.kind == SubTaskKind::Reach));
    assert_eq!(d.patterns[0].kind, PatternKind::Recurrence { max_gap: 46 });
    assert_eq!(d.recurs_after(2), Some((1, 46)));
    assert_eq!(d.recurs_after(0), None);
    // The decomposition rebuilds the formula as written.
    assert_eq!(d.to_formula(), parse("G[144,279] F[0,45] in(A)").unwrap());
}

#[test]
fn a_recurrence_with_a_window_of_one_step_is_a_stay() {
    let d = decompose(&parse("G[3,9] F[2,2] in(A)").unwrap()).unwrap();
    assert_eq!(d.tasks.len(), 1);
    assert_eq!(d.tasks[0].kind, SubTaskKind::Stay);
    assert_eq!(d.tasks[0].window, Interval::new(5, 11).unwrap());
}

#[test]
fn a_response_follows_each_visit_of_its_trigger() {
    let f = parse("F[0,20] in(A) & F[30,60] in(A) & G[0,100] (in(A) -> F[0,15] in(B))").unwrap();
    let branches = dnf(&f, 16).unwrap();
    // The response stays whole: one exact branch.
    assert_eq!(branches.len(), 1);
    assert!(branches.is_exact());
    let d = decompose(&branches.branches[0].formula).unwrap();
    let follow: Vec<(usize, usize, usize)> = d
        .tasks
        .iter()
        .filter_map(|t| {
            t.after
                .map(|a| (a.parent, t.window.start(), t.window.end()))
        })
        .collect();
    assert_eq!(follow, [(0, 0, 35), (1, 30, 75)]);
    assert!(d.tasks[2..].iter().all(|t| t.region == "B"));
    assert_eq!(d.to_formula(), stl_core::pnf(&f));
}

#[test]
fn a_response_without_a_visit_of_its_trigger_avoids_it() {
    let d = decompose(&parse("F[0,20] in(B) & G[0,50] (in(A) -> F[0,5] in(B))").unwrap()).unwrap();
    assert_eq!(d.tasks[1].kind, SubTaskKind::Avoid);
    assert_eq!(d.tasks[1].region, "A");
    assert_eq!(d.tasks[1].window, Interval::new(0, 50).unwrap());
}

#[test]
fn a_response_to_a_choice_gives_a_branch_per_choice() {
    let f = parse("G[0,40] (in(A) -> F[0,9] (in(B) | in(C)))").unwrap();
    let branches = dnf(&f, 16).unwrap();
    let texts: Vec<String> = branches
        .branches
        .iter()
        .map(|b| b.formula.to_string())
        .collect();
    assert_eq!(
        texts,
        [
            "G[0,40] (out(A) | F[0,9] in(B))",
            "G[0,40] (out(A) | F[0,9] in(C))"
        ]
    );
    assert!(!branches.is_exact());
}

proptest! {
    /// Visits at the windows' times that keep the gap meet `G[a,b] F[c,d]`, read literally:
    /// every `t` in `[a,b]` sees a visit in `[t+c, t+d]`.
    #[test]
    fn visits_that_keep_the_gap_meet_the_recurrence(
        a in 0usize..30, len in 0usize..120, c in 0usize..5, k in 1usize..30,
        picks in proptest::collection::vec(0.0f64..1.0, 64),
    ) {
        let text = format!("G[{a},{}] F[{c},{}] in(A)", a + len, c + k);
        let d = decompose(&parse(&text).unwrap()).unwrap();
        let PatternKind::Recurrence { max_gap } = d.patterns[0].kind else { panic!() };
        // Greedy times: each visit as late as its window and the gap after the previous allow,
        // pulled earlier by a random share of its slack.
        let mut times: Vec<usize> = Vec::new();
        for (v, t) in d.tasks.iter().enumerate() {
            let lo = t.window.start().max(times.last().copied().unwrap_or(0));
            let hi = times.last().map_or(t.window.end(), |p| (p + max_gap).min(t.window.end()));
            prop_assert!(lo <= hi, "{}: visit {} has no time", text, v);
            // The last visit must reach the window's end: keep it late.
            let pick = if v + 1 == d.tasks.len() { hi } else {
                hi - ((hi - lo) as f64 * picks[v] * 0.5) as usize
            };
            times.push(pick);
        }
        for t in a..=a + len {
            prop_assert!(
                times.iter().any(|&v| t + c <= v && v <= t + c + k),
                "{}: t = {} has no visit among {:?}", text, t, times
            );
        }
    }
}

#[test]
fn a_reach_implied_by_a_narrower_one_is_dropped() {
    // What progressing a recurrence leaves: F[0,64] in(B) implies the others.
    let d =
        decompose(&parse("F[0,66] in(B) & F[0,64] in(B) & F[2,70] in(B) & F[0,9] in(A)").unwrap())
            .unwrap();
    let windows: Vec<(String, usize, usize)> = d
        .tasks
        .iter()
        .map(|t| (t.region.clone(), t.window.start(), t.window.end()))
        .collect();
    assert_eq!(
        windows,
        [("B".into(), 0, 64), ("B".into(), 2, 70), ("A".into(), 0, 9)]
    );
}
