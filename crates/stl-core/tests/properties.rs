//! Properties over random formulas and signals, using the crate's own strategies.

use proptest::prelude::*;
use stl_core::strategies::{FormulaConfig, default_regions, formula, formula_and_signal};
use stl_core::{
    Atom, Cmp, Formula, Interval, Monitor, MonitorOptions, Regions, Signal, UntilSemantics, parse,
    pnf,
};

fn monitor(f: &Formula, until: UntilSemantics) -> Monitor {
    let opts = MonitorOptions {
        until,
        ..MonitorOptions::default()
    };
    Monitor::new(f, &default_regions(), opts).unwrap()
}

fn rho(f: &Formula, s: &Signal) -> f64 {
    monitor(f, UntilSemantics::Paper).robustness(s).unwrap()
}

/// The definitions, evaluated literally at one time step.
fn naive(f: &Formula, s: &Signal, t: usize, sem: UntilSemantics) -> f64 {
    let env = default_regions();
    let go = |g: &Formula, u: usize| naive(g, s, u, sem);
    match f {
        Formula::True => f64::INFINITY,
        Formula::False => f64::NEG_INFINITY,
        Formula::Atom(Atom::Linear(p)) => {
            let mut l = 0.0;
            for term in &p.terms {
                l += term.coeff * s.column(&term.var).unwrap()[t];
            }
            match p.cmp {
                Cmp::Gt | Cmp::Ge => l - p.rhs,
                Cmp::Lt | Cmp::Le => p.rhs - l,
            }
        }
        Formula::Atom(Atom::Region(r)) => {
            let d = env
                .shape(&r.region)
                .unwrap()
                .signed_distance([s.column("x").unwrap()[t], s.column("y").unwrap()[t]]);
            if r.inside { d } else { -d }
        }
        Formula::Not(g) => -go(g, t),
        Formula::And(l, r) => go(l, t).min(go(r, t)),
        Formula::Or(l, r) => go(l, t).max(go(r, t)),
        Formula::Implies(l, r) => (-go(l, t)).max(go(r, t)),
        Formula::Eventually(i, g) => (t + i.start()..=t + i.end())
            .map(|u| go(g, u))
            .fold(f64::NEG_INFINITY, f64::max),
        Formula::Always(i, g) => (t + i.start()..=t + i.end())
            .map(|u| go(g, u))
            .fold(f64::INFINITY, f64::min),
        Formula::Until(i, l, r) => naive_until(i, t, sem, &|u| go(l, u), &|u| go(r, u)),
        Formula::Release(i, l, r) => -naive_until(i, t, sem, &|u| -go(l, u), &|u| -go(r, u)),
        Formula::Atom(Atom::Abs(p)) => {
            let m = p.magnitude(|v| s.column(v).unwrap()[t]);
            match p.cmp {
                Cmp::Gt | Cmp::Ge => m - p.rhs,
                Cmp::Lt | Cmp::Le => p.rhs - m,
            }
        }
        // rtamt's past: the steps of [t-b, t-a] that exist (an empty window: -inf / +inf).
        Formula::Once(i, g) => past(i, t)
            .map(|u| go(g, u))
            .fold(f64::NEG_INFINITY, f64::max),
        Formula::Historically(i, g) => past(i, t).map(|u| go(g, u)).fold(f64::INFINITY, f64::min),
        Formula::Since(i, l, r) => past(i, t)
            .map(|u| {
                let held = (u + 1..=t).map(|v| go(l, v)).fold(f64::INFINITY, f64::min);
                go(r, u).min(held)
            })
            .fold(f64::NEG_INFINITY, f64::max),
        // Over the rest of the signal: every step where the body's trace is defined.
        Formula::AlwaysUnbounded(g) => (t..s.len() - g.horizon())
            .map(|u| go(g, u))
            .fold(f64::INFINITY, f64::min),
        Formula::EventuallyUnbounded(g) => (t..s.len() - g.horizon())
            .map(|u| go(g, u))
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// The steps of `[t - b, t - a]` at or after 0.
fn past(i: &Interval, t: usize) -> std::ops::RangeInclusive<usize> {
    match t.checked_sub(i.start()) {
        Some(hi) => t.saturating_sub(i.end())..=hi,
        #[allow(clippy::reversed_empty_ranges)]
        None => 1..=0,
    }
}

fn naive_until(
    i: &Interval,
    t: usize,
    sem: UntilSemantics,
    l: &dyn Fn(usize) -> f64,
    r: &dyn Fn(usize) -> f64,
) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for tp in t + i.start()..=t + i.end() {
        let lhs_range = match sem {
            UntilSemantics::Paper => t + i.start()..tp + 1,
            UntilSemantics::Rtamt => t..tp,
        };
        let lhs = lhs_range.map(l).fold(f64::INFINITY, f64::min);
        best = best.max(r(tp).min(lhs));
    }
    best
}

fn cfg() -> FormulaConfig {
    FormulaConfig::default()
}

fn small() -> FormulaConfig {
    FormulaConfig {
        max_depth: 2,
        max_size: 6,
        ..cfg()
    }
}

/// Formulas with rtamt's monitoring forms too: past operators, unbounded `G`/`F`, `abs`.
fn monitoring() -> FormulaConfig {
    FormulaConfig {
        operators: stl_core::strategies::Operators::monitoring(),
        ..cfg()
    }
}

fn until_free() -> FormulaConfig {
    FormulaConfig {
        operators: stl_core::strategies::Operators {
            until: false,
            release: false,
            ..stl_core::strategies::Operators::all()
        },
        ..small()
    }
}

/// Identifiers the grammar allows (reserved words excluded).
fn name() -> impl Strategy<Value = String> {
    "[a-zA-Z_][a-zA-Z0-9_]{0,7}".prop_filter("a valid name", |n| stl_core::is_valid_name(n))
}

/// Any finite constant: tiny, huge, negative, zero.
fn constant() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::num::f64::NORMAL,
        prop::num::f64::SUBNORMAL,
        prop::num::f64::ZERO,
        (-1000i64..1000).prop_map(|k| k as f64 / 8.0),
    ]
}

/// Formulas over random component and region names with random constants.
fn any_names_and_constants() -> impl Strategy<Value = Formula> {
    let cmp = prop_oneof![Just(Cmp::Gt), Just(Cmp::Ge), Just(Cmp::Lt), Just(Cmp::Le)];
    let linear = (
        prop::collection::vec((constant(), name()), 1..=3),
        cmp,
        constant(),
    )
        .prop_map(|(terms, cmp, rhs)| {
            Formula::Atom(Atom::Linear(stl_core::LinearPredicate {
                terms: terms
                    .into_iter()
                    .map(|(coeff, var)| stl_core::Term { coeff, var })
                    .collect(),
                cmp,
                rhs,
            }))
        });
    let region = (name(), any::<bool>()).prop_map(|(n, inside)| {
        if inside {
            Formula::inside(n)
        } else {
            Formula::outside(n)
        }
    });
    let leaf =
        prop_oneof![3 => linear, 1 => region, 1 => Just(Formula::True), 1 => Just(Formula::False)];
    leaf.prop_recursive(3, 12, 2, |inner| {
        let iv = (0usize..50, 0usize..50).prop_map(|(a, w)| Interval::new(a, a + w).unwrap());
        prop_oneof![
            inner.clone().prop_map(Formula::not),
            (inner.clone(), inner.clone()).prop_map(|(l, r)| Formula::and(l, r)),
            (inner.clone(), inner.clone()).prop_map(|(l, r)| Formula::or(l, r)),
            (inner.clone(), inner.clone()).prop_map(|(l, r)| Formula::implies(l, r)),
            (iv.clone(), inner.clone()).prop_map(|(i, f)| Formula::eventually(i, f)),
            (iv.clone(), inner.clone()).prop_map(|(i, f)| Formula::always(i, f)),
            (iv.clone(), inner.clone(), inner.clone())
                .prop_map(|(i, l, r)| Formula::until(i, l, r)),
            (iv, inner.clone(), inner).prop_map(|(i, l, r)| Formula::release(i, l, r)),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn negation_flips_robustness((f, s) in formula_and_signal(&cfg())) {
        prop_assert_eq!(rho(&Formula::not(f.clone()), &s), -rho(&f, &s));
    }

    #[test]
    fn pnf_keeps_robustness((f, s) in formula_and_signal(&cfg())) {
        let p = pnf(&f);
        prop_assert!(stl_core::is_pnf(&p));
        let (a, b) = (monitor(&f, UntilSemantics::Paper), monitor(&p, UntilSemantics::Paper));
        prop_assert_eq!(a.robustness_trace(&s).unwrap(), b.robustness_trace(&s).unwrap());
        let (a, b) = (monitor(&f, UntilSemantics::Rtamt), monitor(&p, UntilSemantics::Rtamt));
        prop_assert_eq!(a.robustness(&s).unwrap(), b.robustness(&s).unwrap());
    }

    #[test]
    fn pnf_keeps_boolean_semantics((f, s) in formula_and_signal(&cfg())) {
        // Robustness cannot tell `>` from `>=`; satisfaction can (grid signals hit thresholds).
        let p = pnf(&f);
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            let (a, b) = (monitor(&f, sem), monitor(&p, sem));
            prop_assert_eq!(a.satisfaction_trace(&s).unwrap(), b.satisfaction_trace(&s).unwrap(), "{} vs {}", f, p);
        }
    }

    #[test]
    fn paper_until_is_rtamt_until_with_the_lhs_in_the_rhs(
        (l, r, s) in (formula(&until_free()), formula(&until_free())).prop_flat_map(|(l, r)| {
            let h = l.horizon().max(r.horizon()) + 6;
            (Just(l), Just(r), stl_core::strategies::signal_for(&cfg(), h, 3))
        }),
        b in 0usize..6,
    ) {
        // For a = 0: lhs on [t, t'] (paper) against lhs on [t, t') and at t' through the rhs.
        // (The sides are until-free: the monitor applies one semantics to every until.)
        let i = Interval::new(0, b).unwrap();
        let paper = Formula::until(i, l.clone(), r.clone());
        let rtamt = Formula::until(i, l.clone(), Formula::and(l, r));
        prop_assert_eq!(
            monitor(&paper, UntilSemantics::Paper).robustness_trace(&s).unwrap(),
            monitor(&rtamt, UntilSemantics::Rtamt).robustness_trace(&s).unwrap()
        );
    }

    #[test]
    fn eventually_is_true_until(
        (f, s) in formula_and_signal(&small()).prop_flat_map(|(f, _)| {
            let h = f.horizon() + 8;
            (Just(f), stl_core::strategies::signal_for(&cfg(), h, 3))
        }),
        a in 0usize..4, w in 0usize..5,
    ) {
        let i = Interval::new(a, a + w).unwrap();
        let ev = Formula::eventually(i, f.clone());
        let un = Formula::until(i, Formula::True, f);
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            prop_assert_eq!(
                monitor(&ev, sem).robustness_trace(&s).unwrap(),
                monitor(&un, sem).robustness_trace(&s).unwrap()
            );
        }
    }

    #[test]
    fn print_then_parse_is_identity_for_any_names_and_constants(f in any_names_and_constants()) {
        let text = f.to_string();
        prop_assert_eq!(parse(&text).unwrap(), f, "{}", text);
    }

    #[test]
    fn eventually_always_duality(
        (f, s) in formula_and_signal(&cfg()).prop_flat_map(|(f, _)| {
            let h = f.horizon() + 4;
            (Just(f), stl_core::strategies::signal_for(&cfg(), h, 3))
        }),
        a in 0usize..3, w in 0usize..2,
    ) {
        let i = Interval::new(a, a + w).unwrap();
        let g = Formula::always(i, f.clone());
        let dual = Formula::not(Formula::eventually(i, Formula::not(f)));
        prop_assert_eq!(rho(&g, &s), rho(&dual, &s));
    }

    #[test]
    fn print_then_parse_is_identity(f in formula(&cfg())) {
        let text = f.to_string();
        prop_assert_eq!(parse(&text).unwrap(), f, "{}", text);
    }

    #[test]
    fn json_round_trip(f in formula(&cfg())) {
        let json = serde_json::to_string(&f).unwrap();
        prop_assert_eq!(serde_json::from_str::<Formula>(&json).unwrap(), f);
    }

    #[test]
    fn boolean_agrees_with_nonzero_robustness((f, s) in formula_and_signal(&cfg())) {
        let m = monitor(&f, UntilSemantics::Paper);
        let r = m.robustness_trace(&s).unwrap();
        let b = m.satisfaction_trace(&s).unwrap();
        prop_assert_eq!(r.len(), b.len());
        for (rv, bv) in r.iter().zip(&b) {
            if *rv > 0.0 { prop_assert!(*bv); }
            if *rv < 0.0 { prop_assert!(!*bv); }
        }
    }

    #[test]
    fn fast_equals_naive((f, s) in formula_and_signal(&cfg())) {
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            let fast = monitor(&f, sem).robustness_trace(&s).unwrap();
            prop_assert_eq!(fast.len(), s.len() - f.horizon());
            for (t, v) in fast.iter().enumerate() {
                prop_assert_eq!(*v, naive(&f, &s, t, sem), "t = {} {:?}", t, sem);
            }
        }
    }

    #[test]
    fn monitoring_forms_equal_their_definitions((f, s) in formula_and_signal(&monitoring())) {
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            let fast = monitor(&f, sem).robustness_trace(&s).unwrap();
            prop_assert_eq!(fast.len(), s.len() - f.horizon());
            for (t, v) in fast.iter().enumerate() {
                prop_assert_eq!(*v, naive(&f, &s, t, sem), "{} at t = {} {:?}", f, t, sem);
            }
        }
    }

    #[test]
    fn monitoring_forms_print_parse_and_serialise_back(f in formula(&monitoring())) {
        let text = f.to_string();
        prop_assert_eq!(&parse(&text).unwrap(), &f, "{}", text);
        let json = serde_json::to_string(&f).unwrap();
        prop_assert_eq!(serde_json::from_str::<Formula>(&json).unwrap(), f);
    }

    #[test]
    fn monitoring_forms_keep_robustness_and_truth_through_pnf(
        (f, s) in formula_and_signal(&monitoring()),
    ) {
        let p = pnf(&f);
        prop_assert!(stl_core::is_pnf(&p), "{}", p);
        let (a, b) = (monitor(&f, UntilSemantics::Paper), monitor(&p, UntilSemantics::Paper));
        prop_assert_eq!(a.robustness_trace(&s).unwrap(), b.robustness_trace(&s).unwrap());
        prop_assert_eq!(a.satisfaction_trace(&s).unwrap(), b.satisfaction_trace(&s).unwrap());
        let r = a.robustness_trace(&s).unwrap();
        for (rv, bv) in r.iter().zip(a.satisfaction_trace(&s).unwrap()) {
            if *rv > 0.0 { prop_assert!(bv); }
            if *rv < 0.0 { prop_assert!(!bv); }
        }
    }

    #[test]
    fn parser_never_panics_on_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse(&text);
    }

    #[test]
    fn parser_never_panics_on_near_misses(f in formula(&cfg()), cut in 0usize..200, junk in "[\\[\\]()!&|<>=,0-9a-zA-Z -]{0,3}") {
        let text = f.to_string();
        let mut k = cut.min(text.len());
        while !text.is_char_boundary(k) { k -= 1; }
        let mangled = format!("{}{}{}", &text[..k], junk, &text[k..]);
        let _ = parse(&mangled);
        let _ = parse(&text[..k]);
    }
}

#[test]
fn negated_comparisons_keep_their_boolean_value_at_the_threshold() {
    // Robustness is the same for `>` and `>=`; satisfaction is not, exactly at the threshold.
    // Every comparison, negated, on values below, at and above the constant.
    let s = Signal::new(vec!["x".into()], vec![vec![0.5, 1.0, 1.5]]).unwrap();
    for cmp in ["<", "<=", ">", ">="] {
        let f = parse(&format!("!(x {cmp} 1)")).unwrap();
        let p = pnf(&f);
        let env = default_regions();
        let trace = |g: &Formula| {
            Monitor::new(g, &env, MonitorOptions::default())
                .unwrap()
                .satisfaction_trace(&s)
                .unwrap()
        };
        let want: Vec<bool> = [0.5, 1.0, 1.5]
            .iter()
            .map(|&x: &f64| match cmp {
                "<" => x >= 1.0,
                "<=" => x > 1.0,
                ">" => x <= 1.0,
                _ => x < 1.0,
            })
            .collect();
        assert_eq!(trace(&f), want, "{f}");
        assert_eq!(trace(&p), want, "{f} -> {p}");
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let text = format!("{}x > 0{}", "(".repeat(10_000), ")".repeat(10_000));
    assert!(parse(&text).is_err());
    let text = format!("{}x > 0", "!".repeat(10_000));
    assert!(parse(&text).is_err());
}

#[test]
fn keyword_and_symbolic_forms_agree() {
    let a = parse("F[0,10] (in(A) | in(B)) & G[0,20] !in(C) -> p > 0 U[2,5] q > 0").unwrap();
    let b = parse(
        "eventually[0,10] (in(A) or in(B)) and always[0,20] not in(C) implies p > 0 until[2,5] q > 0",
    )
    .unwrap();
    assert_eq!(a, b);
    // -> is right-associative, & binds tighter than |.
    assert_eq!(
        parse("a > 0 -> b > 0 -> c > 0").unwrap(),
        parse("a > 0 -> (b > 0 -> c > 0)").unwrap()
    );
    assert_eq!(
        parse("a > 0 | b > 0 & c > 0").unwrap(),
        parse("a > 0 | (b > 0 & c > 0)").unwrap()
    );
    assert_eq!(
        parse("F[0,1] a > 0 U[0,2] b > 0").unwrap(),
        parse("(F[0,1] a > 0) U[0,2] b > 0").unwrap()
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// A signal shorter than the formula's horizon needs is the typed error that says by how
    /// much, for the robustness, its trace and the Boolean verdict alike.
    #[test]
    fn a_signal_shorter_than_the_horizon_is_a_typed_error(
        (f, len) in formula(&cfg())
            .prop_filter("a horizon", |f| f.horizon() > 0)
            .prop_flat_map(|f| { let h = f.horizon(); (Just(f), 1..=h) }),
    ) {
        let h = f.horizon();
        let s = stl_core::strategies::signal(vec!["x".into(), "y".into()], len..=len);
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        let s = s.new_tree(&mut runner).unwrap().current();
        let m = monitor(&f, UntilSemantics::Paper);
        let short = stl_core::StlError::SignalTooShort { needed: h + 1, horizon: h, got: len };
        prop_assert_eq!(m.robustness(&s), Err(short.clone()));
        prop_assert_eq!(m.robustness_trace(&s), Err(short.clone()));
        prop_assert_eq!(m.satisfied(&s), Err(short));
    }
}
