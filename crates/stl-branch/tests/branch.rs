use proptest::prelude::*;
use stl_branch::{
    BranchError, BranchSelector, HeuristicSelector, HeuristicWeights, RandomSelector,
    SelectionContext, SubTaskKind, branch_count, decompose, dnf, flatten, score_branch, time_gaps,
};
use stl_core::strategies::{
    CheckConfig, FormulaConfig, Operators, check_equivalent, default_regions, formula,
    formula_and_signal,
};
use stl_core::{Formula, Interval, Monitor, MonitorOptions, Signal, parse, pnf};
use stl_maze::{Cell, Maze};

fn rho(f: &Formula, s: &Signal) -> f64 {
    Monitor::new(f, &default_regions(), MonitorOptions::default())
        .unwrap()
        .robustness(s)
        .unwrap()
}

/// Whether `f` has a disjunction other than the one of a response `G(out(R) | F psi)`, which
/// the DNF keeps whole by design (its `psi` is split like any other formula).
fn stray_disjunction(f: &Formula) -> bool {
    let out_region =
        |g: &Formula| matches!(g, Formula::Atom(stl_core::Atom::Region(p)) if !p.inside);
    match f {
        Formula::True | Formula::False | Formula::Atom(_) => false,
        Formula::Or(..) => true,
        Formula::Always(_, body) => match body.as_ref() {
            Formula::Or(l, r) if out_region(l) && matches!(r.as_ref(), Formula::Eventually(..)) => {
                stray_disjunction(r)
            }
            Formula::Or(l, r) if out_region(r) && matches!(l.as_ref(), Formula::Eventually(..)) => {
                stray_disjunction(l)
            }
            b => stray_disjunction(b),
        },
        Formula::Not(g)
        | Formula::Eventually(_, g)
        | Formula::Once(_, g)
        | Formula::Historically(_, g)
        | Formula::AlwaysUnbounded(g)
        | Formula::EventuallyUnbounded(g) => stray_disjunction(g),
        Formula::And(l, r)
        | Formula::Implies(l, r)
        | Formula::Until(_, l, r)
        | Formula::Release(_, l, r)
        | Formula::Since(_, l, r) => stray_disjunction(l) || stray_disjunction(r),
    }
}

fn cfg() -> FormulaConfig {
    FormulaConfig {
        max_depth: 4,
        max_size: 12,
        ..FormulaConfig::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn dnf_is_a_sound_strengthening((f, s) in formula_and_signal(&cfg())) {
        let d = dnf(&f, 1 << 12).unwrap();
        let best = d.branches.iter().map(|b| rho(&b.formula, &s)).fold(f64::NEG_INFINITY, f64::max);
        let r = rho(&f, &s);
        prop_assert!(best <= r, "max branch {} > {} for {}", best, r, f);
        if d.is_exact() {
            prop_assert_eq!(best, r, "exact DNF differs for {}", f);
        }
        for b in &d.branches {
            prop_assert!(!stray_disjunction(&b.formula), "{}", b.formula);
            prop_assert!(stl_core::is_pnf(&b.formula));
        }
    }

    #[test]
    fn a_satisfied_branch_satisfies_the_formula((f, s) in formula_and_signal(&cfg())) {
        // The Boolean form of soundness (robustness ties at 0 do not hide a wrong `>`/`>=`).
        let d = dnf(&f, 1 << 12).unwrap();
        let env = default_regions();
        let holds = stl_core::satisfied(&f, &s, &env).unwrap();
        for b in &d.branches {
            if stl_core::satisfied(&b.formula, &s, &env).unwrap() {
                prop_assert!(holds, "branch {} holds but {} does not", b.formula, f);
            }
        }
    }

    #[test]
    fn disjunction_free_formula_is_its_own_branch(
        (f, s) in formula_and_signal(&FormulaConfig { operators: Operators::disjunction_free(), ..cfg() })
    ) {
        let d = dnf(&f, 16).unwrap();
        prop_assert_eq!(d.len(), 1);
        prop_assert_eq!(&d.branches[0].formula, &flatten(&pnf(&f)));
        prop_assert!(d.branches[0].exact);
        prop_assert_eq!(rho(&d.branches[0].formula, &s), rho(&f, &s));
    }

    #[test]
    fn dnf_is_idempotent(f in formula(&cfg())) {
        let d = dnf(&f, 1 << 12).unwrap();
        let again = dnf(&d.to_formula(), 1 << 12).unwrap();
        let a: Vec<_> = d.branches.iter().map(|b| &b.formula).collect();
        let b: Vec<_> = again.branches.iter().map(|b| &b.formula).collect();
        prop_assert_eq!(a, b);
    }

    #[test]
    fn branch_count_is_the_product_on_nested_ors(k1 in 1usize..5, k2 in 1usize..5, k3 in 1usize..4) {
        let mut next = 0;
        let mut group = |k: usize| {
            let parts: Vec<Formula> = (0..k).map(|_| { next += 1; parse(&format!("x > {next}")).unwrap() }).collect();
            Formula::disjunction(parts)
        };
        let iv = Interval::new(0, 3).unwrap();
        let f = Formula::and(
            Formula::eventually(iv, Formula::and(group(k1), group(k2))),
            Formula::always(iv, group(k3)),
        );
        let n = k1 * k2 * k3;
        prop_assert_eq!(branch_count(&f), n as u64);
        prop_assert_eq!(dnf(&f, n).unwrap().len(), n);
        prop_assert!(dnf(&f, n - 1).is_err() || n == 0);
    }

    #[test]
    fn decomposition_round_trip(f in sub_task_branch()) {
        let d = decompose(&f).unwrap();
        let rebuilt = d.to_formula();
        let check = CheckConfig { cases: 32, ..CheckConfig::default() };
        prop_assert!(check_equivalent(&f, &rebuilt, &check).is_ok(), "{} vs {}", f, rebuilt);
    }
}

fn region() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("A".to_string()),
        Just("B".to_string()),
        Just("C".to_string())
    ]
}

fn iv() -> impl Strategy<Value = Interval> {
    (0usize..4, 0usize..4).prop_map(|(a, w)| Interval::new(a, a + w).unwrap())
}

/// Random branches built from the shapes that decomposition understands.
fn sub_task_branch() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        (iv(), region()).prop_map(|(i, r)| Formula::eventually(i, Formula::inside(r))),
        (iv(), region()).prop_map(|(i, r)| Formula::always(i, Formula::inside(r))),
        (iv(), iv(), region())
            .prop_map(|(i, j, r)| Formula::eventually(i, Formula::always(j, Formula::inside(r)))),
        (iv(), region()).prop_map(|(i, r)| Formula::always(i, Formula::outside(r))),
        (iv(), region(), region(), any::<bool>()).prop_map(|(i, h, r, inside)| {
            let lhs = if inside {
                Formula::inside(h)
            } else {
                Formula::outside(h)
            };
            Formula::until(i, lhs, Formula::inside(r))
        }),
        (iv(), region(), region()).prop_map(|(i, a, b)| Formula::always(
            i,
            Formula::and(Formula::outside(a), Formula::outside(b))
        )),
        region().prop_map(Formula::inside),
        iv().prop_map(|i| Formula::always(i, parse("x < 3").unwrap())),
    ];
    let seq = leaf.clone().prop_recursive(2, 8, 3, |inner| {
        (iv(), region(), proptest::collection::vec(inner, 1..3)).prop_map(|(i, a, rest)| {
            let body = Formula::conjunction(
                std::iter::once(Formula::inside(a))
                    .chain(rest.into_iter().filter(|f| f.components().is_empty())),
            );
            Formula::eventually(i, body)
        })
    });
    proptest::collection::vec(seq, 1..4).prop_map(Formula::conjunction)
}

fn map() -> Maze {
    // Start at (0,0). A is 2 steps away, B 6, C walled off.
    Maze::from_text("..A#C\n.####\n....B", 12.0).unwrap()
}

#[test]
fn hand_worked_scores() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let w = HeuristicWeights::default();
    let f = parse("F[0,10] in(A) & G[5,9] out(B)").unwrap();
    let s = score_branch(&f, &m, &reach, &w).unwrap();
    // C_op = 10 + 20; C_map = d(A) = 2 (B is only avoided); widths 10, 4; starts 0, 5: gap 5.
    assert_eq!(s.c_op, 30.0);
    assert_eq!(s.c_map, 2.0);
    assert_eq!(time_gaps(&f), vec![10, 4, 5]);
    let slack = 10f64.sqrt() + 2.0 + 5f64.sqrt();
    assert!((s.c_slack - slack).abs() < 1e-12);
    assert!((s.score - (0.2 * 30.0 + 0.2 * 2.0 - 0.1 * slack)).abs() < 1e-12);

    // Nested sequence: starts 0 and 0 + 3; widths 5 and 4.
    let g = parse("F[0,5] (in(A) & F[3,7] in(B)) & x > 0 U[1,2] in(A)").unwrap();
    let s = score_branch(&g, &m, &reach, &w).unwrap();
    assert_eq!(s.c_op, 10.0 + 10.0 + 30.0);
    assert_eq!(s.c_map, 2.0 + 6.0);
    assert_eq!(time_gaps(&g), vec![5, 4, 1, 1, 2]);
}

#[test]
fn each_operator_has_its_own_weight_and_alpha_and_beta_are_not_swapped() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let w = HeuristicWeights::default();
    let c_op = |t: &str, w: &HeuristicWeights| {
        score_branch(&parse(t).unwrap(), &m, &reach, w)
            .unwrap()
            .c_op
    };
    // The paper's weights: F 10, G 20, U 30, R 30.
    assert_eq!(c_op("F[0,4] in(A)", &w), 10.0);
    assert_eq!(c_op("G[0,4] in(A)", &w), 20.0);
    assert_eq!(c_op("x > 0 U[0,4] in(A)", &w), 30.0);
    assert_eq!(c_op("x > 0 R[0,4] in(A)", &w), 30.0);
    // Distinct weights pin each one to its operator (a swap of any two shows).
    let odd = HeuristicWeights {
        w_eventually: 1.0,
        w_always: 2.0,
        w_until: 4.0,
        w_release: 8.0,
        ..HeuristicWeights::default()
    };
    assert_eq!(c_op("F[0,4] in(A)", &odd), 1.0);
    assert_eq!(c_op("G[0,4] in(A)", &odd), 2.0);
    assert_eq!(c_op("x > 0 U[0,4] in(A)", &odd), 4.0);
    assert_eq!(c_op("x > 0 R[0,4] in(A)", &odd), 8.0);
    assert_eq!(
        c_op("F[0,4] in(A) & G[0,4] x > 0 & y > 0 R[0,4] in(A)", &odd),
        11.0
    );
    // alpha weighs C_op and beta C_map: with alpha 1, beta 100, gamma 0 and C_op 10,
    // C_map d(A) = 2, S = 10 + 200 = 210 (swapped it would be 1000 + 2).
    let ab = HeuristicWeights {
        alpha: 1.0,
        beta: 100.0,
        gamma: 0.0,
        ..HeuristicWeights::default()
    };
    let s = score_branch(&parse("F[0,4] in(A)").unwrap(), &m, &reach, &ab).unwrap();
    assert_eq!((s.c_op, s.c_map, s.score), (10.0, 2.0, 210.0));
    // gamma weighs the slack reward, subtracted: sqrt(4) = 2 with gamma 3 takes 6 off.
    let g = HeuristicWeights { gamma: 3.0, ..ab };
    let s = score_branch(&parse("F[0,4] in(A)").unwrap(), &m, &reach, &g).unwrap();
    assert!((s.score - (210.0 - 3.0 * 2.0)).abs() < 1e-12, "{}", s.score);
}

#[test]
fn rule_iii_splits_both_sides_of_an_until_and_rule_ii_distributes() {
    let texts = |t: &str| -> Vec<String> {
        dnf(&parse(t).unwrap(), 64)
            .unwrap()
            .branches
            .iter()
            .map(|b| b.formula.to_string())
            .collect()
    };
    // (iii): (a | b) U (c | d) gives exactly the four untils.
    let mut got = texts("(x > 1 | y > 1) U[0,5] (x > 2 | y > 2)");
    got.sort();
    assert_eq!(
        got,
        [
            "x > 1 U[0,5] x > 2",
            "x > 1 U[0,5] y > 2",
            "y > 1 U[0,5] x > 2",
            "y > 1 U[0,5] y > 2",
        ]
    );
    // (ii): a conjunction over two disjunctions gives the four products, in DNF order.
    assert_eq!(
        texts("(x > 1 | y > 1) & (x > 2 | y > 2)"),
        [
            "x > 1 & x > 2",
            "x > 1 & y > 2",
            "y > 1 & x > 2",
            "y > 1 & y > 2",
        ]
    );
}

#[test]
fn papers_ordering_holds() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let w = HeuristicWeights::default();
    let s = |t: &str| {
        score_branch(&parse(t).unwrap(), &m, &reach, &w)
            .unwrap()
            .score
    };
    // Fewer and simpler temporal operators.
    assert!(s("F[0,10] in(A)") < s("G[0,10] in(A)"));
    assert!(s("G[0,10] in(A)") < s("out(B) U[0,10] in(A)"));
    assert!(s("F[0,10] in(A)") < s("F[0,10] in(A) & F[0,10] in(B)"));
    // Nearer regions.
    assert!(s("F[0,10] in(A)") < s("F[0,10] in(B)"));
    // Wider windows.
    assert!(s("F[0,20] in(A)") < s("F[0,10] in(A)"));
}

#[test]
fn heuristic_picks_the_reachable_branch_and_explains() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let ctx = SelectionContext {
        maze: &m,
        reach: &reach,
    };
    let d = dnf(&parse("F[0,30] (in(C) | in(B) | in(A))").unwrap(), 8).unwrap();
    let r = HeuristicSelector::default().rank(&d.branches, ctx).unwrap();
    let order: Vec<String> = r
        .order
        .iter()
        .map(|b| b.branch.formula.to_string())
        .collect();
    assert_eq!(order, ["F[0,30] in(A)", "F[0,30] in(B)"]);
    assert_eq!(r.ruled_out.len(), 1);
    assert!(
        r.explain().contains("ruled out (unreachable: C)"),
        "{}",
        r.explain()
    );
    assert!(r.explain().starts_with("#1 S = "), "{}", r.explain());

    let only_c = dnf(&parse("F[0,30] in(C) | G[0,3] in(C)").unwrap(), 8).unwrap();
    match HeuristicSelector::default().rank(&only_c.branches, ctx) {
        Err(BranchError::Infeasible { reasons }) => assert_eq!(reasons.len(), 2),
        other => panic!("expected infeasible, got {other:?}"),
    }
}

#[test]
fn random_selector_is_seeded_and_unguided() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let ctx = SelectionContext {
        maze: &m,
        reach: &reach,
    };
    let d = dnf(&parse("F[0,30] (in(A) | in(B) | in(C))").unwrap(), 8).unwrap();
    let a = RandomSelector { seed: 3 }.rank(&d.branches, ctx).unwrap();
    let b = RandomSelector { seed: 3 }.rank(&d.branches, ctx).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.order.len(), 3);
    let firsts: std::collections::BTreeSet<usize> = (0..40)
        .map(|seed| {
            RandomSelector { seed }
                .rank(&d.branches, ctx)
                .unwrap()
                .order[0]
                .index
        })
        .collect();
    assert_eq!(firsts.len(), 3, "every branch comes first for some seed");
}

#[test]
fn exactness_flags_follow_the_rules() {
    let ex = |t: &str| dnf(&parse(t).unwrap(), 64).unwrap().is_exact();
    assert!(ex("F[0,5] (in(A) | in(B))"));
    assert!(ex("(in(A) | in(B)) & F[0,2] in(C)"));
    assert!(ex("in(A) U[0,5] (in(B) | in(C))"));
    assert!(!ex("G[0,5] (in(A) | in(B))"));
    assert!(!ex("(in(A) | in(B)) U[0,5] in(C)"));
    assert!(!ex("in(A) R[0,5] (in(B) | in(C))"));
    assert!(ex("G[0,5] in(A)"));
    // !G(a & b) = F(!a | !b): exact.
    assert!(ex("!G[0,5] (in(A) & in(B))"));
}

#[test]
fn too_many_branches_is_an_error_that_names_the_count() {
    let big = (0..40)
        .map(|k| format!("(x > {k} | y > {k})"))
        .collect::<Vec<_>>()
        .join(" & ");
    let f = parse(&big).unwrap();
    assert_eq!(branch_count(&f), 1 << 40);
    assert_eq!(
        dnf(&f, 1000).unwrap_err(),
        BranchError::TooManyBranches {
            count: 1 << 40,
            limit: 1000
        }
    );
}

#[test]
fn decomposition_of_the_templates() {
    let d = decompose(
        &parse("F[2,10] G[0,4] in(A) & out(B) U[0,20] in(C) & G[0,30] (out(D) & speed < 2)")
            .unwrap(),
    );
    let d = d.unwrap();
    assert_eq!(d.tasks.len(), 3);
    assert_eq!(
        d.tasks[0].kind,
        SubTaskKind::ReachStay {
            stay: Interval::new(0, 4).unwrap()
        }
    );
    assert_eq!(
        d.tasks[1].kind,
        SubTaskKind::Until {
            hold: "B".into(),
            inside: false
        }
    );
    assert_eq!(d.tasks[1].regions(), vec!["C", "B"]);
    assert_eq!(d.tasks[2].kind, SubTaskKind::Avoid);
    assert_eq!(d.constraints, vec![parse("G[0,30] speed < 2").unwrap()]);
    assert_eq!(d.horizon(), 30);

    let seq =
        decompose(&parse("F[0,10] (in(A) & F[2,6] (in(B) & F[1,3] in(C)))").unwrap()).unwrap();
    let w: Vec<(usize, usize)> = seq
        .tasks
        .iter()
        .map(|t| (t.window.start(), t.window.end()))
        .collect();
    assert_eq!(w, vec![(0, 10), (2, 16), (3, 19)]);
    assert_eq!(seq.tasks[2].after.unwrap().parent, 1);
    assert_eq!(
        seq.to_formula(),
        parse("F[0,10] (in(A) & F[2,6] (in(B) & F[1,3] in(C)))").unwrap()
    );

    let merged = decompose(&parse("F[1,2] F[3,4] in(A) & G[0,1] G[2,2] in(B)").unwrap()).unwrap();
    assert_eq!(merged.tasks[0].window, Interval::new(4, 6).unwrap());
    assert_eq!(merged.tasks[1].window, Interval::new(2, 3).unwrap());
}

#[test]
fn unsupported_shapes_name_the_sub_formula() {
    for (text, part) in [
        ("G[0,5] F[0,2] G[0,1] in(A)", "G[0,5] F[0,2] G[0,1] in(A)"),
        (
            "F[0,9] (in(A) & G[0,5] F[0,2] in(B))",
            "G[0,5] F[0,2] in(B)",
        ),
        (
            "F[0,9] G[0,3] in(A) & G[0,9] (in(A) -> F[0,2] in(B))",
            "G[0,9] (in(A) -> F[0,2] in(B))",
        ),
        ("F[0,9] in(A) & once[0,2] in(B)", "once[0,2] in(B)"),
        ("F[0,9] in(A) & F in(B)", "F in(B)"),
        (
            "F[0,5] (out(A) & G[0,2] in(B))",
            "F[0,5] (out(A) & G[0,2] in(B))",
        ),
        ("in(A) R[0,3] in(B)", "in(A) R[0,3] in(B)"),
        ("F[0,5] in(A) & F[0,3] out(B)", "F[0,3] out(B)"),
        ("F[0,5] (in(A) & x > 1)", "x > 1"),
    ] {
        match decompose(&parse(text).unwrap()) {
            Err(BranchError::UnsupportedShape { formula, .. }) => {
                assert_eq!(formula, part, "{text}")
            }
            other => panic!("{text}: expected an unsupported shape, got {other:?}"),
        }
    }
}

#[test]
fn unknown_region_is_an_error() {
    let m = map();
    let reach = m.bfs(Cell::new(0, 0)).unwrap();
    let e = score_branch(
        &parse("F[0,5] in(Q)").unwrap(),
        &m,
        &reach,
        &HeuristicWeights::default(),
    );
    assert_eq!(e.unwrap_err(), BranchError::UnknownRegion("Q".into()));
}

/// The case proptest found: a response over one step, `G[0,0] (out(A) | F[0,0] x - y >= -1.5)`,
/// is one branch, the formula itself, and exact.
#[test]
fn a_one_step_response_is_its_own_exact_branch() {
    let f = parse("G[0,0] (out(A) | F[0,0] (-y + x >= -1.5))").unwrap();
    let d = dnf(&f, 16).unwrap();
    assert_eq!(d.branches.len(), 1);
    assert_eq!(d.branches[0].formula, pnf(&f));
    assert!(d.is_exact() && !stray_disjunction(&d.branches[0].formula));
    assert!(stray_disjunction(&parse("G[0,0] (in(A) | in(B))").unwrap()));
}
